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
from td3lab.analysis.claims import StudyClaims, evaluate, rules
from td3lab.analysis.load import SEP, AnalysisError, load_runs
from td3lab.analysis.report import made_by, study_claims
from td3lab.analysis.stats import N_BOOT, summarize

LOOP_COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd"]


def _runs_of(table: pd.DataFrame, name: str) -> pd.DataFrame:
    t = table[table["included"]] if len(table) else table
    return t[t["name"] == name] if len(t) else t


def load_loops(paths: dict[str, Path], study: StudyClaims | None = None) -> dict[str, dict]:
    """Each loop's runs, summary and per-run table, summarised on its own."""
    out = {}
    walk = {study.env: study.walk_return} if study is not None and study.walk_return is not None else None
    for label, path in paths.items():
        runs = load_runs(path)
        if not len(runs.evals):
            raise AnalysisError(f"no run under {path} has an evaluation yet")
        summary, table = summarize(runs, walk_returns=walk)
        out[label] = {"path": Path(path), "runs": runs, "summary": summary, "table": table}
    return out


def _row(summary: pd.DataFrame, name: str) -> pd.Series | None:
    s = summary[(summary["name"] == name) & (summary["n"] > 0)]
    # The study's configuration: the one named alone, else the only one of that name.
    exact = s[s["configuration"].map(lambda c: c.split(SEP)[0] == name)]
    return exact.iloc[0] if len(exact) == 1 else None


def claims_markdown(loops: dict[str, dict], study: StudyClaims) -> str:
    """One row a claim: the claim, then the verdict and its counts under each loop."""
    labels = list(loops)
    head = ["configuration", "the study's claim", *labels]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for claim in study.claims:
        cells = []
        for label in labels:
            d = loops[label]
            runs, base = _runs_of(d["table"], claim.configuration), _runs_of(d["table"], "baseline")
            evals = d["runs"].evals
            v, counts = evaluate(study, claim, runs, _row(d["summary"], claim.configuration), evals, base,
                                 evals[evals["run_dir"].isin(base["run_dir"])] if len(base) else evals.iloc[0:0])
            cells.append(f"**{v}** ({counts})" if counts else v)
        lines.append("| " + " | ".join([claim.configuration, claim.words, *cells]) + " |")
    return "\n".join(lines) + "\n"


def caption(loops: dict[str, dict], study: StudyClaims, n_boot: int = N_BOOT) -> list[str]:
    out = []
    for label, d in loops.items():
        t = d["table"]
        n = t[t["included"]].groupby("name").size() if len(t) else pd.Series(dtype=int)
        per = ", ".join(f"{k} {v}" for k, v in n.items())
        origin = made_by(t, short=True) or "no provenance recorded"
        out.append(f"{label} ({d['path']}): completed runs a configuration: {per or 'none'}; {origin}.")
    out.append(rules(study))
    out.append(f"Final score: the mean of a run's last <=10 evaluations within its last 20% of steps; intervals: 95% "
               f"percentile bootstrap over runs ({n_boot} resamples), about [min, max] at n = 3.")
    return out


def eval_figure(loops: dict[str, dict], names: list[str]) -> plt.Figure:
    """Small multiples: one panel a configuration, each loop's seeds as thin lines and their median bold."""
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


def write_loops(paths: dict[str, Path], out: Path, claims: str | Path | None = None) -> tuple[Path, str]:
    """The claims table (loops.md) and the figure (loops_eval.png/.pdf) in ``out``; returns (out, markdown).
    The claims: ``claims`` (a file), else the claims file of the first study's runs."""
    first = load_runs(next(iter(paths.values())))
    study = study_claims(first, claims)
    if study is None:
        raise AnalysisError(f"no claims file lists the study of {next(iter(paths.values()))} "
                            f"({', '.join(sorted({str(s) for s in first.runs['study']}))}); give one with --claims")
    loops = load_loops(paths, study)
    names = [c.configuration for c in study.claims
             if any((d["runs"].runs["name"] == c.configuration).any() for d in loops.values())]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    fig = eval_figure(loops, names)
    for ext in ("png", "pdf"):
        fig.savefig(out / f"loops_eval.{ext}", dpi=200, metadata={"CreationDate": None} if ext == "pdf" else None)
    plt.close(fig)
    md = "".join(["# The study's claims under each training loop\n\n", claims_markdown(loops, study), "\n",
                  *(f"- {line}\n" for line in caption(loops, study))])
    (out / "loops.md").write_text(md)
    return out, md
