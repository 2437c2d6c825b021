"""Curves across seeds on a common grid: the one helper behind every curve figure and the curves CSV.

Each run's series is interpolated onto the configuration's shared x values within the run's own range (never
extrapolated); at each x: n (runs with a value there), the centre (the mean over those runs) and its 95%
percentile-bootstrap interval over runs (stats.bootstrap_ci). Centre and band exist only where at least 2 runs
have data; a configuration with a single run keeps that run's own line (n = 1), without a band. Against
episodes, where runs of one step budget end at different episodes, they exist only up to the last episode every
run reached: a mean over fewer seeds past it would jump as a seed drops out, which reads as learning.
"""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd

from td3lab.analysis.load import Runs
from td3lab.analysis.stats import CONFIDENCE, N_BOOT, bootstrap_ci, moving_average, value_bias_target

COLUMNS = ["env_id", "configuration", "curve", "x", "n", "centre", "lo", "hi"]
MAX_POINTS = 400


def on_grid(series: list[tuple[np.ndarray, np.ndarray]], grid: np.ndarray) -> np.ndarray:
    """runs x grid: each run's y interpolated at the grid's x within [its first x, its last x], else NaN."""
    out = np.full((len(series), len(grid)), np.nan)
    for i, (x, y) in enumerate(series):
        ok = ~np.isnan(y)
        x, y = np.asarray(x, float)[ok], np.asarray(y, float)[ok]
        if len(x) == 0:
            continue
        inside = (grid >= x[0]) & (grid <= x[-1])
        out[i, inside] = np.interp(grid[inside], x, y)
    return out


def aggregate(series: list[tuple[np.ndarray, np.ndarray]], grid: np.ndarray | None = None,
              n_boot: int = 500, seed: int = 0, min_runs: int = 2) -> pd.DataFrame:
    """x, n, centre, lo, hi of the runs' series on a shared grid (by default the union of their x values); with
    several runs, centre and band only where at least ``min_runs`` of them have a value."""
    if grid is None:
        grid = np.unique(np.concatenate([np.asarray(x, float) for x, _ in series])) if series else np.array([])
        if len(grid) > MAX_POINTS:
            grid = np.linspace(grid[0], grid[-1], MAX_POINTS)
    m = on_grid(series, grid)
    n = np.sum(~np.isnan(m), axis=0)
    if len(series) == 1:
        centre, lo, hi = m[0], np.full(len(grid), np.nan), np.full(len(grid), np.nan)
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # grid points no run reaches
            centre = np.nanmean(m, axis=0)
        lo, hi = bootstrap_ci(m, np.nanmean, n_boot, CONFIDENCE, seed)
        few = n < max(2, min_runs)
        centre, lo, hi = (np.where(few, np.nan, v) for v in (centre, lo, hi))
    keep = n > 0
    return pd.DataFrame({"x": grid[keep], "n": n[keep], "centre": centre[keep], "lo": lo[keep], "hi": hi[keep]})


def _series(df: pd.DataFrame, x: str, y) -> list[tuple[np.ndarray, np.ndarray]]:
    out = []
    for _, g in df.groupby("run_dir", sort=True):
        g = g.sort_values(x)
        out.append((g[x].to_numpy(float), y(g) if callable(y) else g[y].to_numpy(float)))
    return out


def run_series(runs: Runs, run_dirs, curve: str, window: int = 100) -> list[tuple[np.ndarray, np.ndarray]]:
    """One (x, y) a run of ``run_dirs``, in their order: ``eval_mean`` against env steps, or
    ``train_return_ma_episode`` (the ``window``-episode moving average, full windows only) against episodes."""
    out = []
    for run_dir in run_dirs:
        if curve == "eval_mean":
            g = runs.evals[runs.evals["run_dir"] == run_dir].sort_values("global_step")
            out.append((g["global_step"].to_numpy(float), g["eval_mean"].to_numpy(float)))
        elif curve == "train_return_ma_episode":
            g = runs.episodes[runs.episodes["run_dir"] == run_dir].sort_values("episode")
            out.append((g["episode"].to_numpy(float), moving_average(g["return"], window)))
        else:
            raise ValueError(f"run_series: curve {curve!r}: eval_mean or train_return_ma_episode")
    return out


def curves(runs: Runs, window: int = 100, n_boot: int = 500) -> pd.DataFrame:
    """Every curve the report draws, tidy: eval_mean and value_bias against env steps, the training return's
    full-window moving average against episodes and env steps, the raw training return against episodes."""
    frames = []
    for env_id in runs.envs:
        r = runs.env(env_id)
        for config in r.configurations:
            ev = r.evals[r.evals["configuration"] == config]
            ep = r.episodes[r.episodes["configuration"] == config]
            todo = {}
            if len(ev):
                todo["eval_mean"] = _series(ev, "global_step", "eval_mean")
                todo["value_bias"] = _series(ev, "global_step",
                                             lambda g: (g["q_estimate"] - value_bias_target(g)).to_numpy(float))
            if len(ep):
                def ma(g: pd.DataFrame) -> np.ndarray:
                    return moving_average(g["return"], window)

                todo["train_return_ma_episode"] = _series(ep, "episode", ma)
                todo["train_return_ma_step"] = _series(ep, "global_step", ma)
                todo["train_return_episode"] = _series(ep, "episode", "return")
            for name, series in todo.items():
                grid = None
                if name == "train_return_ma_step":
                    hi = max(x[-1] for x, _ in series)
                    grid = np.linspace(0, hi, 300)
                every_run = name.endswith("_episode")  # runs end at different episodes: their common range
                agg = aggregate(series, grid, n_boot, min_runs=len(series) if every_run else 2)
                frames.append(agg.assign(env_id=env_id, configuration=config, curve=name))
    if not frames:
        return pd.DataFrame(columns=COLUMNS)
    return pd.concat(frames, ignore_index=True)[COLUMNS]


def performance_profile(table: pd.DataFrame, n_boot: int = N_BOOT, points: int = 200) -> pd.DataFrame:
    """Per configuration, the fraction of its runs whose final score exceeds each threshold tau (one env's
    thresholds span that env's scores), with a bootstrap band over runs."""
    frames = []
    scored = table[table["final_score"].notna()] if len(table) else table
    for env_id, t_env in scored.groupby("env_id", sort=False):
        lo_s, hi_s = t_env["final_score"].min(), t_env["final_score"].max()
        pad = max(1.0, 0.05 * (hi_s - lo_s))
        taus = np.linspace(lo_s - pad, hi_s + pad, points)
        for config, t in t_env.groupby("configuration", sort=False):
            above = (t["final_score"].to_numpy(float)[:, None] > taus[None, :]).astype(float)
            lo, hi = bootstrap_ci(above, np.mean, n_boot) if len(t) > 1 else (np.full(points, np.nan),) * 2
            frames.append(pd.DataFrame({"env_id": env_id, "configuration": config, "curve": "performance_profile",
                                        "x": taus, "n": len(t), "centre": above.mean(axis=0), "lo": lo,
                                        "hi": hi}))
    return pd.concat(frames, ignore_index=True)[COLUMNS] if frames else pd.DataFrame(columns=COLUMNS)
