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


@pytest.fixture
def tmp_cwd(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path
