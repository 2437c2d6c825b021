"""make mutation's report (tests/mutation.py): a module's score, worked out by hand."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from mutation import summarise, table  # noqa: E402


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
