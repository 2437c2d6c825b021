"""``make mutation``'s report: mutmut's results (``mutants/**/*.meta``) a module, and every mutant that survived.

    python tests/mutation.py --out results/mutation

run from the repository root after ``mutmut run``, writes ``report.md`` (the table a module, then each survivor
with its changed lines and why it stays alive) and ``report.json``. The reason comes from
tests/mutation_survivors.yaml (mutant name: "equivalent: why" or "alive: why"); a survivor without one reads
"unexplained". A module's score is its killed mutants (timeouts included: a mutant that makes a test hang is
caught) over its mutants that are not equivalent. A mutant no test reaches ("no tests") counts as not killed.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

import yaml

KILLED, TIMEOUT, SURVIVED, NO_TESTS = "killed", "timeout", "survived", "no tests"
SURVIVORS_FILE = Path("tests/mutation_survivors.yaml")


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


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    by_module = results()
    if not by_module:
        print("mutation: no mutmut results under mutants/ (run mutmut run first)", file=sys.stderr)
        return 2
    reasons = yaml.safe_load(SURVIVORS_FILE.read_text()) if SURVIVORS_FILE.exists() else {}
    rows = summarise(by_module, reasons or {})
    md = ["# Mutation testing: how we know the tests bite", "",
          "`make mutation` (mutmut 3 over the modules behind every verdict and every update; tests/mutation.py "
          "writes this file).", "", table(rows), "", "## The mutants that stay alive", ""]
    for r in rows:
        for name in r["alive"]:
            lines = "; ".join(f"`{line}`" for line in changed_lines(name, r["module"])) or "(a line removed)"
            md.append(f"- `{name}` ({by_module[r['module']][name]}): {lines}: "
                      f"{(reasons or {}).get(name, 'unexplained')}")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "report.md").write_text("\n".join(md) + "\n")
    (args.out / "report.json").write_text(json.dumps(
        [{k: v for k, v in r.items() if k != "alive"} | {"alive": r["alive"]} for r in rows], indent=1) + "\n")
    print(table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
