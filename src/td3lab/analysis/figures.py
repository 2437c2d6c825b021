"""The report's figures, by file stem: each env's seed panels (``seed_figures``: evaluation and training returns, one
panel a configuration), final scores, performance profile, value bias and each swept key's dose-response
(``figures``), and writing them (``save_figures``). The figures draw the runs the table counts, cut where it
compares them (``cut_at_compared_step``, the one place that cut is made); plots.py draws each one.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import matplotlib.pyplot as plt
import pandas as pd

from td3lab import schema
from td3lab.analysis import plots
from td3lab.analysis.captions import made_by
from td3lab.analysis.curves import run_series
from td3lab.analysis.load import Runs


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


def compared_at(summary: pd.DataFrame) -> dict[str, float]:
    """Each env's step at which the summary compares its runs (compared_at_step: set where unfinished runs are
    included, the largest step all of them reached); envs without one are left out."""
    if "compared_at_step" not in summary:
        return {}
    return summary.dropna(subset=["compared_at_step"]).groupby("env_id")["compared_at_step"].first().to_dict()


def cut_at_compared_step(runs: Runs, summary: pd.DataFrame) -> Runs:
    """``runs`` with each env's episodes and evaluations cut at the step the summary compares that env's runs at
    (``compared_at``); unchanged where it compares them at their ends."""
    at = compared_at(summary)
    if not at:
        return runs

    def cut(df: pd.DataFrame) -> pd.DataFrame:
        for env_id, step in at.items():
            df = df[(df["env_id"] != env_id) | (df["global_step"] <= step)]
        return df

    return dataclasses.replace(runs, episodes=cut(runs.episodes), evals=cut(runs.evals))


def seed_figures(runs: Runs, table: pd.DataFrame, order: list[str], env_id: str, window: int,
                 summary: pd.DataFrame) -> dict[str, plt.Figure]:
    """The study's two figures as small multiples, one panel a configuration (the baseline's mean drawn in every
    panel): the evaluation return against env steps, and the training return's moving average against episodes,
    each panel's axis ending where its own runs end. With unfinished runs included, every run is drawn to the
    step the table compares them at (``cut_at_compared_step``)."""
    palette = plots.colors(order)
    base = next((c for c in order if palette[c] == plots.BASELINE_COLOR), None)
    at = compared_at(summary).get(env_id)
    cut = f", cut at step {int(at):,}" if at is not None else ""
    runs = cut_at_compared_step(runs, summary)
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
    shown = counted_runs(runs, table)
    for env_id in runs.envs:
        before = set(figs)
        r = runs.env(env_id)
        order = r.configurations
        suffix = f"_{_slug(env_id)}" if several else ""
        c = curves[curves["env_id"] == env_id]
        s = summary[summary["env_id"] == env_id]
        bootstrapped = bool(len(table)) and bool(table.loc[table["env_id"] == env_id,
                                                           "value_bias_tail_bootstrapped"].all())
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


def save_figures(figs: dict[str, plt.Figure], out: Path) -> None:
    """Each figure as ``out/<stem>.png`` and ``.pdf`` (the PDF without a creation date, so that a report
    regenerated from the same runs is the same file), then closed."""
    for name, fig in figs.items():
        for ext in ("png", "pdf"):
            fig.savefig(out / f"{name}.{ext}", dpi=plots.STYLE["savefig.dpi"],
                        metadata={"CreationDate": None} if ext == "pdf" else None)
        plt.close(fig)
