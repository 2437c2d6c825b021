"""The statistics of Agarwal et al. 2021 (IQM, percentile bootstrap, probability of improvement) and
the study's own measures (final score, episodes to solve, value-estimation bias). Pure functions."""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

from td3lab.analysis.load import Runs


def iqm(x, axis: int | None = None):
    """Interquartile mean: the 25% trimmed mean (scipy cuts int(0.25 n) scores from each end)."""
    out = stats.trim_mean(np.asarray(x, dtype=float), 0.25, axis=axis)
    return float(out) if axis is None else out


def bootstrap_ci(x, statistic=iqm, n_boot: int = 2000, confidence: float = 0.95,
                 seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap over runs: resample the runs with replacement, take the statistic's quantiles.

    ``statistic(samples, axis=1)`` is evaluated on all resamples at once (numpy's reductions and ``iqm`` do).
    """
    x = np.asarray(x, dtype=float)
    if len(x) == 0:
        return (np.nan, np.nan)
    rng = np.random.default_rng(seed)
    samples = x[rng.integers(0, len(x), size=(n_boot, len(x)))]
    values = statistic(samples, axis=1)
    tail = (1 - confidence) / 2 * 100
    lo, hi = np.percentile(values, [tail, 100 - tail])
    return float(lo), float(hi)


def probability_of_improvement(x, y) -> float:
    """P(X > Y) + 0.5 P(X = Y) over every pair of a run of X and a run of Y."""
    x, y = np.asarray(x, dtype=float)[:, None], np.asarray(y, dtype=float)[None, :]
    return float(np.mean((x > y) + 0.5 * (x == y)))


def moving_average(returns, window: int = 100) -> np.ndarray:
    """Trailing mean over the last ``window`` episodes (fewer at the start)."""
    return pd.Series(np.asarray(returns, dtype=float)).rolling(window, min_periods=1).mean().to_numpy()


def episodes_to_solve(returns, threshold: float, window: int = 100) -> int | None:
    """The first episode (1-based) whose trailing ``window``-episode mean reaches ``threshold``."""
    full = pd.Series(np.asarray(returns, dtype=float)).rolling(window, min_periods=window).mean().to_numpy()
    hits = np.flatnonzero(full >= threshold)
    return int(hits[0]) + 1 if len(hits) else None


def steps_to_eval_solve(global_steps, eval_means, threshold: float) -> int | None:
    """The env step of the first evaluation whose mean reaches ``threshold``."""
    hits = np.flatnonzero(np.asarray(eval_means, dtype=float) >= threshold)
    return int(np.asarray(global_steps)[hits[0]]) if len(hits) else None


def final_score(eval_means, last_n: int = 10) -> float:
    """The mean of a run's last ``last_n`` evaluations (the TD3 author's practice), not its maximum."""
    x = np.asarray(eval_means, dtype=float)
    return float(x[-last_n:].mean()) if len(x) else np.nan


def per_run(runs: Runs, last_n: int = 10) -> pd.DataFrame:
    """One row a run: final score, solved measures and late value bias."""
    rows = []
    episodes = dict(tuple(runs.episodes.groupby("run_dir"))) if len(runs.episodes) else {}
    evals = dict(tuple(runs.evals.groupby("run_dir"))) if len(runs.evals) else {}
    for run in runs.runs.itertuples():
        ep = episodes.get(run.run_dir, pd.DataFrame(columns=["return"]))
        ev = evals.get(run.run_dir, pd.DataFrame(columns=["global_step", "eval_mean", "q_estimate", "mc_return"]))
        threshold = run.solve_threshold
        solved_ep = (episodes_to_solve(ep["return"], threshold, int(run.solve_window))
                     if threshold is not None and not pd.isna(threshold) else None)
        solved_step = (steps_to_eval_solve(ev["global_step"], ev["eval_mean"], threshold)
                       if threshold is not None and not pd.isna(threshold) else None)
        late = ev.tail(last_n)
        rows.append({
            "run_dir": run.run_dir, "study": run.study, "ablation": run.ablation, "seed": run.seed,
            "state": run.state, "evals": len(ev), "episodes": len(ep),
            "final_score": final_score(ev["eval_mean"], last_n),
            "solved": solved_ep is not None, "episodes_to_solve": solved_ep, "steps_to_eval_solve": solved_step,
            "value_bias": float((late["q_estimate"] - late["mc_return"]).mean()) if len(late) else np.nan,
        })
    return pd.DataFrame(rows)


def summarize(runs: Runs, baseline: str = "baseline", last_n: int = 10, n_boot: int = 2000,
              seed: int = 0) -> pd.DataFrame:
    """One row an ablation, across its seeds; bootstrap intervals seeded, so a report is reproducible."""
    table = per_run(runs, last_n)
    base = table.loc[(table["ablation"] == baseline) & table["final_score"].notna(), "final_score"]
    rows = []
    for ablation in runs.ablations:
        t = table[table["ablation"] == ablation]
        scores = t["final_score"].dropna()
        if scores.empty:
            continue
        iqm_lo, iqm_hi = bootstrap_ci(scores, iqm, n_boot, seed=seed)
        mean_lo, mean_hi = bootstrap_ci(scores, np.mean, n_boot, seed=seed)
        solved_eps = t["episodes_to_solve"].dropna()
        solved_steps = t["steps_to_eval_solve"].dropna()
        rows.append({
            "ablation": ablation,
            "seeds": len(scores),
            "in_progress": int((t["state"] != "completed").sum()),
            "iqm": iqm(scores), "iqm_lo": iqm_lo, "iqm_hi": iqm_hi,
            "mean": float(scores.mean()), "mean_lo": mean_lo, "mean_hi": mean_hi,
            "p_improve_vs_baseline": (probability_of_improvement(scores, base)
                                      if len(base) and ablation != baseline else np.nan),
            "frac_solved": float(t["solved"].mean()),
            "median_episodes_to_solve": float(solved_eps.median()) if len(solved_eps) else np.nan,
            "median_steps_to_eval_solve": float(solved_steps.median()) if len(solved_steps) else np.nan,
            "value_bias": float(t["value_bias"].mean()),
        })
    return pd.DataFrame(rows)
