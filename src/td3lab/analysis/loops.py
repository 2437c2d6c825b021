"""The same configurations trained under two loops, side by side: each claim of the seed study with its verdict
under each loop, and one figure of both loops' evaluation curves a configuration.

Each loop is its own study (its own results dir), summarised on its own, so every comparison with a baseline
stays inside one loop. The verdicts follow fixed rules (``verdict``), written from the counts, never by hand.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import pandas as pd

from td3lab.analysis import plots
from td3lab.analysis.captions import made_by
from td3lab.analysis.claims import Claim, StudyClaims, evaluate, find_claims, read_claims, rules, walk_returns
from td3lab.analysis.figures import SEED_FIGURES, SEED_LEGEND, included_runs, save_figures, seed_group
from td3lab.analysis.load import SEP, AnalysisError, load_runs
from td3lab.analysis.measures import Evidence, central
from td3lab.analysis.stats import CONFIDENCE, N_BOOT, summarize

LOOP_COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf"]


def _runs_of(table: pd.DataFrame, name: str) -> pd.DataFrame:
    return included_runs(table, "name", name)


def _included(table: pd.DataFrame) -> pd.DataFrame:
    return table[table["included"]] if len(table) else pd.DataFrame(columns=["cpu"])


def load_loops(paths: dict[str, Path], files: list[StudyClaims] = (), loaded: dict | None = None) -> dict[str, dict]:
    """Each loop's runs (``loaded``: already read, by label), summary and per-run table, summarised on its own."""
    out = {}
    walk = walk_returns(list(files))
    for label, path in paths.items():
        runs = (loaded or {}).get(label) or load_runs(path)
        if not len(runs.evals):
            raise AnalysisError(f"no run under {path} has an evaluation yet")
        summary, table = summarize(runs, walk_returns=walk)
        out[label] = {"path": Path(path), "runs": runs, "summary": summary, "table": table}
    return out


def summary_row(summary: pd.DataFrame, name: str) -> pd.Series | None:
    s = summary[(summary["name"] == name) & (summary["n"] > 0)]
    # The study's configuration: the one named alone, else the only one of that name.
    exact = s[s["configuration"].map(lambda c: c.split(SEP)[0] == name)]
    return exact.iloc[0] if len(exact) == 1 else None


def compared(loops: dict[str, dict], study: StudyClaims) -> list[str]:
    """The claims' configurations that every loop has completed runs of or sweeps (its multirun.yaml lists it: a
    run still to come, shown as such), with completed runs under two loops at least, in the claims file's order."""
    def has_runs(d: dict, name: str) -> bool:
        return bool(len(_runs_of(d["table"], name)))

    return [c.configuration for c in study.claims
            if all(has_runs(d, c.configuration) or c.configuration in d["runs"].swept for d in loops.values())
            and sum(has_runs(d, c.configuration) for d in loops.values()) >= 2]


def _judged(d: dict, study: StudyClaims, claim: Claim, runs: pd.DataFrame, row: pd.Series | None) -> tuple[str, str]:
    """(verdict, counts) of ``claim`` on one loop's completed ``runs`` of its configuration and their summary
    ``row``: each loop's claims are judged against that loop's own baseline and control."""
    evals, episodes = d["runs"].evals, d["runs"].episodes
    base, control = (Evidence.of(_runs_of(d["table"], name), evals, episodes)
                     for name in ("baseline", study.control or "baseline"))
    return evaluate(study, claim, Evidence.of(runs, evals, episodes, row), base, control)


def _n_at(loops: dict[str, dict], names: list[str]) -> str:
    """The runs a configuration has across the loops, as a caption says it: "n = 3", "n = 1-3", else "these n"."""
    ns = sorted({len(_runs_of(d["table"], name)) for d in loops.values() for name in names} - {0})
    return f"n = {ns[0]}" if len(ns) == 1 else f"n = {ns[0]}-{ns[-1]}" if ns else "these n"


def claims_markdown(loops: dict[str, dict], study: StudyClaims, names: list[str]) -> str:
    """One row a claim of ``names``: the claim, then the verdict and its counts under each loop."""
    labels = list(loops)
    head = ["configuration", "the study's claim", *labels]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for claim in study.claims:
        if claim.configuration not in names:
            continue
        cells = []
        for label in labels:
            runs = _runs_of(loops[label]["table"], claim.configuration)
            if not len(runs):
                cells.append("not run yet (swept, no completed run)")
                continue
            row = summary_row(loops[label]["summary"], claim.configuration)
            v, counts = _judged(loops[label], study, claim, runs, row)
            cells.append(f"**{v}** ({counts})" if counts else v)
        lines.append("| " + " | ".join([claim.configuration, claim.words, *cells]) + " |")
    return "\n".join(lines) + "\n"


def headline_markdown(loops: dict[str, dict], study: StudyClaims, names: list[str]) -> str:
    """The comparison in brief, for a README: a claim a row, and under each loop its runs' final score (n, the
    mean or IQM by stats.iqm_trims, its interval) and the verdict alone; the counts are in loops.md."""
    labels = list(loops)
    head = ["configuration", "the study's claim", *(f"{label}: final score (n)" for label in labels),
            *(f"{label}: verdict" for label in labels)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for claim in study.claims:
        if claim.configuration not in names:
            continue
        scores, verdicts = [], []
        for d in loops.values():
            runs = _runs_of(d["table"], claim.configuration)
            if not len(runs):
                scores.append("not run yet")
                verdicts.append("-")
                continue
            row = summary_row(d["summary"], claim.configuration)
            n = len(runs)
            scores.append(f"{central(n)} {row['iqm']:.1f} [{row['iqm_lo']:.1f}, {row['iqm_hi']:.1f}] ({n})"
                          if row is not None else f"no one score (its {n} runs differ in their overrides)")
            verdicts.append(_judged(d, study, claim, runs, row)[0])
        lines.append("| " + " | ".join([claim.configuration, claim.words, *scores, *verdicts]) + " |")
    return "\n".join(lines) + "\n"


def caption(loops: dict[str, dict], study: StudyClaims, names: list[str], n_boot: int = N_BOOT, last_n: int = 10,
            last_frac: float = 0.2) -> list[str]:
    out = []
    for label, d in loops.items():
        t = d["table"]
        n = t[t["included"]].groupby("name").size() if len(t) else pd.Series(dtype=int)
        per = ", ".join(f"{k} {v}" for k, v in n.items())
        origin = made_by(t, short=True) or "no provenance recorded"
        out.append(f"{label} ({d['path']}): completed runs a configuration: {per or 'none'}; {origin}.")
    kinds = {label: sorted({c for c in _included(d["table"])["cpu"] if isinstance(c, str) and c})
             for label, d in loops.items()}
    every = sorted({c for k in kinds.values() for c in k})
    if len(every) > 1:
        out.append(f"The loops' runs come from {len(every)} CPU kinds ("
                   + "; ".join(f"{label}: {', '.join(k) or 'not recorded'}" for label, k in kinds.items())
                   + "): a run is bit-identical only on one CPU kind, so a seed number under loops on two kinds is "
                   "two independent draws, never a pair.")
    elif every:
        out.append(f"Every run on one CPU kind ({every[0]}); each loop is still its own sample: no comparison here "
                   "pairs runs by seed.")
    left = [c.configuration for c in study.claims if c.configuration not in names]
    if left:
        out.append(f"Not compared (not run or swept under every loop): {', '.join(left)}.")
    out.append(rules(study))
    at = _n_at(loops, names)
    out.append(f"Final score: the mean of a run's last <={last_n} evaluations within its last {last_frac:.0%} of "
               f"steps; intervals: {CONFIDENCE:.0%} percentile bootstrap over runs ({n_boot} resamples), about "
               f"[min, max] at {at}.")
    return out


def loop_figures(loops: dict[str, dict], names: list[str], env_id: str, window: int = 100) -> dict[str, plt.Figure]:
    """The study's two figures with the loops side by side: one row a configuration, one column a loop, that loop's
    baseline mean drawn in every panel (figures.SEED_FIGURES, plots.seed_panels)."""
    figs = {}
    palette = dict(zip(loops, LOOP_COLORS, strict=False))
    for stem, curve, what, xlabel, sharex in SEED_FIGURES:
        rows = []
        for name in names:
            row = []
            for label, d in loops.items():
                mine = _runs_of(d["table"], name)
                groups = [seed_group(d["runs"], mine, curve, window, palette[label], label)]
                if name != "baseline":
                    groups.insert(0, seed_group(d["runs"], _runs_of(d["table"], "baseline"), curve, window,
                                                plots.BASELINE_COLOR, "baseline of the same loop: mean",
                                                centre_only=True))
                xmax = float(mine["episodes"].max()) if not sharex and len(mine) else None
                row.append({"title": f"{name}\n{label}", "groups": groups, "xmax": xmax})
            rows.append(row)
        marks = any(len(d["table"]) and d["table"]["walks"].notna().any() for d in loops.values())
        origin = "; ".join(f"{label}: {made_by(d['table'], short=True) or 'no provenance recorded'}"
                           for label, d in loops.items())
        fig = plots.seed_panels(rows, f"{env_id} {what.format(window=window)}, each loop side by side\n{SEED_LEGEND}",
                                xlabel, "return per episode", sharex=sharex, marks=marks, row_height=2.0,
                                steps=sharex)
        plots.footer(fig, origin)
        figs[f"loops_{stem.split('_')[0]}"] = fig
    return figs


def write_loops(paths: dict[str, Path], out: Path, claims: str | Path | None = None,
                figures: bool = True) -> tuple[Path, str]:
    """The claims table (loops.md) and the figures (loops_eval, loops_training: .png and .pdf) in ``out``, of the
    claims' configurations that every loop ran or sweeps (``compared``; the caption names the others); returns
    (out, markdown). ``figures=False``: the tables only (loops.md, headline.md), the same bytes.
    The claims: ``claims`` (a file), else the first claims file that lists every study compared."""
    loaded = {label: load_runs(p) for label, p in paths.items()}
    studies = sorted({str(s) for r in loaded.values() for s in r.runs["study"]})
    files = [read_claims(claims)] if claims is not None else find_claims(studies, every=True)
    if not files:
        raise AnalysisError(f"no claims file lists every study compared ({', '.join(studies)}); give one with "
                            "--claims")
    study = files[0]
    loops = load_loops(paths, files, loaded)
    names = compared(loops, study)
    if not names:
        raise AnalysisError(f"no configuration of {study.path.name} has completed runs under every loop compared "
                            f"({', '.join(loops)}), or under two of them and swept under the others")
    if len(loops) > len(LOOP_COLORS):
        raise AnalysisError(f"{len(loops)} loops compared; at most {len(LOOP_COLORS)} (one colour each)")
    # Everything is computed before anything is written: an error leaves out as it was.
    md = "".join(["# The study's claims under each training loop\n\n", claims_markdown(loops, study, names), "\n",
                  *(f"- {line}\n" for line in caption(loops, study, names))])
    figs = loop_figures(loops, names, study.env) if figures else {}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    save_figures(figs, out)
    (out / "loops.md").write_text(md)
    (out / "headline.md").write_text("# headline\n\n" + headline_markdown(loops, study, names) + "\n" + "".join(
        f"- {line}\n" for line in headline_caption(loops, names)))
    return out, md


def headline_caption(loops: dict[str, dict], names: list[str]) -> list[str]:
    at = _n_at(loops, names)
    cpus = sorted({c for d in loops.values() for c in _included(d["table"])["cpu"] if isinstance(c, str) and c})
    return [f"Final score: each run's mean of its last <=10 evaluations within its last 20% of steps; over runs the "
            f"mean below 4 runs (the IQM trims none there), the IQM from 4; 95% percentile-bootstrap interval, about "
            f"[min, max] at {at}. Runs on {'; '.join(cpus) or 'CPUs not recorded'}."]
