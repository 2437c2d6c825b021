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
    _cheapest_first_under_mutmut(items)


def _cheapest_first_under_mutmut(items) -> None:
    """Under `make mutation`, run a mutant's tests cheapest module first, and each module's cheapest test first.

    mutmut stops at a mutant's first failing test (-x) and hands the tests over in no order, so a mutant the unit
    tests kill in a second could first sit through a minute of report regeneration. The durations are the ones
    mutmut measured in its stats run; a module's tests stay together, so a module-scoped fixture is built once.
    """
    if "__mutmut_" not in os.environ.get("MUTANT_UNDER_TEST", ""):
        return
    from mutmut.state import state

    duration = state().duration_by_test
    cost: dict[str, float] = {}
    for item in items:
        cost[item.module.__name__] = cost.get(item.module.__name__, 0.0) + duration.get(item.nodeid, 0.0)
    items.sort(key=lambda item: (cost[item.module.__name__], item.module.__name__, duration.get(item.nodeid, 0.0)))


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
