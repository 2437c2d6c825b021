"""A study's report: the four figures (PNG and PDF), summary.csv and summary.md."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from td3lab.analysis import plots
from td3lab.analysis.load import AnalysisError, Runs, load_runs
from td3lab.analysis.stats import summarize


def _num(x, digits: int = 1) -> str:
    return "-" if x is None or (isinstance(x, float) and np.isnan(x)) else f"{x:.{digits}f}"


def markdown_table(summary: pd.DataFrame) -> str:
    head = ["ablation", "seeds", "final score IQM [95% CI]", "mean [95% CI]", "P(> baseline)", "solved",
            "median episodes to solve", "median steps to eval solve", "value bias"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in summary.itertuples():
        seeds = f"{r.seeds}" + (f" ({r.in_progress} running)" if r.in_progress else "")
        lines.append("| " + " | ".join([
            r.ablation, seeds, f"{_num(r.iqm)} [{_num(r.iqm_lo)}, {_num(r.iqm_hi)}]",
            f"{_num(r.mean)} [{_num(r.mean_lo)}, {_num(r.mean_hi)}]", _num(r.p_improve_vs_baseline, 2),
            f"{r.frac_solved:.0%}", _num(r.median_episodes_to_solve, 0), _num(r.median_steps_to_eval_solve, 0),
            _num(r.value_bias),
        ]) + " |")
    return "\n".join(lines) + "\n"


def figures(runs: Runs, summary: pd.DataFrame) -> dict[str, plt.Figure]:
    return {
        "training_returns": plots.training_returns(runs),
        "eval_returns": plots.eval_returns(runs),
        "final_scores": plots.final_scores(summary),
        "value_bias": plots.value_bias(runs),
    }


def write_report(path: str | Path, out: str | Path | None = None, n_boot: int = 2000) -> tuple[pd.DataFrame, Path,
                                                                                               list[str]]:
    """Load every run under ``path`` and write the report to ``out`` (default reports/<study>)."""
    runs = load_runs(path)
    notes = []
    with_evals = set(runs.evals["ablation"]) if len(runs.evals) else set()
    for name in runs.ablations:
        if name not in with_evals:
            notes.append(f"{name}: no evaluation yet, left out")
    if not with_evals:
        raise AnalysisError(f"no run under {path} has an evaluation yet")
    running = runs.runs[runs.runs["state"] != "completed"]
    if len(running):
        notes.append(f"{len(running)} of {len(runs.runs)} runs still in progress: the figures show them so far")
    keep = runs.runs["ablation"].isin(with_evals)
    runs = Runs(runs.runs[keep], *(df[df["ablation"].isin(with_evals)] for df in
                                   (runs.episodes, runs.evals, runs.losses)), runs.varying)
    summary = summarize(runs, n_boot=n_boot)
    summary = summary.set_index("ablation").loc[plots.ordered(summary["ablation"])].reset_index()

    studies = sorted({str(s) for s in runs.runs["study"]})
    out = Path(out) if out is not None else Path("reports") / "_".join(studies)
    out.mkdir(parents=True, exist_ok=True)
    for name, fig in figures(runs, summary).items():
        for ext in ("png", "pdf"):
            fig.savefig(out / f"{name}.{ext}")
        plt.close(fig)
    summary.to_csv(out / "summary.csv", index=False)
    (out / "summary.md").write_text(f"# {', '.join(studies)}\n\n" + markdown_table(summary)
                                    + "".join(f"\n- {n}" for n in notes) + ("\n" if notes else ""))
    return summary, out, notes
