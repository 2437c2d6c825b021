"""The study's figures, as matplotlib Figures: one colour an ablation, the baseline first and darkest."""

from __future__ import annotations

import warnings

import matplotlib

matplotlib.use("Agg")  # headless: figures are written to files (a notebook shows them inline anyway)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from td3lab.analysis.load import Runs  # noqa: E402
from td3lab.analysis.stats import moving_average  # noqa: E402

KNOWN = ["baseline", "no_target_noise", "no_exploration_noise", "small_tau", "policy_delay_1", "policy_delay_3",
         "single_critic", "ddpg_like"]
_PALETTE = ["#d62728", "#1f77b4", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22"]
BASELINE_COLOR = "#111111"

plt.rcParams.update({"font.size": 9, "axes.titlesize": 10, "axes.labelsize": 9, "legend.fontsize": 8,
                     "figure.dpi": 110, "savefig.dpi": 200, "axes.spines.top": False, "axes.spines.right": False})


def ordered(ablations) -> list[str]:
    """The baseline first, then the study's order, then any other name alphabetically."""
    names = list(dict.fromkeys(ablations))
    rank = {n: i for i, n in enumerate(KNOWN)}
    return sorted(names, key=lambda n: (rank.get(n, len(KNOWN)), n))


def colors(ablations) -> dict[str, str]:
    """The same colour for the same ablation in every figure (fixed for the known names)."""
    out, extra = {}, iter(_PALETTE[len(KNOWN) - 1:])
    for name in ordered(ablations):
        if name == "baseline":
            out[name] = BASELINE_COLOR
        elif name in KNOWN:
            out[name] = _PALETTE[KNOWN.index(name) - 1]
        else:
            out[name] = next(extra, "#7f7f7f")
    return out


def mean_band(matrix: np.ndarray, confidence: float = 0.95, n_boot: int = 500,
              seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Column-wise mean across seeds (rows) and its percentile-bootstrap interval over seeds (seeded).

    NaN marks a seed with no value at that column yet; a column with one seed has no band.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns and resamples
        mean = np.nanmean(matrix, axis=0)
        n = matrix.shape[0]
        if n < 2:
            return mean, mean, mean
        idx = np.random.default_rng(seed).integers(0, n, size=(n_boot, n))
        boot = np.nanmean(matrix[idx], axis=1)
        tail = (1 - confidence) / 2 * 100
        lo, hi = np.nanpercentile(boot, [tail, 100 - tail], axis=0)
    single = np.sum(~np.isnan(matrix), axis=0) < 2
    return mean, np.where(single, mean, lo), np.where(single, mean, hi)


def _stack(series: list[np.ndarray]) -> np.ndarray:
    length = max(len(s) for s in series)
    out = np.full((len(series), length), np.nan)
    for i, s in enumerate(series):
        out[i, : len(s)] = s
    return out


def _band(ax, x, matrix, color, label, lw=1.6):
    mean, lo, hi = mean_band(matrix)
    ax.plot(x, mean, color=color, lw=lw, label=label)
    if matrix.shape[0] > 1:
        ax.fill_between(x, lo, hi, color=color, alpha=0.18, lw=0)


def _legend(ax):
    ax.legend(frameon=False, loc="best")


def training_returns(runs: Runs, window: int = 100) -> plt.Figure:
    """The study's figure 1: reward per episode and its moving average, against episodes and env steps."""
    fig, (ax_ep, ax_st) = plt.subplots(1, 2, figsize=(7.2, 3.0), constrained_layout=True)
    palette = colors(runs.ablations)
    ep = runs.episodes
    for name in ordered(runs.ablations):
        groups = [g for _, g in ep[ep["ablation"] == name].groupby("run_dir")]
        if not groups:
            continue
        c = palette[name]
        raw = _stack([g["return"].to_numpy(float) for g in groups])
        avg = _stack([moving_average(g["return"], window) for g in groups])
        x = np.arange(1, raw.shape[1] + 1)
        ax_ep.plot(x, mean_band(raw)[0], color=c, lw=0.5, alpha=0.25)
        _band(ax_ep, x, avg, c, name)
        grid = np.linspace(0, max(g["global_step"].max() for g in groups), 300)
        on_grid = np.vstack([np.where((grid >= g["global_step"].iloc[0]) & (grid <= g["global_step"].iloc[-1]),
                                      np.interp(grid, g["global_step"], moving_average(g["return"], window)),
                                      np.nan) for g in groups])
        _band(ax_st, grid, on_grid, c, name)
    ax_ep.set(title=f"Training return ({window}-episode moving average)", xlabel="episode",
              ylabel="return per episode")
    ax_st.set(title="Training return against env steps", xlabel="env steps", ylabel="return per episode")
    _legend(ax_ep)
    return fig


def _evals_over_steps(runs: Runs, column: str) -> tuple[plt.Figure, plt.Axes]:
    """One band an ablation of an evals.csv column against env steps (mean over seeds, 95% CI)."""
    fig, ax = plt.subplots(figsize=(5.0, 3.2), constrained_layout=True)
    palette = colors(runs.ablations)
    evals = runs.evals.assign(bias=runs.evals["q_estimate"] - runs.evals["mc_return"])
    for name in ordered(runs.ablations):
        ev = evals[evals["ablation"] == name]
        if ev.empty:
            continue
        wide = ev.pivot_table(index="run_dir", columns="global_step", values=column)
        _band(ax, wide.columns.to_numpy(float), wide.to_numpy(float), palette[name], name)
    return fig, ax


def eval_returns(runs: Runs) -> plt.Figure:
    """The study's figure 2: the deterministic test return during training."""
    fig, ax = _evals_over_steps(runs, "eval_mean")
    ax.set(title="Evaluation return during training (mean over seeds, 95% CI)", xlabel="env steps",
           ylabel="mean return of the evaluation episodes")
    _legend(ax)
    return fig


def final_scores(summary: pd.DataFrame) -> plt.Figure:
    """Final score per ablation (IQM and 95% bootstrap CI) and the probability of improving on the baseline."""
    names = ordered(summary["ablation"])
    s = summary.set_index("ablation").loc[names]
    palette = colors(names)
    fig, (ax, ax_p) = plt.subplots(1, 2, figsize=(7.2, 0.45 * len(names) + 1.2), constrained_layout=True,
                                   sharey=True)
    y = np.arange(len(names))[::-1]
    for yi, name in zip(y, names, strict=True):
        row = s.loc[name]
        ax.errorbar(row["iqm"], yi, xerr=[[row["iqm"] - row["iqm_lo"]], [row["iqm_hi"] - row["iqm"]]], fmt="o",
                    color=palette[name], capsize=3, label=name)
        if not np.isnan(row["p_improve_vs_baseline"]):
            ax_p.plot(row["p_improve_vs_baseline"], yi, "o", color=palette[name])
    ax.set_yticks(y, names)
    ax.set(title="Final score: IQM, 95% bootstrap CI", xlabel="mean of the last 10 evaluations (return)",
           ylabel="ablation")
    ax_p.axvline(0.5, color="#999999", lw=0.8, ls="--")
    ax_p.set(title="P(ablation > baseline)", xlabel="probability of improvement", xlim=(-0.05, 1.05))
    _legend(ax)
    return fig


def value_bias(runs: Runs) -> plt.Figure:
    """Value-estimation bias over training: the critic's Q estimate minus the discounted return obtained."""
    fig, ax = _evals_over_steps(runs, "bias")
    ax.axhline(0.0, color="#999999", lw=0.8, ls="--")
    ax.set(title="Value-estimation bias (Q estimate - discounted return)", xlabel="env steps",
           ylabel="bias (return units)")
    _legend(ax)
    return fig
