"""The same configurations trained under two loops, side by side: each claim of the seed study with its verdict
under each loop, and one figure of both loops' evaluation curves a configuration.

Each loop is its own study (its own results dir), summarised on its own, so every comparison with a baseline
stays inside one loop. The verdicts follow fixed rules (``verdict``), written from the counts, never by hand.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from td3lab.analysis import plots
from td3lab.analysis.load import SEP, AnalysisError, load_runs
from td3lab.analysis.report import STUDY_CLAIMS, made_by
from td3lab.analysis.stats import summarize
from td3lab.text import num as _num

# The seed study reports its baseline "by episode ~850".
HEADLINE_EPISODE = 850
# "Several dips": at least this many dips a run (an evaluation more than 100 below the run's best so far).
SEVERAL_DIPS = 2.0
# "Higher" or "lower" than the baseline needs this many runs of each: below it the interval is one point.
MIN_RUNS_TO_COMPARE = 3
LOOP_COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd"]


def _runs_of(table: pd.DataFrame, name: str) -> pd.DataFrame:
    t = table[table["included"]] if len(table) else table
    return t[t["name"] == name] if len(t) else t


def headline_reached(evals: pd.DataFrame, threshold: float, by_episode: int = HEADLINE_EPISODE) -> int:
    """Runs with an evaluation mean >= ``threshold`` at or before training episode ``by_episode``."""
    if not len(evals):
        return 0
    hit = evals[(evals["eval_mean"] >= threshold) & (evals["episode"] <= by_episode)]
    return int(hit["run_dir"].nunique())


def verdict(name: str, runs: pd.DataFrame, row: pd.Series | None, evals: pd.DataFrame,
            baseline_n: int | None = None) -> tuple[str, str]:
    """(verdict, the counts it rests on) for the seed study's claim about configuration ``name``.

    - "never rises above 0": confirmed when no run ever evaluated >= 0, else refuted (k of n did).
    - "learns": confirmed when more than half the runs evaluated >= 0; "several dips": confirmed when the runs
      average >= SEVERAL_DIPS dips; "slightly higher": higher / lower only where the IQM difference's interval
      excludes 0 with at least MIN_RUNS_TO_COMPARE runs of each (``baseline_n``: the baseline's), else
      inconclusive.
    - the baseline's "301.9 by episode ~850": confirmed when every run evaluated >= the solve threshold by
      episode 850; refuted when some did not though every run trained past episode 850; else inconclusive at
      this budget.
    """
    n = len(runs)
    if n == 0:
        return "no completed run", ""
    above0 = int(runs["steps_to_eval_0"].notna().sum())
    iqm = f"IQM {_num(row['iqm'])} [{_num(row['iqm_lo'])}, {_num(row['iqm_hi'])}]" if row is not None else ""
    counts = f"{above0} of {n} above 0; {iqm}"
    claim = STUDY_CLAIMS[name]
    if name == "baseline":
        thr = runs["solve_threshold"].dropna()
        thr = float(thr.iloc[0]) if len(thr) else 300.0
        reached = headline_reached(evals, thr)
        episodes = runs["episodes"].astype(int)
        ran = f"{episodes.min()}" if episodes.min() == episodes.max() else f"{episodes.min()}-{episodes.max()}"
        counts = f"{reached} of {n} evaluated >= {thr:g} by episode {HEADLINE_EPISODE}; episodes run {ran}; {counts}"
        if reached == n:
            return "confirmed", counts
        if (episodes >= HEADLINE_EPISODE).all():
            return "refuted", counts
        return "inconclusive at this budget", counts
    if claim.startswith("never rises above 0"):
        return ("confirmed" if above0 == 0 else "refuted"), counts
    parts = [f"learns: {'confirmed' if above0 > n / 2 else 'not seen'}"]
    if "higher" in claim and row is not None and not pd.isna(row.get("iqm_diff_vs_baseline")):
        lo, hi = row["iqm_diff_lo"], row["iqm_diff_hi"]
        enough = min(n, baseline_n if baseline_n is not None else n) >= MIN_RUNS_TO_COMPARE
        higher = ("higher" if lo > 0 else "lower" if hi < 0 else "inconclusive") if enough else \
            f"inconclusive (fewer than {MIN_RUNS_TO_COMPARE} runs)"
        parts.append(f"slightly higher: {higher}")
        counts += f"; IQM - baseline {_num(row['iqm_diff_vs_baseline'])} [{_num(lo)}, {_num(hi)}]"
    if "dips" in claim:
        d = float(runs["dips"].mean())
        parts.append(f"several dips: {'confirmed' if d >= SEVERAL_DIPS else 'not seen'}")
        counts += f"; {d:.1f} dips a run"
    return ", ".join(parts), counts


def load_loops(paths: dict[str, Path]) -> dict[str, dict]:
    """Each loop's runs, summary and per-run table, summarised on its own."""
    out = {}
    for label, path in paths.items():
        runs = load_runs(path)
        if not len(runs.evals):
            raise AnalysisError(f"no run under {path} has an evaluation yet")
        summary, table = summarize(runs)
        out[label] = {"path": Path(path), "runs": runs, "summary": summary, "table": table}
    return out


def _row(summary: pd.DataFrame, name: str) -> pd.Series | None:
    s = summary[(summary["name"] == name) & (summary["n"] > 0)]
    # The study's configuration: the one named alone, else the only one of that name.
    exact = s[s["configuration"].map(lambda c: c.split(SEP)[0] == name)]
    return exact.iloc[0] if len(exact) == 1 else None


def claims_markdown(loops: dict[str, dict]) -> str:
    """One row a claim: the claim, then the verdict and its counts under each loop."""
    labels = list(loops)
    head = ["configuration", "the seed study's claim", *labels]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, claim in STUDY_CLAIMS.items():
        cells = []
        for label in labels:
            d = loops[label]
            runs = _runs_of(d["table"], name)
            evals = d["runs"].evals
            evals = evals[evals["run_dir"].isin(runs["run_dir"])] if len(runs) else evals.iloc[0:0]
            v, counts = verdict(name, runs, _row(d["summary"], name), evals, len(_runs_of(d["table"], "baseline")))
            cells.append(f"**{v}** ({counts})" if counts else v)
        lines.append("| " + " | ".join([name, claim, *cells]) + " |")
    return "\n".join(lines) + "\n"


def caption(loops: dict[str, dict]) -> list[str]:
    out = []
    for label, d in loops.items():
        t = d["table"]
        n = t[t["included"]].groupby("name").size() if len(t) else pd.Series(dtype=int)
        per = ", ".join(f"{k} {v}" for k, v in n.items())
        origin = made_by(t, short=True) or "no provenance recorded"
        out.append(f"{label} ({d['path']}): completed runs a configuration: {per or 'none'}; {origin}.")
    out.append("Verdict rules: 'never rises above 0' is confirmed when no run's evaluation ever reached 0; "
               f"'learns' when more than half the runs' did; 'several dips' at >= {SEVERAL_DIPS:g} dips a run (an "
               "evaluation more than 100 below the run's best so far); 'slightly higher' only where the IQM "
               f"difference's 95% interval excludes 0, with at least {MIN_RUNS_TO_COMPARE} runs of each; the "
               "baseline's headline when every run evaluated at the solve "
               f"threshold by episode {HEADLINE_EPISODE}. Final score: the mean of the last 10 evaluations; "
               "intervals: 95% percentile bootstrap over runs (2000 resamples), about [min, max] at n = 3.")
    return out


def eval_figure(loops: dict[str, dict]) -> plt.Figure:
    """Small multiples: one panel a configuration, each loop's seeds as thin lines and their median bold."""
    names = [n for n in STUDY_CLAIMS if any((d["runs"].runs["name"] == n).any() for d in loops.values())]
    cols = 3
    rows = max(1, int(np.ceil(len(names) / cols)))
    with plt.rc_context({**plots.STYLE, "font.size": 8, "legend.fontsize": 8, "axes.titlesize": 9}):
        fig, axes = plt.subplots(rows, cols, figsize=(9.0, 2.5 * rows + 0.9), sharex=True, sharey=True,
                                 constrained_layout=True, squeeze=False)
        for ax, name in zip(axes.flat, names, strict=False):
            for color, (label, d) in zip(LOOP_COLORS, loops.items(), strict=False):
                t = _runs_of(d["table"], name)
                ev = d["runs"].evals
                ev = ev[ev["run_dir"].isin(t["run_dir"])] if len(t) else ev.iloc[0:0]
                if not len(ev):
                    continue
                wide = ev.pivot_table(index="global_step", columns="run_dir", values="eval_mean")
                for run in wide.columns:
                    ax.plot(wide.index / 1e3, wide[run], color=color, lw=0.6, alpha=0.45)
                full = wide.dropna()
                ax.plot(full.index / 1e3, full.median(axis=1), color=color, lw=1.8, label=f"{label}: n={wide.shape[1]}")
            ax.axhline(0.0, color="#999999", lw=0.6, ls="--")
            ax.set_title(name)
            ax.legend(frameon=False, loc="upper left")  # early training sits low: the top left is empty
        for ax in axes.flat[len(names):]:
            ax.set_visible(False)
        for ax in axes[-1]:
            ax.set_xlabel("env steps (thousands)")
        for ax in axes[:, 0]:
            ax.set_ylabel("evaluation return")
        fig.suptitle("BipedalWalker-v3: deterministic evaluation return (10 episodes every 5k steps) under each "
                     "training loop\nthin: each seed; bold: the median over seeds (no band at n < 5)", fontsize=9)
        footer = "\n".join(f"{label}: {made_by(d['table'], short=True) or 'no provenance recorded'}"
                            for label, d in loops.items())
        fig.supxlabel(footer, fontsize=8, color="#666666")
    return fig


def write_loops(paths: dict[str, Path], out: Path) -> tuple[Path, str]:
    """The claims table (loops.md) and the figure (loops_eval.png/.pdf) in ``out``; returns (out, markdown)."""
    loops = load_loops(paths)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    fig = eval_figure(loops)
    for ext in ("png", "pdf"):
        fig.savefig(out / f"loops_eval.{ext}", dpi=200, metadata={"CreationDate": None} if ext == "pdf" else None)
    plt.close(fig)
    md = "".join(["# The seed study's claims under each training loop\n\n", claims_markdown(loops), "\n",
                  *(f"- {line}\n" for line in caption(loops))])
    (out / "loops.md").write_text(md)
    return out, md
