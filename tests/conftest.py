"""pytest's hooks and fixtures; the shared helpers are tests/helpers.py."""

from __future__ import annotations

import os

import pytest
from helpers import QUICK_MODULES


def pytest_configure(config) -> None:
    # make test runs one pytest-xdist worker a core: torch in a worker's own process keeps to one thread, as runs do.
    if os.environ.get("PYTEST_XDIST_WORKER"):
        import torch

        torch.set_num_threads(1)


def pytest_collection_modifyitems(config, items) -> None:
    for item in items:
        if item.module.__name__ in QUICK_MODULES:
            item.add_marker(pytest.mark.quick)


@pytest.fixture(autouse=True)
def _close_figures():
    # The plot functions return their figures open, for notebooks; a test that draws closes them here, so that one
    # worker's figures do not pile up (matplotlib warns past 20). Imported only where a test has drawn one.
    yield
    import sys

    if "matplotlib.pyplot" in sys.modules:
        sys.modules["matplotlib.pyplot"].close("all")


@pytest.fixture
def tmp_cwd(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path
