"""make mutation's report (tests/mutation.py): a module's score, worked out by hand."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from mutation import RUN_FILE, main, prepare, summarise, table  # noqa: E402


def _run_dir(root: Path, commit: str, seconds: float | None, codes: dict) -> Path:
    """A mutants/ as mutmut leaves it: one module's meta file, and make mutation's record of the run."""
    (root / "src" / "m").mkdir(parents=True)
    (root / "src" / "m" / "a.py.meta").write_text(json.dumps({"exit_code_by_key": codes, "other": "kept"}))
    (root / RUN_FILE).write_text(json.dumps({"commit": commit, "seconds": seconds}))
    return root


def test_a_modules_score_counts_timeouts_as_caught_and_leaves_the_equivalent_out():
    """10 mutants: 6 killed, 1 timed out, 2 survived (one of them equivalent), 1 no test reaches. Caught: 7 of the
    9 that are not equivalent, 77.8%."""
    statuses = {f"m.x_f__mutmut_{i}": s for i, s in enumerate(
        ["killed"] * 6 + ["timeout", "survived", "survived", "no tests"], start=1)}
    reasons = {"m.x_f__mutmut_8": "equivalent: the branch is dead", "m.x_f__mutmut_9": "alive: a log's spacing"}
    (row,) = summarise({"src/m.py": statuses}, reasons)
    assert (row["mutants"], row["killed"], row["timed out"], row["survived"], row["no tests"], row["other"],
            row["equivalent"]) == (10, 6, 1, 2, 1, 0, 1)
    assert abs(row["score"] - 7 / 9) < 1e-12
    assert row["alive"] == ["m.x_f__mutmut_8", "m.x_f__mutmut_9", "m.x_f__mutmut_10"]
    assert table([row]).splitlines()[2] == "| `src/m.py` | 10 | 6 | 1 | 2 | 1 | 0 | 1 | 77.8% |"


def test_the_docs_table_is_the_committed_reports_and_covers_every_module_mutmut_mutates():
    """docs/extending.md's "How we know the tests bite" block is what tests/mutation.py writes from the committed
    results/mutation/report.json (its table, its totals, its commit and time); report.md holds the same table; the
    report has a row for each module [tool.mutmut] mutates, and a reason for every mutant left alive. Before any
    report is committed, the block says so and shows no table."""
    import json
    import tomllib

    from helpers import REPO
    from mutation import NOT_MEASURED, docs_block

    page = (REPO / "docs" / "extending.md").read_text()
    if not (REPO / "results" / "mutation" / "report.json").exists():  # no make mutation committed yet: no table
        assert NOT_MEASURED in page and "| `src/td3lab/" not in page
        return
    report = json.loads((REPO / "results" / "mutation" / "report.json").read_text())
    rows, meta = report["modules"], report["machine"]
    assert docs_block(rows, meta) in page
    md = (REPO / "results" / "mutation" / "report.md").read_text()
    assert table(rows) in md and f"at commit {meta['commit']}, on {meta['cpu']}" in md
    config = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["mutmut"]
    assert sorted(r["module"] for r in rows) == sorted(config["only_mutate"])
    assert "unexplained" not in md


def test_a_stopped_run_resumes_only_at_its_own_commit_on_a_clean_tree(tmp_path):
    """mutmut keeps a result and skips its mutant on the next run; a check stopped midway (exit code 2) is reset to
    be tested again, every other result stays. Uncommitted changes, at this commit or another: mutants/ starts
    empty."""
    codes = {"m.x_f__mutmut_1": 1, "m.x_f__mutmut_2": 2, "m.x_f__mutmut_3": None, "m.x_f__mutmut_4": 0}
    root = _run_dir(tmp_path / "mutants", "abc123", 60.0, codes)
    assert "1 interrupted" in prepare(root, "abc123", clean=True)
    meta = json.loads((root / "src" / "m" / "a.py.meta").read_text())
    assert meta == {"exit_code_by_key": codes | {"m.x_f__mutmut_2": None}, "other": "kept"}
    assert json.loads((root / RUN_FILE).read_text()) == {"commit": "abc123", "seconds": 60.0}

    for commit, clean, why in [("def456", False, "uncommitted changes"), ("abc123", False, "uncommitted changes")]:
        root = tmp_path / f"{commit}-{why}"
        _run_dir(root, "abc123", 60.0, codes)
        assert why in prepare(root, commit, clean=clean)
        assert [p.name for p in root.iterdir()] == [RUN_FILE]
        assert json.loads((root / RUN_FILE).read_text()) == {"commit": commit, "seconds": 0.0}


def test_the_report_waits_for_every_mutant_and_counts_every_attempts_time(tmp_path, monkeypatch):
    """With one mutant of three untested, report writes nothing and exits 3, and still adds the attempt's 90 s to
    the run's 60; the next attempt's 30 s make 180 s, the time its report would give."""
    monkeypatch.chdir(tmp_path)
    _run_dir(tmp_path / "mutants", "abc123", 60.0, {"m.x_f__mutmut_1": 1, "m.x_f__mutmut_2": None,
                                                     "m.x_f__mutmut_3": 0})
    out = tmp_path / "results"
    assert main(["report", "--out", str(out), "--seconds", "90"]) == 3
    assert not out.exists()
    assert json.loads((tmp_path / "mutants" / RUN_FILE).read_text())["seconds"] == 150.0
    from mutation import add_seconds

    assert add_seconds(tmp_path / "mutants", 30.0) == 180.0


@pytest.mark.parametrize("unchanged", [True, False])
def test_a_run_of_another_commit_rechecks_what_it_did_not_kill(tmp_path, monkeypatch, unchanged):
    """At another commit (new tests; the mutated modules as they were or changed, which mutmut handles by each
    function's hash, so the message only says which): killed (exit 1, 3) and timed out (36) stay; survived
    (0), no tests (33), interrupted (2) and suspicious (35) are reset to be tested again; untested stays
    untested. mutmut's copy of an unmutated module is removed (it copies today's), the mutated one is kept. The
    record keeps the mutants' commit and its seconds, and names the commit of the recheck."""
    codes = {"m.x_f__mutmut_1": 1, "m.x_f__mutmut_2": 3, "m.x_f__mutmut_3": 36, "m.x_f__mutmut_4": 0,
             "m.x_f__mutmut_5": 33, "m.x_f__mutmut_6": 2, "m.x_f__mutmut_7": 35, "m.x_f__mutmut_8": None}
    monkeypatch.chdir(tmp_path)
    (tmp_path / "pyproject.toml").write_text('[tool.mutmut]\nonly_mutate = ["src/m/a.py"]\n')
    for path in ("src/m/a.py", "src/m/b.py", "mutants/src/m/a.py", "mutants/src/m/b.py"):
        (tmp_path / path).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / path).write_text("x = 1\n")
    root = tmp_path / "mutants"
    (root / "src" / "m" / "a.py.meta").write_text(json.dumps({"exit_code_by_key": codes, "other": "kept"}))
    (root / RUN_FILE).write_text(json.dumps({"commit": "abc123", "seconds": 60.0}))
    asked = []
    # mutmut's words for these codes (mutmut.stats.status_by_exit_code), given here: make test has no mutmut
    words = {1: "killed", 3: "killed", 36: "timeout", 0: "survived", 33: "no tests", 2: "check was interrupted by user",
             35: "suspicious"}
    said = prepare(root, "def456", clean=True, status=words.__getitem__,
                   unchanged=lambda since, commit: asked.append((since, commit)) or unchanged)
    assert asked == [("abc123", "def456")]
    assert "rechecking the run of commit abc123 at def456" in said and "4 mutants not killed" in said
    assert ("the mutated modules unchanged" in said) == unchanged
    meta = json.loads((root / "src" / "m" / "a.py.meta").read_text())
    kept = {"m.x_f__mutmut_1": 1, "m.x_f__mutmut_2": 3, "m.x_f__mutmut_3": 36}
    assert meta["exit_code_by_key"] == kept | dict.fromkeys(f"m.x_f__mutmut_{i}" for i in range(4, 9))
    assert json.loads((root / RUN_FILE).read_text()) == {"commit": "abc123", "seconds": 60.0, "rechecked_at": "def456"}
    assert (root / "src" / "m" / "a.py").exists() and not (root / "src" / "m" / "b.py").exists()


def test_mutated_unchanged_reads_git_for_the_mutated_modules_only():
    """Between a commit and itself they are unchanged; between the repository's first commit and HEAD they are not
    (they were written since); between HEAD and HEAD~ when HEAD changed none of them, unchanged."""
    import subprocess

    from mutation import mutated_modules, mutated_unchanged

    def git(*args: str) -> str:
        return subprocess.run(["git", *args], capture_output=True, text=True).stdout

    head = git("rev-parse", "HEAD").strip()
    first = git("rev-list", "--max-parents=0", "HEAD").split()[0]
    assert mutated_unchanged(head, head)
    assert not mutated_unchanged(first, head)
    touched = git("diff", "--name-only", "HEAD~", "HEAD").split()
    assert mutated_unchanged("HEAD~", head) == (not set(touched) & set(mutated_modules()))


def _item(module: str, name: str, fixtures: dict | None = None):
    from types import SimpleNamespace

    return SimpleNamespace(nodeid=f"tests/{module}.py::{name}", module=SimpleNamespace(__name__=module),
                           _fixtureinfo=SimpleNamespace(name2fixturedefs=fixtures or {}))


def test_a_mutant_runs_the_cheapest_tests_that_reach_it_up_to_its_budget_cheapest_module_first():
    """Seconds each test costs run alone: module test_a's a, b (0.5 s, 0.8 s), test_d's d (0.3 s), test_c's c and one
    (2 s, 1 s), and two slow ones (15 s, 20 s). On a 10 s budget the cheapest fit in order, d 0.3, a 0.5, b 0.8,
    one 1.0, c 2.0 (4.6 s in all); the 15 s one would pass 10 s, so it and the 20 s one are left out. What is kept
    runs cheapest module first (test_d 0.3 s, test_a 1.3 s, test_c 3 s), each module's cheapest test first. A
    budget of 1.5 s keeps d, a (0.8 s; b would make it 1.6 s). Where only slow tests reach the mutant, the cheapest
    runs alone; exactly at the budget is within it."""
    from conftest import MUTANT_BUDGET_S, mutant_selection

    a, b, d = _item("test_a", "a"), _item("test_a", "b"), _item("test_d", "d")
    c, one = _item("test_c", "c"), _item("test_c", "one")
    slow, bound = _item("test_s", "slow"), _item("test_s", "bound")
    cost = {a.nodeid: 0.5, b.nodeid: 0.8, d.nodeid: 0.3, c.nodeid: 2.0, one.nodeid: 1.0, slow.nodeid: 20.0,
            bound.nodeid: 15.0}
    assert MUTANT_BUDGET_S == 10.0
    kept, left_out = mutant_selection([slow, a, c, bound, b, one, d], cost)
    assert kept == [d, a, b, one, c] and left_out == [slow, bound]
    kept, left_out = mutant_selection([slow, a, c, bound, b, one, d], cost, budget=1.5)
    assert kept == [d, a] and left_out == [slow, c, bound, b, one]
    kept, left_out = mutant_selection([slow, bound], cost)
    assert kept == [bound] and left_out == [slow]
    kept, left_out = mutant_selection([a, b, d], cost, budget=1.6)
    assert kept == [d, a, b] and left_out == []


def test_a_mutant_runs_its_own_modules_tests_first_and_the_cheapest_others_in_what_is_left():
    """The same tests, for a mutant of a module whose own tests are test_c (c 2 s, one 1 s): on a 10 s budget all of
    4.6 s fit as before. On 3.5 s, test_c's one and c come first (3 s), then of the others d (0.3 s: 3.3 s) fits
    and a (3.8 s) and b do not, where without ``own`` d, a, b, one (2.6 s) would have run and c not. On 1.5 s, one
    (1 s) then d (1.3 s); a would pass it. Kept, they run cheapest module first as before. A mutant's own test
    module is test_ and its module's last name."""
    from conftest import mutant_selection, own_test_module

    a, b, d = _item("test_a", "a"), _item("test_a", "b"), _item("test_d", "d")
    c, one = _item("test_c", "c"), _item("test_c", "one")
    slow, bound = _item("test_s", "slow"), _item("test_s", "bound")
    cost = {a.nodeid: 0.5, b.nodeid: 0.8, d.nodeid: 0.3, c.nodeid: 2.0, one.nodeid: 1.0, slow.nodeid: 20.0,
            bound.nodeid: 15.0}
    items = [slow, a, c, bound, b, one, d]
    assert mutant_selection(items, cost, own="test_c")[0] == [d, a, b, one, c]
    assert mutant_selection(items, cost, budget=3.5)[0] == [d, one, a, b]  # test_c's 1 s before test_a's 1.3 s
    kept, left_out = mutant_selection(items, cost, budget=3.5, own="test_c")
    assert kept == [d, one, c] and left_out == [slow, a, bound, b]
    assert mutant_selection(items, cost, budget=1.5, own="test_c")[0] == [d, one]
    assert own_test_module("td3lab.loop.xǁTrainerǁopen__mutmut_4") == "test_loop"
    assert own_test_module("td3lab.analysis.loops.x_write_loops__mutmut_1") == "test_loops"
    assert own_test_module("td3lab.buffer.x_sample__mutmut_12") == "test_buffer"

def test_a_mutants_cpu_limit_is_sized_from_the_tests_it_runs_and_never_passes_mutmuts():
    """A mutant that has used 3.2 CPU s and keeps 4.6 s of tests may reach 3.2 + 4 * 4.6 + 10 = 31.6, so 32 CPU s
    (rounded up, RLIMIT_CPU counts whole seconds); under mutmut's limit of 20 it stays 20; with no limit it is 32."""
    import resource

    from conftest import MUTANT_CPU_CONSTANT_S, MUTANT_CPU_FACTOR, mutant_cpu_limit

    assert (MUTANT_CPU_FACTOR, MUTANT_CPU_CONSTANT_S) == (4.0, 10.0)
    assert mutant_cpu_limit(3.2, 4.6, 100) == 32
    assert mutant_cpu_limit(3.2, 4.6, 20) == 20
    assert mutant_cpu_limit(3.2, 4.6, resource.RLIM_INFINITY) == 32
    assert mutant_cpu_limit(0.0, 0.0, 100) == 10


def test_a_tests_cost_counts_the_setup_of_the_fixtures_it_uses():
    """mutmut times a test's call only; a test's cost adds the setup of each fixture it uses, as recorded in mutmut's
    stats run: the override nearest the test (the last definition), nothing for a fixture with no record."""
    from types import SimpleNamespace

    from conftest import fixture_key, standalone_costs

    outer = SimpleNamespace(baseid="", argname="study")
    inner = SimpleNamespace(baseid="tests/test_a.py", argname="study")
    tmp = SimpleNamespace(baseid="", argname="tmp_path")
    uses = _item("test_a", "uses", {"study": [outer, inner], "tmp_path": [tmp]})
    plain = _item("test_a", "plain")
    fixtures = {fixture_key(outer): 50.0, fixture_key(inner): 21.0}
    costs = standalone_costs([uses, plain], {uses.nodeid: 0.25, plain.nodeid: 0.5}, fixtures)
    assert costs == {uses.nodeid: 21.25, plain.nodeid: 0.5}
    assert fixture_key(inner) == "tests/test_a.py::study"
