"""pytest's hooks and fixtures; the shared helpers are tests/helpers.py."""

from __future__ import annotations

import json
import math
import os
import re
import resource
import time
from pathlib import Path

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
    if "__mutmut_" in _under_mutmut():
        from mutmut.state import state

        fixtures = json.loads(FIXTURE_COSTS.read_text()) if FIXTURE_COSTS.exists() else {}
        cost = standalone_costs(items, state().duration_by_test, fixtures)
        kept, left_out = mutant_selection(items, cost, own=own_test_module(_under_mutmut()))
        if left_out:
            config.hook.pytest_deselected(items=left_out)
        items[:] = kept
        soft, hard = resource.getrlimit(resource.RLIMIT_CPU)
        limit = mutant_cpu_limit(time.process_time(), sum(cost.get(item.nodeid, 0.0) for item in kept), soft)
        resource.setrlimit(resource.RLIMIT_CPU, (limit, hard))


# Under make mutation: a mutant runs the cheapest tests that reach its function, up to MUTANT_BUDGET_S of them (the
# cheapest always), each test costed as run alone (its call as mutmut measured it, and the setup of its fixtures,
# which mutmut does not count).
MUTANT_BUDGET_S = 10.0
FIXTURE_COSTS = Path("td3lab-fixture-costs.json")  # in mutants/: each fixture's setup, from mutmut's stats run
_fixture_costs: dict[str, float] = {}
# A mutant's CPU limit comes from the tests it runs: mutmut sizes it from every test that reaches the function (30
# times their sum), so a mutant that made a loop run forever sat ten minutes in a function the training tests reach.
MUTANT_CPU_FACTOR, MUTANT_CPU_CONSTANT_S = 4.0, 10.0


def _under_mutmut() -> str:
    """mutmut's phase: "stats" while it learns which tests reach which function, a mutant's name while it tests it."""
    return os.environ.get("MUTANT_UNDER_TEST", "")


def fixture_key(fixturedef) -> str:
    return f"{fixturedef.baseid}::{fixturedef.argname}"


@pytest.hookimpl(wrapper=True)
def pytest_fixture_setup(fixturedef, request):
    if _under_mutmut() != "stats":  # only mutmut's stats pass records what a fixture costs
        return (yield)
    start = time.perf_counter()
    try:
        return (yield)
    finally:
        key = fixture_key(fixturedef)
        _fixture_costs[key] = max(_fixture_costs.get(key, 0.0), time.perf_counter() - start)


def pytest_sessionfinish(session) -> None:
    if _under_mutmut() == "stats" and _fixture_costs:  # mutmut reruns stats for new tests only: keep the others
        known = json.loads(FIXTURE_COSTS.read_text()) if FIXTURE_COSTS.exists() else {}
        FIXTURE_COSTS.write_text(json.dumps(known | _fixture_costs, indent=1, sort_keys=True) + "\n")


def standalone_costs(items, duration: dict[str, float], fixtures: dict[str, float]) -> dict[str, float]:
    """{node id: seconds} a test costs run alone: its call as mutmut measured it (``duration``), and the setup of each
    fixture it uses (``fixtures``, by ``fixture_key``). A module's fixture that builds a study costs every test that
    uses it, since a mutant may run that test alone of its module."""
    costs = {}
    for item in items:
        info = getattr(item, "_fixtureinfo", None)
        defs = [d[-1] for d in (info.name2fixturedefs.values() if info else ()) if d]
        costs[item.nodeid] = duration.get(item.nodeid, 0.0) + sum(fixtures.get(fixture_key(d), 0.0) for d in defs)
    return costs


def mutant_cpu_limit(used: float, spent: float, soft: int) -> int:
    """The CPU seconds (RLIMIT_CPU's soft limit) a mutant's process may reach: ``used`` so far, then 4 times what
    its kept tests cost (``spent``, wall seconds as mutmut's first pass measured them, where torch's two threads can
    burn two CPU seconds a second) and 10 s, never past mutmut's own limit ``soft``. Past it the kernel sends
    SIGXCPU, which mutmut reports as a timeout."""
    limit = math.ceil(used + MUTANT_CPU_FACTOR * spent + MUTANT_CPU_CONSTANT_S)
    return limit if soft == resource.RLIM_INFINITY else min(limit, soft)


def own_test_module(mutant: str) -> str:
    """The test module of a mutant's module, whose tests state that module's rules: td3lab.loop.xǁTrainerǁopen__mutmut_4
    -> test_loop, td3lab.analysis.loops.x_write_loops__mutmut_1 -> test_loops."""
    return "test_" + re.split(r"\.x[_ǁ]", mutant, maxsplit=1)[0].rsplit(".", 1)[-1]


def mutant_selection(items, cost: dict[str, float], budget: float = MUTANT_BUDGET_S,
                     own: str | None = None) -> tuple[list, list]:
    """Under `make mutation`, the tests a mutant runs, in order, and those it leaves out.

    A mutant runs the cheapest tests that reach its function, as many as fit in ``budget`` seconds, and the cheapest
    always (``cost``: seconds a test costs run alone); its own module's tests (``own``, test_<module>, which state
    that module's rules) come first, then the others fill what is left: a function every training test reaches
    (Trainer.open) had its budget filled by twenty cheap tests of other files, and test_loop's tests of it never
    ran. A survivor costs every test it runs, so the whole pipelines,
    figures and subprocesses run only where nothing cheaper reaches it, yet a function's thorough tests of a second
    or two are not left out behind its quickest one (a quickest-tier rule had left Trainer.finish to two budget
    tests of 0.8 s, and its status word unchecked). mutmut's count of a test leaves out its fixtures: a unit test
    beside a 21 s module fixture had read as quick. What is kept runs cheapest module first and each module's
    cheapest test first: mutmut stops at a mutant's first failing test (-x) and hands the tests over in no order, so a
    mutant a unit test kills in a second could first sit through the slow ones. A module's tests stay together, so a
    module-scoped fixture is built once.
    """
    by_cost = sorted(items, key=lambda item: (item.module.__name__ != own, cost.get(item.nodeid, 0.0)))
    kept, spent = [], 0.0
    for item in by_cost:
        if kept and spent + cost.get(item.nodeid, 0.0) > budget:
            continue
        kept.append(item)
        spent += cost.get(item.nodeid, 0.0)
    left_out = [item for item in items if item not in kept]
    by_module: dict[str, float] = {}
    for item in kept:
        by_module[item.module.__name__] = by_module.get(item.module.__name__, 0.0) + cost.get(item.nodeid, 0.0)
    kept.sort(key=lambda item: (by_module[item.module.__name__], item.module.__name__, cost.get(item.nodeid, 0.0)))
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
