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
    if "__mutmut_" in os.environ.get("MUTANT_UNDER_TEST", ""):
        from mutmut.state import state

        kept, left_out = mutant_selection(items, state().duration_by_test)
        if left_out:
            config.hook.pytest_deselected(items=left_out)
        items[:] = kept


SLOW_UNDER_MUTMUT_S = 15.0  # the tests mutmut measured this long or longer: whole pipelines, figures, subprocesses


def mutant_selection(items, duration: dict[str, float]) -> tuple[list, list]:
    """Under `make mutation`, the tests a mutant runs, in order, and those it leaves out.

    Slow tests (``SLOW_UNDER_MUTMUT_S`` or more, as mutmut measured them in its stats run) are left out where a
    quicker test reaches the mutant's function too, and run where only they reach it: a survivor costs every test
    that reaches it, and a minute of report regeneration a survivor made a whole run hours long. What is kept runs
    cheapest module first and each module's cheapest test first: mutmut stops at a mutant's first failing test (-x)
    and hands the tests over in no order, so a mutant a unit test kills in a second could first sit through the
    slow ones. A module's tests stay together, so a module-scoped fixture is built once.
    """
    quick = [item for item in items if duration.get(item.nodeid, 0.0) < SLOW_UNDER_MUTMUT_S]
    kept = quick or list(items)
    left_out = [item for item in items if item not in kept]
    cost: dict[str, float] = {}
    for item in kept:
        cost[item.module.__name__] = cost.get(item.module.__name__, 0.0) + duration.get(item.nodeid, 0.0)
    kept.sort(key=lambda item: (cost[item.module.__name__], item.module.__name__, duration.get(item.nodeid, 0.0)))
    return kept, left_out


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
