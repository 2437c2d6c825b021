"""The report's words: a table's caption (``caption``: what ran, the final-score window, the intervals, small n,
multiple comparisons, provenance and CPU kinds, the runs left out) and its parts (``what_ran``, ``made_by``,
``cpu_kinds``), and the line beside each claim (``claim_lines``: its verdict and what the runs show). Text only,
from the summary and per-run tables; no figure, no file.
"""

from __future__ import annotations

import pandas as pd

from td3lab import schema
from td3lab.analysis.claims import StudyClaims, evaluate
from td3lab.analysis.load import CPU_PREDATES, CPU_UNFINISHED, SEP
from td3lab.analysis.measures import Evidence
from td3lab.analysis.stats import CONFIDENCE, iqm_trims
from td3lab.text import num as _num


def caption(summary: pd.DataFrame, table: pd.DataFrame, n_boot: int, last_n: int = 10,
            last_frac: float = 0.2) -> list[str]:
    """What the table's numbers cover, in words."""
    s = summary[summary["n"] > 0]
    lines = [ran] if (ran := what_ran(table)) else []
    if len(s):
        evals = sorted({int(v) for v in s["final_evals_median"].dropna()})
        lines.append(f"Final score: the mean of each run's last <={last_n} evaluations within its last "
                     f"{last_frac:.0%} of steps; here "
                     f"{'/'.join(map(str, evals))} evaluations a run, from step "
                     f"{int(s['final_from_step_min'].min()):,} to {int(s['final_to_step_max'].max()):,}.")
    at = summary["compared_at_step"].dropna()
    if len(at):
        lines.append(f"Unfinished runs included: every run is cut at step {int(at.iloc[0]):,}, the largest step all "
                     "included runs reached.")
    lines.append(f"Intervals: {CONFIDENCE:.0%} percentile bootstrap over runs ({n_boot} resamples, seed 0).")
    if len(s) and s["n"].min() < 5:
        lo_n, hi_n = int(s["n"].min()), int(s["n"].max())
        lines.append(f"With fewer than 5 runs (here n = {lo_n if lo_n == hi_n else f'{lo_n}-{hi_n}'}) a percentile "
                     "interval on n runs is close to [min, max] of the runs and under-covers; judge on counts too.")
    if len(s) and not s["n"].map(lambda n: iqm_trims(int(n))).all():
        lines.append("Below 4 runs a cell the IQM (a 25% trimmed mean) trims no run and is the mean: those cells "
                     "give the mean; a difference to the baseline is of the two sides' IQMs, each the mean below 4 "
                     "runs.")
    k = int((s["name"] != "baseline").sum()) if len(s) else 0
    if k > 1:
        lines.append(f"{k} configurations are each compared with one baseline: at a 5% level each, about "
                     f"{0.05 * k:.1f} spurious differences are expected; a Bonferroni level would be 5%/{k} = "
                     f"{5 / k:.1f}% a comparison.")
    origin = made_by(table)
    if origin:
        lines.append(origin)
    kinds = cpu_kinds(table)
    if kinds:
        lines.append(kinds)
    if len(table):
        for r in table[table["state"] == schema.FAILED].itertuples():
            lines.append(f"Failed, left out: {r.configuration} seed {r.seed} at step {r.reached_step}: {r.error}")
        unfinished = table[~table["included"] & (table["state"] != schema.FAILED)]
        for r in unfinished.itertuples():
            lines.append(f"Not in the statistics ({r.state}): {r.configuration} seed {r.seed}")
    return lines


def _span(values) -> str:
    v = sorted({int(x) for x in values.dropna()})
    return "-" if not v else f"{v[0]:,}" if len(v) == 1 else f"{v[0]:,}-{v[-1]:,}"


def what_ran(table: pd.DataFrame) -> str | None:
    """The runs the statistics count, in one line: how many, of how many configurations and seeds, their budget
    and their evaluation protocol (from each run's config.yaml)."""
    t = table[table["included"]] if len(table) else table
    if not len(t):
        return None
    seeds = sorted({int(x) for x in t["seed"]})
    seed_text = f"seeds {seeds[0]}-{seeds[-1]}" if seeds == list(range(seeds[0], seeds[-1] + 1)) and len(seeds) > 1 \
        else "seed" + ("s " if len(seeds) > 1 else " ") + ", ".join(map(str, seeds))
    line = (f"Runs counted: {len(t)} ({t['configuration'].nunique()} configurations, {seed_text}); "
            f"{_budget(t)}")
    if "eval_episodes" in t and t["eval_episodes"].notna().any():
        line += (f"; evaluation: {_span(t['eval_episodes'])} deterministic episodes every "
                 f"{_span(t['eval_every'])} env steps")
    return line + f"; {_span(t['episodes'])} training episodes a run."


def _budget(t: pd.DataFrame) -> str:
    """A study's budget in both units: its step budget, and its episode budget where it has one (the one a run
    reaches first stops it), with the steps and episodes its runs reached."""
    episodes = t["total_episodes"] if "total_episodes" in t else pd.Series(dtype=float)
    if not episodes.notna().any():
        return f"{_span(t['total_steps'])} env steps a run"
    return (f"a budget of {_span(episodes)} training episodes or {_span(t['total_steps'])} env steps a run, "
            f"whichever comes first (they stopped at {_span(t['reached_step'])} env steps)")


def _union(values) -> list[str]:
    """The distinct items of comma-joined strings, in order of first appearance (missing values skipped)."""
    return list(dict.fromkeys(x for v in values if isinstance(v, str) and v for x in v.split(", ")))


def _minutes(seconds: pd.Series) -> str:
    m = seconds / 60.0
    return f"{m.min():.0f}-{m.max():.0f} min (median {m.median():.0f})"


def cpu_time(t: pd.DataFrame) -> str:
    """The runs' process CPU time (cpu_s: every launch's, summed), beside their wall time, which also counts the time
    a run sat stopped (SIGSTOP) or shared its cores; where runs do not record it, why (cpu_gap), in words."""
    cpu = pd.to_numeric(t["cpu_s"], errors="coerce") if "cpu_s" in t else pd.Series(float("nan"), index=t.index)
    gaps = t["cpu_gap"] if "cpu_gap" in t else pd.Series(None, index=t.index, dtype=object)
    gaps = gaps[cpu.isna()].map(lambda g: g if g == CPU_UNFINISHED else CPU_PREDATES)
    if not len(gaps):
        return f"CPU time a run {_minutes(cpu)}"
    predate, unfinished = int((gaps == CPU_PREDATES).sum()), int((gaps == CPU_UNFINISHED).sum())
    if len(gaps) == len(t) and not unfinished:
        return "CPU time not recorded (runs predate it)"
    if len(gaps) == len(t) and not predate:
        return "CPU time not recorded (each run has a launch killed or still running)"
    why = ", ".join([*([f"{predate} {'predates' if predate == 1 else 'predate'} it"] if predate else []),
                     *([f"{unfinished} {'has' if unfinished == 1 else 'have'} a launch killed or still running"]
                       if unfinished else [])])
    if len(gaps) == len(t):
        return f"CPU time not recorded ({why})"
    recorded = len(t) - len(gaps)
    return f"CPU time a run {_minutes(cpu.dropna())} for the {recorded} of {len(t)} runs that record it ({why})"


def made_by(table: pd.DataFrame, short: bool = False) -> str | None:
    """Where the counted runs came from: td3lab commits, CPU, torch and gymnasium (their provenance.json), the
    wall time and CPU time a run, and how many runs record none; ``short`` for a figure's footer. None without any
    record."""
    t = table[table["included"]] if len(table) and "included" in table else table
    if not len(t) or "commits" not in t:
        return None
    recorded = t["cpu"].map(lambda v: isinstance(v, str) and bool(v))
    if not recorded.any():
        return None
    commits, cpus = _union(t["commits"]), _union(t["cpu"])
    torch, gym = ", ".join(_union(t["torch"])), ", ".join(_union(t["gymnasium"]))
    shown = ", ".join(commits) if len(commits) <= 4 else f"{commits[0]} ... {commits[-1]} ({len(commits)} commits)"
    missing = int((~recorded).sum())
    if short:
        line = f"runs made by td3lab {shown or '(commit not recorded)'} on {'; '.join(cpus)}, torch {torch}"
        return line + (f"; {missing} of {len(t)} runs without provenance" if missing else "")
    line = (f"Made by td3lab commits {', '.join(commits) or '(not recorded: an installed package)'} on "
            f"{'; '.join(cpus)}, torch {torch}, gymnasium {gym}")
    wall = pd.to_numeric(t["wall_s"], errors="coerce").dropna()
    if len(wall):
        line += f"; wall time a run {_minutes(wall)}"
    cpu_known = "cpu_s" in t and pd.to_numeric(t["cpu_s"], errors="coerce").notna().any()
    if len(wall) or cpu_known:
        line += f"; {cpu_time(t)}"
    if missing:
        line += f"; {missing} of {len(t)} runs record no provenance"
    return line + " (each run's provenance.json records every launch)."


def cpu_kinds(table: pd.DataFrame) -> str | None:
    """Which CPU kinds made which cells' runs, where the counted runs come from more than one kind: a seed's runs
    are bit-identical on one CPU kind only, so one seed number on two kinds is two independent draws."""
    t = table[table["included"]] if len(table) and "included" in table else table
    if not len(t) or "cpu" not in t:
        return None
    cpu = t["cpu"].map(lambda v: v if isinstance(v, str) and v else "not recorded")
    if cpu.nunique() < 2:
        return None

    def cells(g: pd.DataFrame) -> str:
        return ", ".join(f"{c} {k}" for c, k in g.groupby("configuration", sort=False).size().items())

    per = "; ".join(f"{kind}: {cells(g)}" for kind, g in t.assign(cpu=cpu).groupby("cpu", sort=True))
    return (f"Runs by CPU kind ({per}): a run is bit-identical only on one CPU kind, so the same seed on two kinds is "
            "two independent draws; no comparison here pairs runs by seed.")


def _pct(v) -> str:
    return "-" if v is None or pd.isna(v) else f"{100 * v:.0f}%"


def _seed_line(r) -> str:
    """One run in a claim's line: its first evaluation above 0, final score, dips and how its last episodes end."""
    first = "never" if pd.isna(r.steps_to_eval_0) else f"at {int(r.steps_to_eval_0) / 1e3:g}k"
    ends = f"walks {_pct(r.walks)}, falls {_pct(r.falls)}, " if not pd.isna(r.walks) else ""
    ends += f"stands {_pct(r.stands)}, times out {_pct(r.times_out)}"
    return f"seed {r.seed}: first eval >= 0 {first}, final {_num(r.final_score)}, {int(r.dips)} dips, {ends}"


def claim_lines(summary: pd.DataFrame, table: pd.DataFrame, evals: pd.DataFrame, study: StudyClaims,
                swept: list[str] | tuple = (), last_frac: float = 0.2,
                episodes: pd.DataFrame | None = None) -> dict[str, str]:
    """Beside each claim of the study, its verdict (td3lab.analysis.claims) and what these runs show: counts over
    runs, the final score, and per seed its first evaluation above 0, final score, dips and how its last episodes
    end. A claim is answered for each configuration with runs here, or that the study's sweeps list (``swept``):
    a study of the baseline alone (Stage 2) says nothing of the ablations it never ran. By the claim's
    configuration, in the claims file's order."""
    s = summary.set_index("configuration")
    t = table[table["included"]] if len(table) else table

    def evidence(label) -> Evidence | None:
        if not isinstance(label, str):
            return None
        return Evidence.of(t[t["configuration"] == label], evals, episodes,
                           s.loc[label] if label in s.index else None)

    out = {}
    for claim in study.claims:
        name = claim.configuration
        labels = [c for c in s.index if c.split(SEP)[0] == name]
        if name not in s.index and len(labels) == 1:
            name = labels[0]  # the study's configuration carries a label suffix here
        if name not in s.index and name not in swept:
            continue
        head = f"**{name}** ({study.source}: {claim.words})"
        if name not in s.index or s.loc[name, "n"] == 0:
            out[claim.configuration] = f"{head}: no completed run yet."
            continue
        base = s.loc[name, "baseline"] if "baseline" in s.columns else None
        verdict, counts = evaluate(study, claim, evidence(name), evidence(base),
                                   evidence(control_label(s, base, study.control)))
        line = f"{head}: **{verdict}** ({counts}; n={int(s.loc[name, 'n'])})"
        out[claim.configuration] = line + _shown(s, t[t["configuration"] == name], name, base, last_frac)
    return out


def _shown(s: pd.DataFrame, runs: pd.DataFrame, name: str, base, last_frac: float) -> str:
    """What a claim's configuration ``name`` shows beside its verdict (``s``: the summary by configuration,
    ``runs``: its counted runs): how many reached the solve threshold, its dips (and the baseline's), how many
    seeds walk to the end, then each seed's line."""
    r = s.loc[name]
    n = int(r["n"])
    line = ""
    thr = runs["solve_threshold"].dropna()
    if len(thr) and thr.nunique() == 1:
        line += f"; {int(runs['steps_to_eval_solve'].notna().sum())} of {n} evaluated >= {thr.iloc[0]:g}"
    if name.split(SEP)[0] == "baseline":  # the baseline is not compared with itself
        line += f"; dips {_num(r['dips'])} a run"
    else:
        base_dips = _num(s.loc[base, "dips"]) if isinstance(base, str) and base in s.index else "-"
        line += (f"; P(> baseline) {_num(r.get('p_improve_vs_baseline'), 2)}"
                 f"; dips {_num(r['dips'])} a run (baseline {base_dips})")
    if runs["walks"].notna().any():
        line += (f"; {int((runs['walks'] > 0).sum())} of {n} seeds walk to the end in their last "
                 f"{last_frac:.0%} of episodes")
    return line + ". " + "; ".join(_seed_line(x) for x in runs.sort_values("seed").itertuples()) + "."


def control_label(summary: pd.DataFrame, baseline, control: str | None) -> str | None:
    """The configuration of a study (``summary`` indexed by configuration) that is the claims' positive control: the
    configuration's own baseline where it bears the control's name, else the one configuration of that name."""
    if control is None:
        return None
    if isinstance(baseline, str) and baseline.split(SEP)[0] == control:
        return baseline
    named = [c for c in summary.index if c.split(SEP)[0] == control]
    return named[0] if len(named) == 1 else None

