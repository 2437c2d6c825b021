"""td3lab.analysis: run directories -> tidy DataFrames -> statistics -> figures -> report.

Reads files only (pandas, numpy, scipy, matplotlib): no torch, nothing from training, so a
notebook on a laptop can read a study that ran on a cluster.
"""

from td3lab.analysis.load import AnalysisError, Runs, load_runs
from td3lab.analysis.stats import (
    bootstrap_ci,
    episodes_to_solve,
    final_score,
    iqm,
    moving_average,
    per_run,
    probability_of_improvement,
    summarize,
)

__all__ = ["AnalysisError", "Runs", "load_runs", "bootstrap_ci", "episodes_to_solve", "final_score", "iqm",
           "moving_average", "per_run", "probability_of_improvement", "summarize"]
