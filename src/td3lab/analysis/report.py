"""A study's report: the figures (PNG and PDF), summary.csv, summary_runs.csv, curves.csv and summary.md.

One section a env: runs of different envs are never in one statistic.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import matplotlib.pyplot as plt
import pandas as pd

from td3lab import schema
from td3lab.analysis import plots
from td3lab.analysis.captions import caption, claim_lines, made_by
from td3lab.analysis.claims import StudyClaims, find_claims, read_claims, rules, walk_returns
from td3lab.analysis.curves import curves as make_curves
from td3lab.analysis.curves import performance_profile, run_series
from td3lab.analysis.load import SEP, AnalysisError, Runs, load_runs
from td3lab.analysis.stats import N_BOOT, summarize
from td3lab.analysis.tables import columns_section, markdown_table, per_seed_table


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_")


BUDGET = "train.total_steps"


def swept_keys(runs: Runs) -> list[tuple[str, str, int | None]]:
    """(name, key, budget) where exactly one numeric key differs among the configurations of one name and one
    step budget; the budget is None when every run has the same one. A longer baseline beside a tau sweep
    (Stage 2's 1M runs beside Stage 1's 300k) then leaves the sweep's figure in place, drawn per budget."""
    by_budget = BUDGET in runs.varying
    keys = [k for k in runs.varying if k not in schema.BUDGET_KEYS]  # a budget is never a swept dose
    out = []
    for group, g in runs.runs.groupby(["env_id", "name", *([BUDGET] if by_budget else [])]):
        name, budget = group[1], (int(group[2]) if by_budget else None)
        differ = [k for k in keys if g[k].astype(str).nunique() > 1]
        if len(differ) == 1 and pd.to_numeric(g[differ[0]], errors="coerce").notna().all() and \
                g[differ[0]].nunique() >= 2:
            out.append((name, differ[0], budget))
    return out


def env_window(runs: Runs, env_id: str, default: int = 100) -> int:
    """The moving-average window of an env's training returns: its runs' env.solve_window (100 on BipedalWalker,
    10 on Pendulum, where 75 episodes never fill 100), ``default`` where its runs disagree."""
    w = runs.runs.loc[runs.runs["env_id"] == env_id, "solve_window"].dropna().astype(int).unique()
    return int(w[0]) if len(w) == 1 else default


def seed_group(runs: Runs, rows: pd.DataFrame, curve: str, window: int, color: str, label: str,
               centre_only: bool = False) -> dict:
    """A panel group of plots.seed_panels: the runs of ``rows`` (per-run table rows) by seed, their ``curve`` and
    each one's dominant outcome."""
    t = rows.sort_values("seed") if len(rows) else rows
    return {"label": label, "color": color, "centre_only": centre_only,
            "series": run_series(runs, list(t["run_dir"]), curve, window) if len(t) else [],
            "marks": [plots.dominant_outcome(r) for _, r in t.iterrows()] if len(t) else []}


def included_runs(table: pd.DataFrame, column: str, value: str) -> pd.DataFrame:
    """The per-run table's rows counted in the statistics whose ``column`` is ``value``."""
    return table[(table[column] == value) & table["included"]] if len(table) else table


SEED_FIGURES = [  # (file stem, curve, what it shows, x label, one x axis for all panels)
    ("eval_returns", "eval_mean", "evaluation return during training (deterministic policy)", "env steps", True),
    ("training_returns", "train_return_ma_episode", "training return, {window}-episode moving average (full windows "
     "only)", "episode", False),
]
SEED_LEGEND = (f"thin: each seed; bold: their mean where every seed has a value; a band (95% bootstrap) only from "
               f"{plots.MIN_BAND_RUNS} seeds on")


def counted_runs(runs: Runs, table: pd.DataFrame) -> Runs:
    """The runs the per-run table counts in its statistics (not failed or left-out ones)."""
    return runs.where(runs.runs["run_dir"].isin(table.loc[table["included"], "run_dir"]) if len(table)
                      else runs.runs["run_dir"].isna())


def seed_figures(runs: Runs, table: pd.DataFrame, order: list[str], env_id: str, window: int,
                 summary: pd.DataFrame) -> dict[str, plt.Figure]:
    """The study's two figures as small multiples, one panel a configuration (the baseline's mean drawn in every
    panel): the evaluation return against env steps, and the training return's moving average against episodes,
    each panel's axis ending where its own runs end."""
    palette = plots.colors(order)
    base = next((c for c in order if palette[c] == plots.BASELINE_COLOR), None)
    at = summary["compared_at_step"].dropna() if "compared_at_step" in summary else pd.Series(dtype=float)
    cut = f", cut at step {int(at.iloc[0]):,}" if len(at) else ""
    if len(at):  # unfinished runs included: every run drawn to the step the table compares them at
        runs = dataclasses.replace(runs, episodes=runs.episodes[runs.episodes["global_step"] <= at.iloc[0]],
                                   evals=runs.evals[runs.evals["global_step"] <= at.iloc[0]])
    marks = bool(len(table)) and table["walks"].notna().any()
    figs = {}
    for stem, curve, what, xlabel, sharex in SEED_FIGURES:
        panels = []
        for config in order:
            mine = included_runs(table, "configuration", config)
            groups = [seed_group(runs, mine, curve, window, palette[config], config)]
            if base is not None and config != base:
                groups.insert(0, seed_group(runs, included_runs(table, "configuration", base), curve, window,
                                            palette[base], f"{base}: mean, in every panel", centre_only=True))
            xmax = float(mine["episodes"].max()) if not sharex and len(mine) else None
            panels.append({"title": config, "groups": groups, "xmax": xmax})
        ncols = 3 if len(panels) > 4 else max(1, min(len(panels), 2))
        rows = [panels[i:i + ncols] for i in range(0, len(panels), ncols)]
        figs[stem] = plots.seed_panels(rows, f"{env_id} {what.format(window=window)}{cut}\n{SEED_LEGEND}", xlabel,
                                       "return per episode", sharex=sharex, marks=marks, steps=sharex)
    return figs


def figures(runs: Runs, summary: pd.DataFrame, table: pd.DataFrame, curves: pd.DataFrame,
            profile: pd.DataFrame, window: int | None = None, last_n: int = 10,
            last_frac: float = 0.2) -> dict[str, plt.Figure]:
    """Every figure of the report, by file stem; a suffix per env when the study has several. ``window``: the
    moving average's, each env's own solve_window when None."""
    figs = {}
    several = len(runs.envs) > 1
    for env_id in runs.envs:
        before = set(figs)
        r = runs.env(env_id)
        order = r.configurations
        suffix = f"_{_slug(env_id)}" if several else ""
        c = curves[curves["env_id"] == env_id]
        s = summary[summary["env_id"] == env_id]
        bootstrapped = bool(len(table)) and bool(table.loc[table["env_id"] == env_id,
                                                           "value_bias_tail_bootstrapped"].all())
        shown = counted_runs(runs, table)
        figs.update({f"{stem}{suffix}": fig for stem, fig in seed_figures(
            shown.env(env_id) if len(shown.runs) else shown, table[table["env_id"] == env_id] if len(table)
            else table, order, env_id, window or env_window(runs, env_id), s).items()})
        if (s["n"] > 0).any():
            figs[f"final_scores{suffix}"] = plots.final_scores(s, order, env_id, last_n, last_frac)
            figs[f"performance_profile{suffix}"] = plots.performance_profile(
                profile[profile["env_id"] == env_id], order, env_id)
        figs[f"value_bias{suffix}"] = plots.value_bias(c, order, bootstrapped, env_id)
        for name, key, budget in swept_keys(r):
            at = f"_{budget}_steps" if budget is not None else ""
            configs = set(r.runs.loc[r.runs[BUDGET] == budget, "configuration"]) if budget is not None else None
            s_at = s[s["configuration"].isin(configs)] if configs is not None else s
            figs[f"dose_response_{_slug(name)}_{_slug(key)}{at}{suffix}"] = plots.dose_response(
                s_at, r.runs, key, name, env_id, budget)
        footer = made_by(table[table["env_id"] == env_id] if len(table) else table, short=True)
        if footer:
            for stem in set(figs) - before:
                plots.footer(figs[stem], footer)
    return figs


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
    shown = counted_runs(runs, table)
    for env_id, at in summary.dropna(subset=["compared_at_step"]).groupby("env_id")["compared_at_step"].first().items():
        for name in ("episodes", "evals"):
            df = getattr(shown, name)
            setattr(shown, name, df[(df["env_id"] != env_id) | (df["global_step"] <= at)])
    curves = pd.concat([make_curves(shown.env(e), window or env_window(runs, e)) for e in shown.envs],
                       ignore_index=True) if len(shown.runs) else make_curves(shown, window or 100)
    profile = performance_profile(table[table["included"]] if len(table) else table, n_boot)
    return runs, summary, table, curves, profile


def write_report(path: str | Path, out: str | Path | None = None, n_boot: int = N_BOOT,
                 include_running: bool = False, last_n: int = 10, last_frac: float = 0.2,
                 claims=None) -> tuple[pd.DataFrame, Path, list[str]]:
    """Load every run under ``path`` and write the report to ``out`` (default reports/<study>); the study's
    claims checked where a claims file speaks for it (``study_claims``)."""
    runs = load_runs(path)
    files = study_claims(runs, claims)
    runs, summary, table, curves, profile = build(runs, include_running, n_boot, last_n=last_n,
                                                  last_frac=last_frac, claims=files)
    summary.attrs["claims_envs"] = {c.env for c in files}  # whose measures a table shows
    studies = sorted({str(s) for s in runs.runs["study"]})
    out = Path(out) if out is not None else Path("reports") / "_".join(studies)
    out.mkdir(parents=True, exist_ok=True)
    for name, fig in figures(runs, summary, table, curves, profile, last_n=last_n, last_frac=last_frac).items():
        for ext in ("png", "pdf"):
            fig.savefig(out / f"{name}.{ext}", dpi=plots.STYLE["savefig.dpi"],
                        metadata={"CreationDate": None} if ext == "pdf" else None)
        plt.close(fig)
    summary.to_csv(out / "summary.csv", index=False)
    table.to_csv(out / "summary_runs.csv", index=False)
    pd.concat([curves, profile], ignore_index=True).to_csv(out / "curves.csv", index=False)
    md, notes = [f"# {', '.join(studies)}\n"], [f"read twice, counted once: {d}" for d in runs.duplicates]
    for env_id in runs.envs:
        s, t = summary[summary["env_id"] == env_id], table[table["env_id"] == env_id]
        lines = caption(s, t, n_boot, last_n, last_frac)
        notes += [f"{env_id}: {line}" for line in lines if line.startswith(("Failed", "Not in"))]
        ours = [c for c in files if c.env == env_id]
        md += [f"\n## {env_id}\n\n", markdown_table(s, bool(ours)), "\n", *(f"- {line}\n" for line in lines)]
        md += ["\n", per_seed_table(t, bool(ours))]
        for study in ours:
            if {c.configuration for c in study.claims} & set(s["name"]):
                answered = claim_lines(s, t, runs.evals[runs.evals["env_id"] == env_id], study, runs.swept,
                                       last_frac, runs.episodes[runs.episodes["env_id"] == env_id])
                missing = [c.configuration for c in study.claims if c.configuration not in answered]
                not_run = [f"\nNot run here: {', '.join(missing)} (claims of {study.path.name}).\n"] if missing else []
                rows = s[s["name"].isin({"baseline", *answered})]  # the claims' rows, if not the whole table
                sub = [markdown_table(rows, True), "\n"] if len(rows) < len(s) else []
                md += [f"\n### {study.title}\n\n", *sub, *(f"- {line}\n" for line in answered.values()), *not_run,
                       f"\n{rules(study)}\n"]
    md += columns_section(table, last_n, last_frac)
    (out / "summary.md").write_text("".join(md))
    return summary, out, notes


def readme_block(study: str, summary_md: str) -> str:
    """The block of a README that shows a study's table: between its two markers, the report's summary.md."""
    body = summary_md.split("\n### Columns", 1)[0].strip()
    if body.startswith("# "):  # the report's own title; the README has its own headings
        body = body.split("\n", 1)[1].strip() if "\n" in body else ""
    body = "\n".join("#" + line if line.startswith("#") else line for line in body.splitlines())  # one level down
    return f"<!-- results:{study}:start (td3lab report --readme) -->\n{body}\n<!-- results:{study}:end -->"


def update_readme(readme: Path, study: str, summary_md: str) -> bool:
    """Replace the study's block in ``readme`` (it must have the two markers); whether anything changed."""
    text = readme.read_text(encoding="utf-8")
    start, end = f"<!-- results:{study}:start", f"<!-- results:{study}:end -->"
    if start not in text or end not in text:
        raise AnalysisError(f"{readme} has no '{start} ...' / '{end}' markers for the table")
    head, rest = text.split(start, 1)
    tail = rest.split(end, 1)[1]
    new = head + readme_block(study, summary_md) + tail
    if new != text:
        readme.write_text(new, encoding="utf-8")
    return new != text


__all__ = ["SEP", "build", "figures", "markdown_table", "readme_block", "update_readme", "write_report"]
