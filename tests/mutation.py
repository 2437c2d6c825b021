"""``make mutation``'s bookkeeping and report: mutmut's results (``mutants/**/*.meta``) a module, and every mutant
that survived.

    python tests/mutation.py prepare
    python tests/mutation.py report --out results/mutation [--docs PAGE] [--seconds S]

``prepare`` (before ``mutmut run``) keeps mutants/ where it holds an unfinished run of this very commit on a clean
tree, so a run stopped by a crash, a Ctrl-C or a bench resumes where it stopped (mutmut skips a mutant with a result;
one whose check was interrupted is reset to be tested again). Where the run is of another commit, it rechecks:
every mutant not killed is reset to be tested again against today's tests and today's other modules (mutmut finds
the new tests and which functions they reach), the killed ones stay killed, and the report names both commits; in a
mutated module that changed, mutmut itself makes the changed functions' mutants afresh (it keys a function's results
on its source's hash). Anything else (uncommitted changes, no run yet) starts afresh.

``report`` (after it) adds the attempt's wall time (``--seconds``, which make mutation measures) to the run's, and,
once every mutant has a result, writes ``report.md`` (the table a module, then each survivor with its changed lines
and why it stays alive) and ``report.json``; with mutants still untested it writes nothing and exits 3. The reason
comes from tests/mutation_survivors.yaml (mutant name: "equivalent: why" or "alive: why"); a survivor without one
reads "unexplained". A module's score is its killed mutants (timeouts included: a mutant that makes a test hang is
caught) over its mutants that are not equivalent. A mutant no test reaches ("no tests") counts as not killed. With
``--docs PAGE`` it also writes the table into PAGE's ``results:mutation`` block (``docs_block``), with the commit,
the CPU and the run's wall time that the report records.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
from collections import Counter
from collections.abc import Callable
from pathlib import Path

import yaml

KILLED, TIMEOUT, SURVIVED, NO_TESTS = "killed", "timeout", "survived", "no tests"
INTERRUPTED_EXIT_CODE = 2  # mutmut's code for a check stopped by the user: reset by prepare, to be tested again
RUN_FILE = "td3lab-run.json"  # in mutants/: the commit the run's mutants were made from, its seconds so far
SURVIVORS_FILE = Path("tests/mutation_survivors.yaml")
NOT_MEASURED = "Not measured yet: `make mutation` writes this table."  # the docs block before any report


def status_of(exit_code: int | None) -> str:
    from mutmut.stats import status_by_exit_code

    return status_by_exit_code[exit_code]


def exit_codes(root: Path = Path("mutants")) -> dict[str, dict[str, int | None]]:
    """{module path: {mutant name: the exit code of its tests, None before it was tested}} from mutmut's meta files."""
    return {meta.relative_to(root).as_posix().removesuffix(".meta"): json.loads(meta.read_text())["exit_code_by_key"]
            for meta in sorted(root.rglob("*.py.meta"))}


def results(codes: dict[str, dict[str, int | None]]) -> dict[str, dict[str, str]]:
    """{module path: {mutant name: status}}, mutmut's word for each exit code."""
    return {module: {name: status_of(code) for name, code in by_name.items()} for module, by_name in codes.items()}


def recorded_run(root: Path) -> dict:
    """make mutation's record of the run in ``root``: the commit its mutants were made from, its seconds so far, and
    the commit its survivors were last rechecked at (if they were); {} before any run."""
    run_file = root / RUN_FILE
    return json.loads(run_file.read_text()) if run_file.exists() else {}


def mutated_modules() -> list[str]:
    """The modules mutmut mutates: pyproject.toml's [tool.mutmut] only_mutate."""
    import tomllib

    return tomllib.loads(Path("pyproject.toml").read_text())["tool"]["mutmut"]["only_mutate"]


def mutated_unchanged(since: str, commit: str) -> bool:
    """None of the mutated modules differs between the two commits: the run's mutants are still today's."""
    diff = subprocess.run(["git", "diff", "--quiet", since, commit, "--", *mutated_modules()], capture_output=True)
    return diff.returncode == 0


def refresh_unmutated(root: Path) -> None:
    """Remove mutmut's copies of src/'s other files (mutmut copies a file only where it has none), so that the
    recheck runs against today's code around the mutated modules."""
    mutated = {Path(m) for m in mutated_modules()}
    for path in Path("src").rglob("*"):
        if path.is_file() and path not in mutated:
            (root / path).unlink(missing_ok=True)


def reset_results(root: Path, reset: Callable[[int | None], bool]) -> int:
    """Set to None (to be tested again) every mutant result in ``root`` that ``reset`` picks; how many."""
    count = 0
    for meta in root.rglob("*.py.meta"):
        data = json.loads(meta.read_text())
        picked = [name for name, code in data["exit_code_by_key"].items() if code is not None and reset(code)]
        if picked:
            data["exit_code_by_key"] |= dict.fromkeys(picked)
            meta.write_text(json.dumps(data, indent=4))
            count += len(picked)
    return count


def prepare(root: Path, commit: str, clean: bool, unchanged: Callable[[str, str], bool] = mutated_unchanged,
            status: Callable[[int | None], str] = status_of) -> str:
    """Resume the run in ``root`` if it was made from ``commit`` and the tree is ``clean``; recheck what it did not
    kill if it was made from another commit; else start afresh. ``status``: mutmut's word for an exit code. Returns
    what it did, for make mutation's output."""
    recorded = recorded_run(root)
    made = recorded.get("commit")
    if clean and commit and made == commit:
        reset = reset_results(root, lambda code: code == INTERRUPTED_EXIT_CODE)
        return f"resuming the run of commit {commit} ({reset} interrupted checks to test again)"
    if clean and commit and made:
        reset = reset_results(root, lambda code: status(code) not in (KILLED, TIMEOUT))
        refresh_unmutated(root)
        (root / RUN_FILE).write_text(json.dumps(recorded | {"rechecked_at": commit}) + "\n")
        changed = ("the mutated modules unchanged" if unchanged(made, commit) else
                   "a mutated module changed: mutmut makes its changed functions' mutants afresh")
        return (f"rechecking the run of commit {made} at {commit} ({changed}): {reset} mutants not killed to test "
                "against today's tests and code")
    shutil.rmtree(root, ignore_errors=True)
    root.mkdir(parents=True)
    (root / RUN_FILE).write_text(json.dumps({"commit": commit, "seconds": 0.0}) + "\n")
    return f"starting afresh ({'uncommitted changes' if not clean else 'no run yet'})"


def add_seconds(root: Path, seconds: float | None) -> float | None:
    """The run's wall time so far, this attempt's ``seconds`` added (None where an attempt was not timed)."""
    recorded = recorded_run(root)
    so_far = recorded.get("seconds")
    total = None if seconds is None or so_far is None else so_far + seconds
    if recorded:
        (root / RUN_FILE).write_text(json.dumps(recorded | {"seconds": total}) + "\n")
    return total


def untested(codes: dict[str, dict[str, int | None]]) -> int:
    """How many mutants have no result yet: never tested (None) or their check interrupted."""
    return sum(code is None or code == INTERRUPTED_EXIT_CODE for by_name in codes.values() for code in by_name.values())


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


def machine(recorded: dict) -> dict:
    """The commit the mutants were made from (and the one their survivors were rechecked at), the CPU and its
    cores, and mutmut's version: what a score is read at."""
    from importlib.metadata import version

    def short(commit: str | None) -> str | None:
        if not commit:
            return None
        rev = subprocess.run(["git", "rev-parse", "--short", commit], capture_output=True, text=True)
        return rev.stdout.strip() or None

    info = Path("/proc/cpuinfo")
    names = [line.split(":", 1)[1].strip() for line in (info.read_text().splitlines() if info.exists() else [])
             if line.startswith("model name")]
    return {"commit": short(recorded.get("commit")) or "not recorded",
            "rechecked_at": short(recorded.get("rechecked_at")),
            "cpu": (names or [platform.processor()])[0] or "not recorded",
            "cores": os.cpu_count() or 1,
            "mutmut": version("mutmut")}


def provenance(meta: dict) -> str:
    took = f"{meta['seconds'] / 60:.0f} minutes" if meta.get("seconds") else "time not recorded"
    rechecked = (f", the mutants it did not kill rechecked at commit {meta['rechecked_at']}"
                 if meta.get("rechecked_at") else "")
    return (f"mutmut {meta['mutmut']} at commit {meta['commit']}, on {meta['cpu']} ({meta['cores']} cores){rechecked}, "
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
    commands = parser.add_subparsers(dest="command", required=True)
    commands.add_parser("prepare", help="resume mutants/ if it holds this commit's run, else clear it")
    report = commands.add_parser("report", help="write the report once every mutant has a result")
    report.add_argument("--out", type=Path, required=True)
    report.add_argument("--docs", type=Path, help="a page with results:mutation markers for the table")
    report.add_argument("--seconds", type=float, help="this attempt's mutmut run's wall time")
    args = parser.parse_args(argv)
    root = Path("mutants")
    if args.command == "prepare":
        commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain"], capture_output=True, text=True).stdout.strip()
        print(f"mutation: {prepare(root, commit, clean=not dirty)}")
        return 0
    seconds = add_seconds(root, args.seconds)
    codes = exit_codes(root)
    if not codes:
        print("mutation: no mutmut results under mutants/ (run mutmut run first)", file=sys.stderr)
        return 2
    left = untested(codes)
    if left:
        total = sum(len(by_name) for by_name in codes.values())
        print(f"mutation: {left} of {total} mutants not tested yet; nothing written (make mutation resumes them)",
              file=sys.stderr)
        return 3
    if args.docs is not None:
        from td3lab.analysis.blocks import check_page

        check_page(args.docs, "mutation")  # before anything is written
    by_module = results(codes)
    reasons = yaml.safe_load(SURVIVORS_FILE.read_text()) if SURVIVORS_FILE.exists() else {}
    rows = summarise(by_module, reasons or {})
    meta = machine(recorded_run(root)) | {"seconds": seconds}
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
