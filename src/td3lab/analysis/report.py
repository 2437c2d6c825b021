"""A study's report, as a pipeline: ``build`` reads the runs and summarises them (the summary and per-run tables,
the curves, the performance profile); ``write_report`` writes the figures (PNG and PDF: figures.py), summary.csv,
summary_runs.csv, curves.csv and summary.md (tables.py, captions.py), and returns what it wrote (``Report``).

One section a env: runs of different envs are never in one statistic.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from td3lab.analysis.captions import caption, claim_lines
from td3lab.analysis.claims import StudyClaims, find_claims, read_claims, rules, walk_returns
from td3lab.analysis.curves import curves as make_curves
from td3lab.analysis.curves import performance_profile
from td3lab.analysis.figures import counted_runs, cut_at_compared_step, env_window, save_figures
from td3lab.analysis.figures import figures as make_figures
from td3lab.analysis.load import AnalysisError, Runs, load_runs
from td3lab.analysis.stats import N_BOOT, summarize
from td3lab.analysis.tables import columns_section, markdown_table, per_seed_table


def study_claims(runs: Runs, claims=None) -> list[StudyClaims]:
    """The claims these runs are checked against: ``claims`` (a file, or a list of them) where given, else every
    shipped claims file (sweeps/claims) that lists one of the runs' studies; each is a section of the report."""
    if isinstance(claims, StudyClaims):
        return [claims]
    if isinstance(claims, list | tuple):
        return [c if isinstance(c, StudyClaims) else read_claims(c) for c in claims]
    if claims is not None:
        return [read_claims(claims)]
    return find_claims(sorted({str(s) for s in runs.runs["study"]}))


def build(path: str | Path | Runs, include_running: bool = False, n_boot: int = N_BOOT,
          window: int | None = None, last_n: int = 10, last_frac: float = 0.2,
          claims: str | Path | StudyClaims | list[StudyClaims] | None = None
          ) -> tuple[Runs, pd.DataFrame, pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """The runs, the summary and per-run tables, the curves and the performance profile of the study at ``path``
    (or of runs already loaded); the outcome fractions where a claims file (``study_claims``) gives the env's
    walk_return."""
    runs = path if isinstance(path, Runs) else load_runs(path)
    if not len(runs.evals):
        raise AnalysisError(f"no run under {path} has an evaluation yet")
    files = study_claims(runs, claims)
    summary, table = summarize(runs, include_running=include_running, n_boot=n_boot, last_n=last_n,
                               last_frac=last_frac, walk_returns=walk_returns(files))
    # The curves are of the runs the table counts (not failed ones), cut where the table compares them.
    shown = cut_at_compared_step(counted_runs(runs, table), summary)
    curves = pd.concat([make_curves(shown.env(e), window or env_window(runs, e)) for e in shown.envs],
                       ignore_index=True) if len(shown.runs) else make_curves(shown, window or 100)
    profile = performance_profile(table[table["included"]] if len(table) else table, n_boot)
    return runs, summary, table, curves, profile


@dataclass(frozen=True)
class Report:
    """What ``write_report`` wrote, and what ``td3lab report`` prints of it: the summary (one row a configuration
    per env), the report's directory, the notes (runs read twice, failed or left out) and each env's table as
    summary.md shows it (the seed study's measures only on the env a claims file speaks for), by env."""

    summary: pd.DataFrame
    out: Path
    notes: list[str]
    tables: dict[str, str]


def write_report(path: str | Path, out: str | Path | None = None, n_boot: int = N_BOOT,
                 include_running: bool = False, last_n: int = 10, last_frac: float = 0.2,
                 claims=None, figures: bool = True) -> Report:
    """Load every run under ``path`` and write the report to ``out`` (default reports/<study>); the study's
    claims checked where a claims file speaks for it (``study_claims``). ``figures=False`` writes the tables only
    (summary.csv, summary_runs.csv, curves.csv, summary.md: the same files, the same bytes), for a notebook or a
    check that reads numbers; drawing the figures is most of a report's time."""
    runs = load_runs(path)
    files = study_claims(runs, claims)
    runs, summary, table, curves, profile = build(runs, include_running, n_boot, last_n=last_n,
                                                  last_frac=last_frac, claims=files)
    studies = sorted({str(s) for s in runs.runs["study"]})
    out = Path(out) if out is not None else Path("reports") / "_".join(studies)
    out.mkdir(parents=True, exist_ok=True)
    if figures:
        save_figures(make_figures(runs, summary, table, curves, profile, last_n=last_n, last_frac=last_frac), out)
    summary.to_csv(out / "summary.csv", index=False)
    table.to_csv(out / "summary_runs.csv", index=False)
    pd.concat([curves, profile], ignore_index=True).to_csv(out / "curves.csv", index=False)
    md, notes, tables = _summary_md(runs, summary, table, files, ", ".join(studies), n_boot, last_n, last_frac)
    (out / "summary.md").write_text(md)
    return Report(summary, out, notes, tables)


def _summary_md(runs: Runs, summary: pd.DataFrame, table: pd.DataFrame, files: list[StudyClaims], title: str,
                n_boot: int, last_n: int, last_frac: float) -> tuple[str, list[str], dict[str, str]]:
    """summary.md: a section an env (its table, caption, per-run table and the claims files that speak for it),
    then the columns explained; with the notes and each env's table."""
    md, notes, tables = [f"# {title}\n"], [f"read twice, counted once: {d}" for d in runs.duplicates], {}
    for env_id in runs.envs:
        s, t = summary[summary["env_id"] == env_id], table[table["env_id"] == env_id]
        lines = caption(s, t, n_boot, last_n, last_frac)
        notes += [f"{env_id}: {line}" for line in lines if line.startswith(("Failed", "Not in"))]
        ours = [c for c in files if c.env == env_id]
        tables[env_id] = markdown_table(s, bool(ours))
        md += [f"\n## {env_id}\n\n", tables[env_id], "\n", *(f"- {line}\n" for line in lines)]
        md += ["\n", per_seed_table(t, bool(ours))]
        for study in ours:
            md += _claims_section(runs, s, t, env_id, study, last_frac)
    md += columns_section(table, last_n, last_frac)
    return "".join(md), notes, tables


def _claims_section(runs: Runs, s: pd.DataFrame, t: pd.DataFrame, env_id: str, study: StudyClaims,
                    last_frac: float) -> list[str]:
    """One claims file's section of an env (``s``, ``t``: its summary and per-run rows): the claims' rows of the
    table where they are not all of it, each claim's line, the claims not run here and the verdict rules; none
    where no configuration it names ran."""
    if not {c.configuration for c in study.claims} & set(s["name"]):
        return []
    answered = claim_lines(s, t, runs.evals[runs.evals["env_id"] == env_id], study, runs.swept,
                           last_frac, runs.episodes[runs.episodes["env_id"] == env_id])
    missing = [c.configuration for c in study.claims if c.configuration not in answered]
    not_run = [f"\nNot run here: {', '.join(missing)} (claims of {study.path.name}).\n"] if missing else []
    rows = s[s["name"].isin({"baseline", *answered})]  # the claims' rows, if not the whole table
    sub = [markdown_table(rows, True), "\n"] if len(rows) < len(s) else []
    return [f"\n### {study.title}\n\n", *sub, *(f"- {line}\n" for line in answered.values()), *not_run,
            f"\n{rules(study)}\n"]


__all__ = ["Report", "build", "study_claims", "write_report"]
