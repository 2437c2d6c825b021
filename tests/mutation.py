"""``make mutation``'s report: mutmut's results (``mutants/**/*.meta``) a module, and every mutant that survived.

    python tests/mutation.py --out results/mutation

run from the repository root after ``mutmut run``, writes ``report.md`` (the table a module, then each survivor
with its changed lines and why it stays alive) and ``report.json``. The reason comes from
tests/mutation_survivors.yaml (mutant name: "equivalent: why" or "alive: why"); a survivor without one reads
"unexplained". A module's score is its killed mutants (timeouts included: a mutant that makes a test hang is
caught) over its mutants that are not equivalent. A mutant no test reaches ("no tests") counts as not killed.
With ``--docs PAGE`` it also writes the table into PAGE's ``results:mutation`` block (``docs_block``), with the
commit, the CPU and the run's wall time (``--seconds``, which make mutation measures) that the report records.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
from collections import Counter
from pathlib import Path

import yaml

KILLED, TIMEOUT, SURVIVED, NO_TESTS = "killed", "timeout", "survived", "no tests"
SURVIVORS_FILE = Path("tests/mutation_survivors.yaml")
NOT_MEASURED = "Not measured yet: `make mutation` writes this table."  # the docs block before any report


def status_of(exit_code: int | None) -> str:
    from mutmut.stats import status_by_exit_code

    return status_by_exit_code[exit_code]


def results(root: Path = Path("mutants")) -> dict[str, dict[str, str]]:
    """{module path: {mutant name: status}} from mutmut's meta files."""
    out = {}
    for meta in sorted(root.rglob("*.py.meta")):
        module = meta.relative_to(root).as_posix().removesuffix(".meta")
        codes = json.loads(meta.read_text())["exit_code_by_key"]
        out[module] = {name: status_of(code) for name, code in codes.items()}
    return out


def changed_lines(name: str, module: str) -> list[str]:
    """The mutant's changed lines (``+``), as ``mutmut show`` prints them."""
    from mutmut.mutation.diff_apply import get_diff_for_mutant

    diff = get_diff_for_mutant(name, path=module).splitlines()
    return [line[1:].strip() for line in diff if line.startswith("+") and not line.startswith("+++")]


def summarise(by_module: dict[str, dict[str, str]], reasons: dict[str, str]) -> list[dict]:
    rows = []
    for module, statuses in by_module.items():
        counts = Counter(statuses.values())
        alive = [n for n, s in statuses.items() if s not in (KILLED, TIMEOUT)]
        equivalent = sum(reasons.get(n, "").startswith("equivalent") for n in alive)
        caught = counts[KILLED] + counts[TIMEOUT]
        scored = len(statuses) - equivalent
        rows.append({"module": module, "mutants": len(statuses), "killed": counts[KILLED],
                     "timed out": counts[TIMEOUT], "survived": counts[SURVIVED], "no tests": counts[NO_TESTS],
                     "other": len(statuses) - caught - counts[SURVIVED] - counts[NO_TESTS],
                     "equivalent": equivalent, "score": caught / scored if scored else 1.0, "alive": alive})
    return rows


def table(rows: list[dict]) -> str:
    cols = ["module", "mutants", "killed", "timed out", "survived", "no tests", "other", "equivalent"]
    lines = ["| " + " | ".join([*cols, "killed of the non-equivalent"]) + " |", "|" + "---|" * (len(cols) + 1)]
    for r in rows:
        lines.append("| " + " | ".join([f"`{r['module']}`", *(str(r[c]) for c in cols[1:]),
                                        f"{100 * r['score']:.1f}%"]) + " |")
    return "\n".join(lines)


def machine() -> dict:
    """The commit the mutants were made from, the CPU and its cores, and mutmut's version: what a score is read at."""
    from importlib.metadata import version

    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    info = Path("/proc/cpuinfo")
    names = [line.split(":", 1)[1].strip() for line in (info.read_text().splitlines() if info.exists() else [])
             if line.startswith("model name")]
    return {"commit": commit or "not recorded", "cpu": (names or [platform.processor()])[0] or "not recorded",
            "cores": os.cpu_count() or 1, "mutmut": version("mutmut")}


def provenance(meta: dict) -> str:
    took = f"{meta['seconds'] / 60:.0f} minutes" if meta.get("seconds") else "time not recorded"
    return (f"mutmut {meta['mutmut']} at commit {meta['commit']}, on {meta['cpu']} ({meta['cores']} cores), "
            f"{took} for `make mutation`")


def docs_block(rows: list[dict], meta: dict) -> str:
    """The docs' results:mutation block: the per-module table and where it was measured, from report.json."""
    caught = sum(r["killed"] + r["timed out"] for r in rows)
    scored = sum(r["mutants"] - r["equivalent"] for r in rows)
    return ("<!-- results:mutation:start (make mutation) -->\n"
            f"{table(rows)}\n\n"
            f"All modules: {caught} of the {scored} mutants that are not equivalent killed "
            f"({100 * caught / scored:.1f}%); {provenance(meta)}. Each survivor and why it stays alive: "
            "[results/mutation/report.md](../results/mutation/report.md).\n"
            "<!-- results:mutation:end -->")


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--docs", type=Path, help="a page with results:mutation markers for the table")
    parser.add_argument("--seconds", type=float, help="the mutmut run's wall time")
    args = parser.parse_args(argv)
    by_module = results()
    if not by_module:
        print("mutation: no mutmut results under mutants/ (run mutmut run first)", file=sys.stderr)
        return 2
    if args.docs is not None:
        from td3lab.analysis.blocks import check_page

        check_page(args.docs, "mutation")  # before anything is written
    reasons = yaml.safe_load(SURVIVORS_FILE.read_text()) if SURVIVORS_FILE.exists() else {}
    rows = summarise(by_module, reasons or {})
    meta = machine() | {"seconds": args.seconds}
    md = ["# Mutation testing: how we know the tests bite", "",
          "`make mutation` (mutmut 3 over the modules behind every verdict and every update; tests/mutation.py "
          f"writes this file): {provenance(meta)}.", "", table(rows), "", "## The mutants that stay alive", ""]
    for r in rows:
        for name in r["alive"]:
            lines = "; ".join(f"`{line}`" for line in changed_lines(name, r["module"])) or "(a line removed)"
            md.append(f"- `{name}` ({by_module[r['module']][name]}): {lines}: "
                      f"{(reasons or {}).get(name, 'unexplained')}")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "report.md").write_text("\n".join(md) + "\n")
    (args.out / "report.json").write_text(json.dumps({"machine": meta, "modules": rows}, indent=1) + "\n")
    if args.docs is not None:
        from td3lab.analysis.blocks import replace_block

        replace_block(args.docs, "mutation", docs_block(rows, meta))
    print(table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
