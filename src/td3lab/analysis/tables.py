"""The report's markdown tables: one row a configuration (``markdown_table``), one row a run (``per_seed_table``),
and what each column means (``columns_section``). Every table's header and rows are laid out by ``_markdown``, the
columns a table leaves out (the seed study's own measures on another env; the IQM where no cell trims) left out of
header and rows alike.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from td3lab.analysis.stats import iqm_trims
from td3lab.text import num as _num


def columns_explained(last_n: int = 10, last_frac: float = 0.2, thresholds: str = "the env's") -> list[tuple]:
    """What each column of the tables means, with the options in force (``thresholds``: the solve thresholds)."""
    window = f"the mean of its last <={last_n} evaluations within its last {last_frac:.0%} of steps"
    return [
        ("configuration", "the run's name, and the config keys that differ among runs of that name"),
        ("n", "runs in the statistics (completed ones; with --include-running, unfinished ones too)"),
        ("final score IQM [CI]", f"interquartile mean over runs of each run's final score ({window}), with its "
                                 "percentile-bootstrap interval; shown where a cell has 4 runs or more: below that "
                                 "a 25% trim removes no run and the IQM is the mean"),
        ("mean [CI]", "the plain mean of the same final scores"),
        ("IQM (mean) - baseline [CI]", "the difference of the IQMs to the baseline's (of the means, below 4 runs), "
                                       "both resampled independently"),
        ("P(> baseline) [CI]", "probability that a run of this configuration beats a run of the baseline "
                               "(Agarwal et al. 2021), with its bootstrap interval"),
        ("eval >= 0", "runs whose evaluation mean ever reached 0: k of n, and the median step of the first such "
                      "evaluation among those"),
        ("eval >= solved", f"the same for the env's solve threshold ({thresholds})"),
        ("mean eval over training [CI]", "the normalised area under the evaluation curve: its trapezoid area "
                                         "divided by the steps it spans"),
        ("dips [CI]", "evaluations more than 100 below the run's best so far, once it first evaluated above 0, "
                      "mean over runs"),
        ("late spread", "standard deviation of the evaluations the final score uses, mean over runs"),
        ("value bias", "the critic's Q at the evaluation episodes' first state minus the discounted return "
                       "obtained (plus the critic's estimate of a tail cut by the time limit, where logged), over "
                       "the final score's evaluations"),
        ("walks / falls / stands / times_out (summary_runs.csv)",
         f"how the run's last {last_frac:.0%} of training episodes end: terminated at or above the claims file's "
         "walk_return (the end reached), terminated below it (a fall), cut by the time limit below 0, cut at or "
         "above 0"),
    ]


def columns_section(table: pd.DataFrame, last_n: int = 10, last_frac: float = 0.2) -> list[str]:
    """summary.md's closing section: each column explained, with each env's solve threshold from the per-run
    ``table``."""
    thresholds = ", ".join(f"{e}: {_num(v, 0)}" for e, v in
                           table.dropna(subset=["solve_threshold"]).groupby("env_id")["solve_threshold"].first().items()
                           ) if len(table) else ""
    return ["\n### Columns\n\n", *(f"- **{k}**: {v}\n" for k, v in columns_explained(last_n, last_frac,
                                                                                     thresholds or "none set"))]


def _markdown(head: list[str], rows, keep: list[bool]) -> str:
    """A markdown table of the columns ``keep`` marks: the header, its rule, then each row's cells."""

    def line(cells) -> str:
        return "| " + " | ".join(c for c, k in zip(cells, keep, strict=True) if k) + " |"

    return "\n".join([line(head), "|" + "---|" * sum(keep), *(line(cells) for cells in rows)]) + "\n"


def _ci(row, key: str, lo: str, hi: str, digits: int = 1) -> str:
    if pd.isna(row.get(key, np.nan)):
        return "-"
    return f"{_num(row[key], digits)} [{_num(row[lo], digits)}, {_num(row[hi], digits)}]"


def _k_of_n(row, k: str, median: str) -> str:
    if pd.isna(row.get(k, np.nan)):
        return "-"
    med = "" if pd.isna(row[median]) else f", median {row[median]:,.0f}"
    return f"{int(row[k])} of {int(row['n'])}{med}"


# The seed study's own measures (a return of 0, dips of 100) are read on its env only: on Pendulum, whose every
# return is below 0, they say nothing.
STUDY_MEASURES = ("eval >= 0", "dips [95% CI]")


def _summary_cells(r) -> list[str]:
    """One configuration's row of ``markdown_table``, every column."""
    extra = []
    if r.get("failed", 0):
        extra.append(f"{int(r['failed'])} failed")
    if r.get("not_included", 0):
        extra.append(f"{int(r['not_included'])} unfinished")
    n = f"{int(r['n'])}" + (f" (+{', '.join(extra)})" if extra else "")
    trims = iqm_trims(int(r["n"]))
    return [
        str(r["configuration"]), n,
        _ci(r, "iqm", "iqm_lo", "iqm_hi") if trims or not r["n"] else f"= mean (n = {int(r['n'])})",
        _ci(r, "mean", "mean_lo", "mean_hi"),
        _ci(r, "iqm_diff_vs_baseline", "iqm_diff_lo", "iqm_diff_hi"),
        _ci(r, "p_improve_vs_baseline", "p_improve_lo", "p_improve_hi", 2),
        _k_of_n(r, "reached_eval_0", "median_steps_to_eval_0"),
        _k_of_n(r, "reached_eval_solve", "median_steps_to_eval_solve"),
        _ci(r, "mean_over_training", "mean_over_training_lo", "mean_over_training_hi"),
        _ci(r, "dips", "dips_lo", "dips_hi"), _num(r.get("late_spread")), _num(r.get("value_bias")),
    ]


def markdown_table(summary: pd.DataFrame, study_measures: bool = True) -> str:
    """The summary as a markdown table. The IQM column appears only where a cell has enough runs for the IQM to
    trim (stats.iqm_trims: 4 on); below that it is the mean, so a cell says so instead of repeating it."""
    ns = summary.loc[summary["n"] > 0, "n"].astype(int) if len(summary) else pd.Series(dtype=int)
    show_iqm = any(iqm_trims(n) for n in ns)
    head = ["configuration", "n", "final score IQM [95% CI]", "mean [95% CI]",
            f"{'IQM' if show_iqm else 'mean'} - baseline [95% CI]", "P(> baseline) [95% CI]", "eval >= 0",
            "eval >= solved", "mean eval over training [95% CI]", "dips [95% CI]", "late spread", "value bias"]
    keep = [(study_measures or h not in STUDY_MEASURES) and (show_iqm or i != 2) for i, h in enumerate(head)]
    return _markdown(head, (_summary_cells(r) for _, r in summary.iterrows()), keep)


def _run_cells(r) -> list[str]:
    """One run's row of ``per_seed_table``, every column."""
    window = (f"{_num(r.final_score)} ({r.final_evals}, {int(r.final_from_step):,}-{int(r.final_to_step):,})"
              if r.included and not pd.isna(r.final_score) else "-")
    first = "-" if r.steps_to_eval_0 is None or pd.isna(r.steps_to_eval_0) else f"{int(r.steps_to_eval_0):,}"
    commits = r.commits if isinstance(getattr(r, "commits", None), str) and r.commits else "-"
    return [str(r.configuration), str(r.seed), str(r.state), window, first, str(r.dips), _num(r.value_bias), commits]


def per_seed_table(table: pd.DataFrame, study_measures: bool = True) -> str:
    """The per-run table as a markdown table, one row a run by configuration and seed; without
    ``study_measures``, the seed study's own columns (first eval >= 0, dips) left out."""
    head = ["configuration", "seed", "state", "final score (evals, steps)", "first eval >= 0", "dips", "value bias",
            "td3lab commits"]
    keep = [study_measures or h not in ("first eval >= 0", "dips") for h in head]
    return _markdown(head, (_run_cells(r) for r in table.sort_values(["configuration", "seed"]).itertuples()), keep)
