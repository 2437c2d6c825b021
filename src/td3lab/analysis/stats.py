"""The statistics of Agarwal et al. 2021 (IQM, percentile bootstrap, probability of improvement) and the study's
own measures (final score, sample efficiency, stability, value-estimation bias). Pure functions on arrays, then
``per_run`` (one row a run) and ``summarize`` (one row a configuration, per env)."""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd

from td3lab import schema
from td3lab.analysis.load import SEP, Runs

CONFIDENCE = 0.95
N_BOOT = 2000


def iqm(x, axis: int | None = None):
    """Interquartile mean: the 25% trimmed mean, int(0.25 n) scores cut from each end, NaN where a slice holds a NaN
    or nothing. Bit for bit scipy.stats.trim_mean(x, 0.25) on one array and on the rows of a matrix (tests/
    test_stats.py), without its per-call checks: the two-sample bootstraps call it 4,000 times a comparison, and
    20,026 such calls took 7.3 s through scipy, 1.35 s here (cProfile, one test, a loaded machine)."""
    a = np.asarray(x, dtype=float)
    a = a.ravel() if axis is None else np.moveaxis(a, axis, -1)
    n = a.shape[-1]
    if n == 0:
        out = np.full(a.shape[:-1], np.nan)
    else:
        cut = int(0.25 * n)
        kept = np.partition(a, (cut, n - cut - 1), -1)[..., cut:n - cut]
        out = np.where(np.isnan(a).any(axis=-1), np.nan, kept.mean(axis=-1))
    return float(out) if out.ndim == 0 else out


def iqm_trims(n: int) -> bool:
    """Whether the IQM of n scores trims any: scipy cuts int(0.25 n) from each end, none below 4 runs, where the
    IQM is the plain mean (at 4 it is the mean of the middle two). Tables report the mean there, not an IQM."""
    return int(0.25 * n) >= 1


def _percentiles(values: np.ndarray, confidence: float) -> tuple:
    tail = (1 - confidence) / 2 * 100
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns
        lo, hi = np.nanpercentile(values, [tail, 100 - tail], axis=0)
    return lo, hi


def bootstrap_ci(x, statistic=iqm, n_boot: int = N_BOOT, confidence: float = CONFIDENCE, seed: int = 0):
    """Percentile bootstrap over runs: resample the runs (rows) with replacement, take the statistic's quantiles.

    ``x`` is one score a run (1-D: returns a pair of floats) or a runs x points matrix (2-D: returns two arrays,
    the interval at each point, NaN marking a run with no value there). ``statistic(samples, axis=1)`` is
    evaluated on all resamples at once (numpy's reductions, ``np.nanmean`` and ``iqm`` do). The one bootstrap
    of td3lab: tables and curve bands use it alike.
    """
    x = np.asarray(x, dtype=float)
    if len(x) == 0:
        return (np.nan, np.nan)
    rng = np.random.default_rng(seed)
    samples = x[rng.integers(0, len(x), size=(n_boot, len(x)))]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        values = statistic(samples, axis=1)
    lo, hi = _percentiles(values, confidence)
    return (float(lo), float(hi)) if x.ndim == 1 else (lo, hi)


def probability_of_improvement(x, y) -> float:
    """P(X > Y) + 0.5 P(X = Y) over every pair of a run of X and a run of Y."""
    x, y = np.asarray(x, dtype=float)[:, None], np.asarray(y, dtype=float)[None, :]
    return float(np.mean((x > y) + 0.5 * (x == y)))


def two_sample_ci(x, y, statistic, n_boot: int = N_BOOT, confidence: float = CONFIDENCE,
                  seed: int = 0) -> tuple[float, float]:
    """Percentile interval of ``statistic(x, y)`` with X and Y resampled independently (as rliable does)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if len(x) == 0 or len(y) == 0:
        return (np.nan, np.nan)
    rng = np.random.default_rng(seed)
    xs = x[rng.integers(0, len(x), size=(n_boot, len(x)))]
    ys = y[rng.integers(0, len(y), size=(n_boot, len(y)))]
    values = np.array([statistic(a, b) for a, b in zip(xs, ys, strict=True)])
    lo, hi = _percentiles(values, confidence)
    return float(lo), float(hi)


def iqm_difference(x, y) -> float:
    return iqm(x) - iqm(y)


def mean_difference(x, y) -> float:
    return float(np.mean(x) - np.mean(y))


def moving_average(returns, window: int = 100) -> np.ndarray:
    """Trailing mean over the last ``window`` episodes; NaN until a full window exists."""
    return pd.Series(np.asarray(returns, dtype=float)).rolling(window, min_periods=window).mean().to_numpy()


def episodes_to_solve(returns, threshold: float, window: int = 100) -> int | None:
    """The first episode (1-based) whose trailing ``window``-episode mean reaches ``threshold``."""
    hits = np.flatnonzero(moving_average(returns, window) >= threshold)
    return int(hits[0]) + 1 if len(hits) else None


def steps_to_eval_solve(global_steps, eval_means, threshold: float) -> int | None:
    """The env step of the first evaluation whose mean reaches ``threshold``."""
    hits = np.flatnonzero(np.asarray(eval_means, dtype=float) >= threshold)
    return int(np.asarray(global_steps)[hits[0]]) if len(hits) else None


def final_window(global_steps, end_step: float, last_n: int = 10, last_frac: float = 0.2) -> np.ndarray:
    """Indices of the evaluations the final score uses: the last ``last_n`` at or after ``(1 - last_frac)`` of
    ``end_step``; the last evaluation alone if none is that late (at least 1)."""
    steps = np.asarray(global_steps, dtype=float)
    if len(steps) == 0:
        return np.array([], dtype=int)
    late = np.flatnonzero(steps >= (1 - last_frac) * end_step)
    return late[-last_n:] if len(late) else np.array([len(steps) - 1])


def final_score(eval_means, global_steps=None, end_step: float | None = None, last_n: int = 10,
                last_frac: float = 0.2) -> float:
    """The TD3 author's final score: the mean of a run's last ``last_n`` evaluations (not its maximum), never
    reaching back past the last ``last_frac`` of its steps. Without steps, the last ``last_n`` evaluations."""
    x = np.asarray(eval_means, dtype=float)
    if len(x) == 0:
        return np.nan
    if global_steps is None:
        return float(x[-last_n:].mean())
    steps = np.asarray(global_steps, dtype=float)
    return float(x[final_window(steps, end_step if end_step is not None else steps[-1], last_n, last_frac)].mean())


def dips(eval_means, margin: float = 100.0) -> int:
    """Evaluations more than ``margin`` below the run's best so far, counted once it has evaluated above 0."""
    x = np.asarray(eval_means, dtype=float)
    above = np.flatnonzero(x > 0)
    if not len(above):
        return 0
    x = x[above[0]:]
    best = np.maximum.accumulate(x)
    return int(np.sum(x < best - margin))


def mean_over_training(global_steps, eval_means) -> float:
    """The normalised area under the evaluation curve: its trapezoid area over the steps it spans, divided by
    that span (the average evaluation return over training; one evaluation: its value)."""
    s, y = np.asarray(global_steps, dtype=float), np.asarray(eval_means, dtype=float)
    if len(s) == 0:
        return np.nan
    if len(s) == 1 or s[-1] == s[0]:
        return float(y.mean())
    return float(np.trapezoid(y, s) / (s[-1] - s[0]))


def value_bias_target(ev: pd.DataFrame) -> pd.Series:
    """What the critic's Q is compared with: the discounted return, plus the critic's own estimate of the tail a
    time-limit cut left out where evals.csv has it (mc_return_tail; rows of older runs have none)."""
    tail = ev["mc_return_tail"].fillna(0.0) if "mc_return_tail" in ev.columns else 0.0
    return ev["mc_return"] + tail


OUTCOMES = ("walks", "falls", "stands", "times_out")


def outcomes(episodes: pd.DataFrame, walk_return: float | None, last_frac: float = 0.2) -> dict:
    """How a run's last ``last_frac`` of episodes (at least one) end, as fractions of them: *walks* (terminated
    with a return >= ``walk_return``: the end reached), *falls* (terminated below it), *stands* (cut by the time
    limit with a return below 0) and *times_out* (cut with a return >= 0). Without ``walk_return`` an env's
    terminations are not told apart: walks and falls are NaN."""
    n = int(np.ceil(last_frac * len(episodes)))
    out = {"outcome_episodes": n, **dict.fromkeys(OUTCOMES, np.nan)}
    if n == 0:
        return out
    last = episodes.sort_values("episode").tail(n) if "episode" in episodes else episodes.tail(n)
    term = last["terminated"].astype(bool).to_numpy()
    ret = last["return"].to_numpy(float)
    out["stands"] = float(np.mean(~term & (ret < 0)))
    out["times_out"] = float(np.mean(~term & (ret >= 0)))
    if walk_return is not None:
        out["walks"] = float(np.mean(term & (ret >= walk_return)))
        out["falls"] = float(np.mean(term & (ret < walk_return)))
    return out


def _end_step(run) -> int:
    """Where a completed run ended: its last step (an episode budget ends it before total_steps)."""
    step = getattr(run, "global_step", None)
    return int(step) if step is not None and not pd.isna(step) else run.total_steps


def per_run(runs: Runs, last_n: int = 10, last_frac: float = 0.2, margin: float = 100.0,
            at_step: int | None = None, walk_return: float | None = None) -> pd.DataFrame:
    """One row a run: its final score (and the evaluations and steps it covers), sample efficiency, stability,
    late value bias, how its last episodes end (``outcomes``). With ``at_step``, every run is cut at that step
    first (runs compared at a common step)."""
    rows = []
    episodes = dict(tuple(runs.episodes.groupby("run_dir"))) if len(runs.episodes) else {}
    evals = dict(tuple(runs.evals.groupby("run_dir"))) if len(runs.evals) else {}
    for run in runs.runs.itertuples():
        ep = episodes.get(run.run_dir, pd.DataFrame(columns=["episode", "global_step", "return", "terminated"]))
        ev = evals.get(run.run_dir, pd.DataFrame(columns=["global_step", "eval_mean", "q_estimate", "mc_return"]))
        ev = ev.sort_values("global_step")
        if at_step is not None:
            ep, ev = ep[ep["global_step"] <= at_step], ev[ev["global_step"] <= at_step]
        reached = at_step if at_step is not None else (
            _end_step(run) if run.state == schema.COMPLETED else
            (ev["global_step"].max() if len(ev) else run.global_step))
        threshold = run.solve_threshold if run.solve_threshold is not None and not pd.isna(run.solve_threshold) \
            else None
        window = final_window(ev["global_step"], reached, last_n, last_frac) if len(ev) else np.array([], int)
        used = ev.iloc[window] if len(window) else ev.iloc[0:0]
        has_tail = "mc_return_tail" in ev.columns and ev["mc_return_tail"].notna().all() and len(ev) > 0
        target = value_bias_target(used)
        rows.append({
            "run_dir": run.run_dir, "env_id": run.env_id, "configuration": run.configuration, "name": run.name,
            "seed": run.seed, "state": run.state, "error": run.error, "reached_step": reached,
            "evals": len(ev), "episodes": len(ep),
            "final_score": float(used["eval_mean"].mean()) if len(used) else np.nan,
            "final_evals": len(used),
            "final_from_step": int(used["global_step"].iloc[0]) if len(used) else None,
            "final_to_step": int(used["global_step"].iloc[-1]) if len(used) else None,
            "late_spread": float(used["eval_mean"].std(ddof=0)) if len(used) else np.nan,
            "dips": dips(ev["eval_mean"], margin) if len(ev) else 0,
            "steps_to_eval_0": steps_to_eval_solve(ev["global_step"], ev["eval_mean"], 0.0) if len(ev) else None,
            "solve_threshold": threshold, "solve_window": run.solve_window,
            "steps_to_eval_solve": (steps_to_eval_solve(ev["global_step"], ev["eval_mean"], threshold)
                                    if threshold is not None and len(ev) else None),
            "mean_over_training": mean_over_training(ev["global_step"], ev["eval_mean"]),
            "episodes_to_solve": (episodes_to_solve(ep["return"], threshold, int(run.solve_window))
                                  if threshold is not None and len(ep) else None),
            "value_bias": float((used["q_estimate"] - target).mean()) if len(used) else np.nan,
            "value_bias_tail_bootstrapped": bool(has_tail),
            **outcomes(ep, walk_return, last_frac),
            "total_steps": run.total_steps, "total_episodes": getattr(run, "total_episodes", None),
            "eval_every": run.eval_every, "eval_episodes": run.eval_episodes,
            "wall_s": run.wall_s, "cpu_s": getattr(run, "cpu_s", None),
            "cpu_gap": getattr(run, "cpu_gap", None), "commits": run.commits,
            "cpu": run.cpu, "torch": run.torch, "gymnasium": run.gymnasium,
        })
    return pd.DataFrame(rows)


def baseline_for(config: str, configs: list[str], budget: pd.Series, baseline: str = "baseline") -> str | None:
    """The baseline a configuration is compared with: one named ``baseline`` with the same budgets (``budget``: each
    configuration's (total_steps, total_episodes); the plain label first), else the first baseline-named one."""
    named = [c for c in configs if c.split(SEP)[0] == baseline]
    same = [c for c in named if budget.get(c) == budget.get(config)]
    for pool in (same, named):
        if pool:
            return baseline if baseline in pool else pool[0]
    return None


def _k_of_n(values: pd.Series) -> tuple[int, float]:
    hit = values.dropna()
    return len(hit), (float(hit.median()) if len(hit) else np.nan)


def summarize(runs: Runs, baseline: str = "baseline", include_running: bool = False, last_n: int = 10,
              last_frac: float = 0.2, margin: float = 100.0, n_boot: int = N_BOOT,
              seed: int = 0, walk_returns: dict[str, float] | None = None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """One row a configuration (per env) and one row a run.

    Completed runs only, unless ``include_running``: then running, stopped and interrupted runs join, every
    included run cut at the largest step all of them reached (``compared_at_step``). Failed runs are in the
    per-run table with their error, never in a statistic. Intervals: seeded percentile bootstraps over runs.
    ``walk_returns``: an env's walk_return (``outcomes``), by env id.
    """
    summaries, tables = [], []
    for env_id in runs.envs:
        r = runs.env(env_id)
        included = r.runs["state"] == schema.COMPLETED
        if include_running:
            included |= r.runs["state"].isin([schema.RUNNING, schema.STOPPED, schema.INTERRUPTED])
        at_step = None
        if include_running and included.any():
            reached = [ev["global_step"].max() for _, ev in r.evals[r.evals["run_dir"].isin(
                r.runs.loc[included, "run_dir"])].groupby("run_dir")]
            at_step = int(min(reached)) if reached else None
        walk = (walk_returns or {}).get(env_id)
        table = per_run(r.where(included), last_n, last_frac, margin, at_step, walk) if included.any() \
            else pd.DataFrame()
        others = per_run(r.where(~included), last_n, last_frac, margin) if (~included).any() else pd.DataFrame()
        if len(others):
            others = others.assign(final_score=np.nan, included=False)
        if len(table):
            table = table.assign(included=True)
        table_all = pd.concat([t for t in (table, others) if len(t)], ignore_index=True)
        tables.append(table_all)

        configs = list(r.configurations)
        scored = table_all[table_all["included"] & table_all["final_score"].notna()] if len(table_all) else table_all
        firsts = r.runs.drop_duplicates("configuration").set_index("configuration")
        budget = pd.Series([(s, None if pd.isna(e) else e) for s, e in zip(
            firsts["total_steps"], firsts.get("total_episodes", pd.Series([None] * len(firsts))), strict=True)],
            index=firsts.index, dtype=object)
        for config in configs:
            base_label = baseline_for(config, configs, budget, baseline)
            base = scored.loc[scored["configuration"] == base_label, "final_score"] if len(scored) else pd.Series([])
            t = scored[scored["configuration"] == config] if len(scored) else scored
            everyone = table_all[table_all["configuration"] == config]
            scores = t["final_score"].to_numpy(float) if len(t) else np.array([])
            n = len(scores)
            row = {"env_id": env_id, "configuration": config, "name": config.split(SEP)[0], "n": n,
                   "baseline": base_label,
                   "failed": int((everyone["state"] == schema.FAILED).sum()),
                   "not_included": int((~everyone["included"] & (everyone["state"] != schema.FAILED)).sum()),
                   "compared_at_step": at_step}
            if n == 0:
                summaries.append(row)
                continue
            iqm_lo, iqm_hi = bootstrap_ci(scores, iqm, n_boot, seed=seed)
            mean_lo, mean_hi = bootstrap_ci(scores, np.mean, n_boot, seed=seed)
            row.update({"iqm": iqm(scores), "iqm_lo": iqm_lo, "iqm_hi": iqm_hi,
                        "mean": float(scores.mean()), "mean_lo": mean_lo, "mean_hi": mean_hi})
            if config != base_label and len(base):
                row["iqm_diff_vs_baseline"] = iqm_difference(scores, base)
                row["iqm_diff_lo"], row["iqm_diff_hi"] = two_sample_ci(scores, base, iqm_difference, n_boot,
                                                                       seed=seed)
                row["p_improve_vs_baseline"] = probability_of_improvement(scores, base)
                row["p_improve_lo"], row["p_improve_hi"] = two_sample_ci(scores, base, probability_of_improvement,
                                                                         n_boot, seed=seed)
            row["reached_eval_0"], row["median_steps_to_eval_0"] = _k_of_n(t["steps_to_eval_0"])
            row["reached_eval_solve"], row["median_steps_to_eval_solve"] = _k_of_n(t["steps_to_eval_solve"])
            row["solved_train"], row["median_episodes_to_solve"] = _k_of_n(t["episodes_to_solve"])
            auc = t["mean_over_training"].to_numpy(float)
            row["mean_over_training"] = float(auc.mean())
            row["mean_over_training_lo"], row["mean_over_training_hi"] = bootstrap_ci(auc, np.mean, n_boot,
                                                                                      seed=seed)
            d = t["dips"].to_numpy(float)
            row["dips"] = float(d.mean())
            row["dips_lo"], row["dips_hi"] = bootstrap_ci(d, np.mean, n_boot, seed=seed)
            row["late_spread"] = float(t["late_spread"].mean())
            row["value_bias"] = float(t["value_bias"].mean())
            row["final_evals_median"] = float(t["final_evals"].median())
            row["final_from_step_min"] = int(t["final_from_step"].min())
            row["final_to_step_max"] = int(t["final_to_step"].max())
            summaries.append(row)
    summary = pd.DataFrame(summaries)
    return summary, pd.concat(tables, ignore_index=True) if tables else pd.DataFrame()


def final_score_of(run_dir) -> float | None:
    """A completed run's final score, as the report defines it (what a tuning sweeper optimises); NaN for a failed
    run (a result: this configuration fails), None for one that has not finished (a tuner should ask again)."""
    import json
    from pathlib import Path

    from td3lab.analysis.load import read_log

    run_dir = Path(run_dir)
    try:
        status = json.loads((run_dir / schema.STATUS).read_text())
    except (OSError, ValueError):
        status = {}
    if status.get("state") == schema.FAILED:
        return float("nan")
    evals = read_log(run_dir / schema.EVALS)
    if status.get("state") != schema.COMPLETED or evals.empty:
        return None
    # A completed run ends at its budget: total_steps, or earlier at its episode budget (train.total_episodes).
    return final_score(evals["eval_mean"], evals["global_step"], status.get("global_step", status["total_steps"]))
