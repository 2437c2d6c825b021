"""The study's figures, as matplotlib Figures drawn from the tidy curves and summary tables.

One colour a configuration, from the study's own configuration order (the baseline first, in black); every
figure states its n and its interval. Importing this module changes no matplotlib state: each figure is drawn
inside its own ``rc_context``.
"""

from __future__ import annotations

import textwrap

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from td3lab.analysis.load import SEP
from td3lab.analysis.stats import CONFIDENCE

_PALETTE = ["#d62728", "#1f77b4", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22",
            "#7f7f7f"]
BASELINE_COLOR = "#111111"
STYLE = {"font.size": 9, "axes.titlesize": 10, "axes.labelsize": 9, "legend.fontsize": 7.5, "figure.dpi": 110,
         "savefig.dpi": 200, "axes.spines.top": False, "axes.spines.right": False}
BAND = f"band: {CONFIDENCE:.0%} percentile bootstrap over seeds"


def colors(order: list[str], baseline: str = "baseline") -> dict[str, str]:
    """The same colour for the same configuration in every figure: the baseline black, the others in order."""
    out, palette = {}, iter(_PALETTE * 4)
    for label in order:
        out[label] = BASELINE_COLOR if label == baseline or (
            label.split(SEP)[0] == baseline and BASELINE_COLOR not in out.values()) else next(palette)
    return out


def footer(fig: plt.Figure, text: str) -> None:
    """Where a figure's runs came from, small, under the figure (kept inside it by the constrained layout)."""
    with plt.rc_context(STYLE):
        fig.supxlabel(textwrap.fill(text, 110), fontsize=8, color="#666666", x=0.995, ha="right")


def _legend_outside(ax) -> None:
    """The legend right of the axes, never over the data (the constrained layout makes room for it)."""
    ax.legend(frameon=False, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)


def _n_label(label: str, n: int) -> str:
    return f"{label} (n={n})"


def _draw(ax, d: pd.DataFrame, color: str, label: str, lw: float = 1.6) -> None:
    """One configuration's curve: its centre and band where >= 2 runs have data; a single run's own line."""
    n_runs = int(d["n"].max()) if len(d) else 0
    if n_runs <= 1:
        ax.plot(d["x"], d["centre"], color=color, lw=0.9, ls="--", label=_n_label(label, n_runs))
        return
    ax.plot(d["x"], d["centre"], color=color, lw=lw, label=_n_label(label, n_runs))
    ax.fill_between(d["x"], d["lo"], d["hi"], color=color, alpha=0.18, lw=0)


def _curve_figure(curves: pd.DataFrame, curve: str, order: list[str], ax=None):
    palette = colors(order)
    fig = None
    if ax is None:
        fig, ax = plt.subplots(figsize=(7.6, 3.8), constrained_layout=True)  # room for the legend beside it
    for label in order:
        d = curves[(curves["configuration"] == label) & (curves["curve"] == curve)]
        if len(d):
            _draw(ax, d, palette[label], label)
    return fig, ax


def training_returns(curves: pd.DataFrame, order: list[str], window: int = 100, env_id: str = "") -> plt.Figure:
    """The study's figure 1: the training return's moving average (full windows only) against episodes, the raw
    return per episode behind it, and the same average against env steps."""
    with plt.rc_context(STYLE):
        fig, (ax_ep, ax_st) = plt.subplots(1, 2, figsize=(8.4, 3.4), constrained_layout=True)
        palette = colors(order)
        for label in order:
            raw = curves[(curves["configuration"] == label) & (curves["curve"] == "train_return_episode")]
            has_ma = ((curves["configuration"] == label) & (curves["curve"] == "train_return_ma_episode")).any()
            if len(raw):  # without a full window yet, the raw line carries the legend entry
                ax_ep.plot(raw["x"], raw["centre"], color=palette[label], lw=0.4 if has_ma else 0.9,
                           alpha=0.25 if has_ma else 0.8,
                           label=None if has_ma else _n_label(label + ", no full window yet", int(raw["n"].max())))
        _curve_figure(curves, "train_return_ma_episode", order, ax_ep)
        _curve_figure(curves, "train_return_ma_step", order, ax_st)
        fig.suptitle(f"{env_id} training return: {window}-episode moving average (full windows only)\n{BAND}",
                     fontsize=9.5)
        ax_ep.set(title="against episodes, to the last every seed reached\n(faint: the return per episode, mean over "
                        "seeds)", xlabel="episode",
                  ylabel="return per episode")
        ax_st.set(title="against env steps", xlabel="env steps", ylabel="return per episode")
        handles, labels = ax_ep.get_legend_handles_labels()  # one legend for both panels, right of them
        fig.legend(handles, labels, loc="outside right center", frameon=False)
    return fig


def eval_returns(curves: pd.DataFrame, order: list[str], env_id: str = "") -> plt.Figure:
    """The study's figure 2: the deterministic evaluation return during training."""
    with plt.rc_context(STYLE):
        fig, ax = _curve_figure(curves, "eval_mean", order)
        ax.set(title=f"{env_id} evaluation return during training\n(mean over seeds; {BAND})", xlabel="env steps",
               ylabel="mean return of the evaluation episodes")
        _legend_outside(ax)
    return fig


def value_bias(curves: pd.DataFrame, order: list[str], bootstrapped: bool, env_id: str = "") -> plt.Figure:
    """Value-estimation bias over training: the critic's Q estimate minus what the episodes gave."""
    with plt.rc_context(STYLE):
        fig, ax = _curve_figure(curves, "value_bias", order)
        ax.axhline(0.0, color="#999999", lw=0.8, ls="--")
        what = ("a time-limit cut completed by the critic's own tail estimate" if bootstrapped
                else "a time-limit cut completed by the critic's tail estimate where a run logged it")
        ax.set(title=f"{env_id} value bias: Q estimate - discounted return\n({what})\nmean over seeds; {BAND}",
               xlabel="env steps", ylabel="bias (return units)")
        _legend_outside(ax)
    return fig


def final_scores(summary: pd.DataFrame, order: list[str], env_id: str = "") -> plt.Figure:
    """Final score per configuration (IQM and interval), the IQM difference to the baseline, and P(> baseline)."""
    s = summary[summary["n"] > 0].set_index("configuration")
    names = [c for c in order if c in s.index]
    palette = colors(order)
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(1, 3, figsize=(9.6, 0.42 * len(names) + 1.4), constrained_layout=True,
                                 sharey=True)
        ax, ax_d, ax_p = axes
        y = np.arange(len(names))[::-1]
        for yi, name in zip(y, names, strict=True):
            row = s.loc[name]
            c = palette[name]
            ax.errorbar(row["iqm"], yi, xerr=[[row["iqm"] - row["iqm_lo"]], [row["iqm_hi"] - row["iqm"]]], fmt="o",
                        color=c, capsize=3, label=_n_label(name, int(row["n"])))
            if "iqm_diff_vs_baseline" in row and not pd.isna(row.get("iqm_diff_vs_baseline")):
                d = row["iqm_diff_vs_baseline"]
                ax_d.errorbar(d, yi, xerr=[[d - row["iqm_diff_lo"]], [row["iqm_diff_hi"] - d]], fmt="o", color=c,
                              capsize=3)
                ax_p.errorbar(row["p_improve_vs_baseline"], yi,
                              xerr=[[row["p_improve_vs_baseline"] - row["p_improve_lo"]],
                                    [row["p_improve_hi"] - row["p_improve_vs_baseline"]]], fmt="o", color=c, capsize=3)
        ax.set_yticks(y, [_n_label(name, int(s.loc[name, "n"])) for name in names])  # n in the label: no legend
        ax.set(title=f"{env_id} final score\n(IQM, {CONFIDENCE:.0%} bootstrap CI over runs)",
               xlabel="mean of the last <=10 evaluations (last 20%)", ylabel="configuration")
        ax_d.axvline(0.0, color="#999999", lw=0.8, ls="--")
        ax_d.set(title="IQM - baseline IQM\n(X and Y resampled independently)", xlabel="return")
        ax_p.axvline(0.5, color="#999999", lw=0.8, ls="--")
        ax_p.set(title="P(configuration > baseline)\n(with its bootstrap CI)", xlabel="probability of improvement",
                 xlim=(-0.05, 1.05))
    return fig


def performance_profile(profile: pd.DataFrame, order: list[str], env_id: str = "") -> plt.Figure:
    """Fraction of runs whose final score exceeds each threshold (Agarwal et al. 2021), with its band."""
    with plt.rc_context(STYLE):
        fig, ax = _curve_figure(profile, "performance_profile", order)
        band = BAND.replace("seeds", "runs")
        ax.set(title=f"{env_id} performance profile: fraction of runs with final score > tau\n({band})",
               xlabel="threshold on the final score", ylabel="fraction of runs", ylim=(-0.03, 1.03))
        _legend_outside(ax)
    return fig


def dose_response(summary: pd.DataFrame, runs_table: pd.DataFrame, key: str, name: str, env_id: str = "",
                  budget: int | None = None) -> plt.Figure:
    """A swept numeric key against the final score of the configurations of one name (IQM and interval); the
    configurations of one step budget where the study holds several."""
    s = summary[(summary["name"] == name) & (summary["n"] > 0)]
    values = runs_table.drop_duplicates("configuration").set_index("configuration")[key]
    x = np.array([float(values[c]) for c in s["configuration"]])
    order = np.argsort(x)
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=(4.8, 3.2), constrained_layout=True)
        iq, lo, hi = (s[c].to_numpy(float)[order] for c in ("iqm", "iqm_lo", "iqm_hi"))
        ax.errorbar(x[order], iq, yerr=[iq - lo, hi - iq], fmt="o-", color=BASELINE_COLOR, capsize=3)
        for xi, yi, n in zip(x[order], iq, s["n"].to_numpy()[order], strict=True):
            ax.annotate(f"n={n}", (xi, yi), textcoords="offset points", xytext=(4, 4), fontsize=7)
        at = f" at {budget:,} steps" if budget is not None else ""
        ax.set(title=f"{env_id} {name}: final score against {key}{at}\n(IQM, {CONFIDENCE:.0%} bootstrap CI over runs)",
               xlabel=key, ylabel="final score")
        if np.all(x > 0) and x.max() / x.min() >= 10:
            ax.set_xscale("log")
    return fig
