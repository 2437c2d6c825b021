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
from td3lab.analysis.stats import CONFIDENCE, iqm_trims

_PALETTE = ["#d62728", "#1f77b4", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22",
            "#7f7f7f"]
BASELINE_COLOR = "#111111"
STYLE = {"font.size": 9, "axes.titlesize": 10, "axes.labelsize": 9, "legend.fontsize": 7.5, "figure.dpi": 110,
         "savefig.dpi": 200, "axes.spines.top": False, "axes.spines.right": False}
MIN_BAND_RUNS = 5  # below it a percentile interval over runs is about their range: no band is drawn
BAND = f"band: {CONFIDENCE:.0%} percentile bootstrap over seeds, only from {MIN_BAND_RUNS} seeds on"


def colors(order: list[str], baseline: str = "baseline") -> dict[str, str]:
    """The same colour for the same configuration in every figure: the baseline black, the others in order."""
    out, palette = {}, iter(_PALETTE * 4)
    for label in order:
        out[label] = BASELINE_COLOR if label == baseline or (
            label.split(SEP)[0] == baseline and BASELINE_COLOR not in out.values()) else next(palette)
    return out


def footer(fig: plt.Figure, text: str) -> None:
    """Where a figure's runs came from, small, under the figure (kept inside it by the constrained layout), in
    lines of at most 110 characters or the figure's width."""
    with plt.rc_context(STYLE):
        chars = min(110, _chars(fig.get_figwidth(), fontsize=8))
        fig.supxlabel(textwrap.fill(text, chars), fontsize=8, color="#666666", x=0.995, ha="right")


def _thousands(value, _pos) -> str:
    return f"{value / 1e3:g}k" if value else "0"


def _legend_outside(ax) -> None:
    """The legend right of the axes, never over the data (the constrained layout makes room for it)."""
    ax.legend(frameon=False, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)


def _n_label(label: str, n: int) -> str:
    return f"{label} (n={n})"


def _draw(ax, d: pd.DataFrame, color: str, label: str, lw: float = 1.6) -> None:
    """One configuration's curve: its centre where >= 2 runs have data (its band from MIN_BAND_RUNS on); a single
    run's own line."""
    n_runs = int(d["n"].max()) if len(d) else 0
    if n_runs <= 1:
        ax.plot(d["x"], d["centre"], color=color, lw=0.9, ls="--", label=_n_label(label, n_runs))
        return
    ax.plot(d["x"], d["centre"], color=color, lw=lw, label=_n_label(label, n_runs))
    if n_runs >= MIN_BAND_RUNS:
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


def value_bias(curves: pd.DataFrame, order: list[str], bootstrapped: bool, env_id: str = "") -> plt.Figure:
    """Value-estimation bias over training: the critic's Q estimate minus what the episodes gave."""
    with plt.rc_context(STYLE):
        fig, ax = _curve_figure(curves, "value_bias", order)
        ax.axhline(0.0, color="#999999", lw=0.8, ls="--")
        what = ("a time-limit cut completed by the critic's own tail estimate" if bootstrapped
                else "a time-limit cut completed by the critic's tail estimate where a run logged it")
        ax.set(title=f"{env_id} value bias: Q estimate - discounted return\n({what})\nmean over seeds; {BAND}",
               xlabel="env steps", ylabel="bias (return units)")
        ax.xaxis.set_major_formatter(plt.FuncFormatter(_thousands))
        _legend_outside(ax)
    return fig


def final_scores(summary: pd.DataFrame, order: list[str], env_id: str = "", last_n: int = 10,
                 last_frac: float = 0.2) -> plt.Figure:
    """Final score per configuration (IQM and interval), the IQM difference to the baseline, and P(> baseline);
    the last two only where a configuration is compared with a baseline (not in a study of the baseline alone)."""
    s = summary[summary["n"] > 0].set_index("configuration")
    names = [c for c in order if c in s.index]
    palette = colors(order)
    compared = "iqm_diff_vs_baseline" in s.columns and s.loc[names, "iqm_diff_vs_baseline"].notna().any()
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(1, 3 if compared else 1, figsize=(9.6 if compared else 4.8,
                                 0.42 * len(names) + 1.4), constrained_layout=True, sharey=True, squeeze=False)
        ax, *compared_axes = axes[0]
        ax_d, ax_p = compared_axes if compared else (None, None)
        y = np.arange(len(names))[::-1]
        for yi, name in zip(y, names, strict=True):
            row = s.loc[name]
            c = palette[name]
            ax.errorbar(row["iqm"], yi, xerr=[[row["iqm"] - row["iqm_lo"]], [row["iqm_hi"] - row["iqm"]]], fmt="o",
                        color=c, capsize=3, label=_n_label(name, int(row["n"])))
            if compared and not pd.isna(row["iqm_diff_vs_baseline"]):
                d = row["iqm_diff_vs_baseline"]
                ax_d.errorbar(d, yi, xerr=[[d - row["iqm_diff_lo"]], [row["iqm_diff_hi"] - d]], fmt="o", color=c,
                              capsize=3)
                ax_p.errorbar(row["p_improve_vs_baseline"], yi,
                              xerr=[[row["p_improve_vs_baseline"] - row["p_improve_lo"]],
                                    [row["p_improve_hi"] - row["p_improve_vs_baseline"]]], fmt="o", color=c, capsize=3)
        ax.set_yticks(y, [_n_label(name, int(s.loc[name, "n"])) for name in names])  # n in the label: no legend
        # Below 4 runs a cell the IQM trims no run: it is the mean, and the figure says so (stats.iqm_trims).
        what = "IQM" if all(iqm_trims(int(n)) for n in s.loc[names, "n"]) else \
            "IQM; below 4 runs the mean" if any(iqm_trims(int(n)) for n in s.loc[names, "n"]) else "mean"
        ax.set(title=f"{env_id} final score\n({what}, {CONFIDENCE:.0%} bootstrap CI over runs)",
               xlabel=f"mean of the last <={last_n} evaluations (last {last_frac:.0%})", ylabel="configuration")
        if not compared:
            return fig
        ax_d.axvline(0.0, color="#999999", lw=0.8, ls="--")
        ax_d.set(title=f"{what.split(';')[0]} - baseline\n(X and Y resampled independently)", xlabel="return")
        ax_p.axvline(0.5, color="#999999", lw=0.8, ls="--")
        ax_p.set(title="P(configuration > baseline)\n(with its bootstrap CI)", xlabel="probability of improvement",
                 xlim=(-0.05, 1.05))
    return fig


def performance_profile(profile: pd.DataFrame, order: list[str], env_id: str = "") -> plt.Figure:
    """Fraction of runs whose final score exceeds each threshold (Agarwal et al. 2021), with its band."""
    with plt.rc_context(STYLE):
        fig, ax = _curve_figure(profile, "performance_profile", order)
        band = BAND.replace("seeds", "runs")
        ax.set(title=f"{env_id} performance profile: fraction of runs whose final score exceeds a threshold\n({band})",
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


# How a seed's last episodes end, marked at the end of its line (summary_runs.csv: walks, falls, stands, times_out).
OUTCOME_MARKERS = {"walks": ("o", "walks to the end"), "falls": ("x", "falls"), "stands": ("s", "stands"),
                   "times_out": ("^", "times out walking")}


def dominant_outcome(row) -> str | None:
    """The outcome of most of a run's last episodes (None where the env's terminations are not told apart)."""
    values = {k: row.get(k) for k in OUTCOME_MARKERS}
    if any(v is None or pd.isna(v) for v in values.values()):
        return None
    return max(values, key=values.get)


def _seeds(ax, group: dict, n_boot: int = 200) -> None:
    """One group's runs: each a thin line (its outcome marked at its end), their mean bold where every run has a
    value; a band only from 5 runs on (below that a percentile interval is about the runs' range)."""
    from td3lab.analysis.curves import aggregate

    series, color = group["series"], group["color"]
    if not series:
        return
    n = len(series)
    if group.get("centre_only"):  # a reference drawn beside another group: its mean alone, lighter
        agg = aggregate(series, None, n_boot, min_runs=n)
        ax.plot(agg["x"], agg["centre"], color=color, lw=1.3, alpha=0.55, label=f"{group['label']} (n={n})")
        return
    for (x, y), mark in zip(series, group.get("marks") or [None] * n, strict=True):
        ax.plot(x, y, color=color, lw=0.6, alpha=0.55)
        ok = ~np.isnan(np.asarray(y, float))
        if mark is not None and ok.any():
            ax.plot(np.asarray(x)[ok][-1], np.asarray(y)[ok][-1], marker=OUTCOME_MARKERS[mark][0], ms=5,
                    color=color, mfc="none" if mark != "falls" else color, mew=1.0, ls="none")
    agg = aggregate(series, None, n_boot, min_runs=n)
    ax.plot(agg["x"], agg["centre"], color=color, lw=1.8, label=f"{group['label']} (n={n})")
    if n >= MIN_BAND_RUNS:
        ax.fill_between(agg["x"], agg["lo"], agg["hi"], color=color, alpha=0.18, lw=0)


def seed_panels(rows: list[list[dict | None]], title: str, xlabel: str, ylabel: str, sharex: bool = True,
                marks: bool = False, row_height: float = 2.3, steps: bool = False, vline: float | None = None,
                panel_width: float = 2.9) -> plt.Figure:
    """Small multiples: a grid of panels (``rows`` of panel dicts: title, groups, optional xmax), every group's
    seeds as thin lines and their mean bold (``_seeds``), one y axis for all; the legend right of the grid.
    ``vline``: an x marked dotted in every panel (a horizon)."""
    ncols = max(len(r) for r in rows)
    width = panel_width * ncols + 2.3
    with plt.rc_context({**STYLE, "font.size": 8, "axes.titlesize": 8.5, "legend.fontsize": 8}):
        fig, axes = plt.subplots(len(rows), ncols, figsize=(width, row_height * len(rows) + 1.0),
                                 sharex=sharex, sharey=True, constrained_layout=True, squeeze=False)
        handles = {}
        for i, row in enumerate(rows):
            for j in range(ncols):
                ax = axes[i, j]
                panel = row[j] if j < len(row) else None
                if panel is None:
                    ax.set_visible(False)
                    continue
                for group in panel["groups"]:
                    _seeds(ax, group)
                if panel.get("xmax") is not None and not sharex:
                    ax.set_xlim(0, panel["xmax"] * 1.04)  # room for the end markers
                ax.axhline(0.0, color="#999999", lw=0.6, ls="--")
                if vline is not None:
                    ax.axvline(vline, color="#555555", lw=0.9, ls=":")
                if steps:
                    ax.xaxis.set_major_formatter(plt.FuncFormatter(_thousands))
                shown = [g for g in panel["groups"] if not g.get("centre_only") and g["series"]]
                ax.set_title(panel["title"] + (f" (n={len(shown[-1]['series'])})" if shown else " (no run)"))
                for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
                    key = lab.split(" (n=")[0]
                    handles.setdefault(key, (h, set()))[1].add(lab)
                if i == len(rows) - 1 or not sharex:
                    ax.set_xlabel(xlabel)
                if j == 0:
                    ax.set_ylabel(ylabel)
        # A label's n where it is the same in every panel, else (the loops side by side) in the panels' titles only.
        entries = [(h, next(iter(labs)) if len(labs) == 1 else key) for key, (h, labs) in handles.items()]
        if marks:
            entries += [(plt.Line2D([], [], marker=m, color="#444444", mfc="none" if k != "falls" else "#444444",
                                    ls="none"), f"seed's last training episodes mostly: {words}")
                        for k, (m, words) in OUTCOME_MARKERS.items()]
        fig.legend([h for h, _ in entries], [lab for _, lab in entries], loc="outside right center", frameon=False)
        fig.suptitle(fit_title(title, width, fontsize=9), fontsize=9)
    return fig


def fit_title(title: str, width_in: float, fontsize: float) -> str:
    """Each line of ``title`` wrapped to the figure's width, so that a figure of one or two panels does not cut its
    title off."""
    return "\n".join(textwrap.fill(line, _chars(width_in, fontsize)) for line in title.split("\n"))


def _chars(width_in: float, fontsize: float) -> int:
    """About how many characters of a font size fit a width (one about 0.55 of the font size wide)."""
    return int(width_in * 72 / (0.55 * fontsize))
