"""td3lab.analysis: run directories -> tidy DataFrames -> statistics and curves -> figures -> report.

Reads files only (pandas, numpy, scipy, matplotlib): no torch, nothing from training, so a
notebook on a laptop can read a study that ran on a cluster.
"""

from td3lab.analysis.curves import aggregate, curves, performance_profile
from td3lab.analysis.load import AnalysisError, Runs, load_runs
from td3lab.analysis.stats import (
    bootstrap_ci,
    dips,
    episodes_to_solve,
    final_score,
    iqm,
    mean_over_training,
    moving_average,
    per_run,
    probability_of_improvement,
    summarize,
    two_sample_ci,
)

__all__ = ["AnalysisError", "Runs", "aggregate", "bootstrap_ci", "curves", "dips", "episodes_to_solve",
           "final_score", "iqm", "load_runs", "mean_over_training", "moving_average", "per_run",
           "performance_profile", "probability_of_improvement", "seed_figures", "summarize", "two_sample_ci"]


def __getattr__(name: str):
    """seed_figures (docs/analysis.md) from td3lab.analysis.figures on first use: importing the package, as a
    sweep does for a run's final score, loads no matplotlib."""
    if name == "seed_figures":
        from td3lab.analysis.figures import seed_figures

        return seed_figures
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
