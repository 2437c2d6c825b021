"""A study's report: the figures (PNG and PDF), summary.csv, summary_runs.csv, curves.csv and summary.md.

One section a env: runs of different envs are never in one statistic.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import matplotlib.pyplot as plt
import pandas as pd

from td3lab import schema
from td3lab.analysis import plots
from td3lab.analysis.claims import StudyClaims, evaluate, find_claims, read_claims, rules, walk_returns
from td3lab.analysis.curves import curves as make_curves
from td3lab.analysis.curves import performance_profile, run_series
from td3lab.analysis.load import SEP, AnalysisError, Runs, load_runs
from td3lab.analysis.measures import Evidence
from td3lab.analysis.stats import CONFIDENCE, N_BOOT, iqm_trims, summarize
from td3lab.analysis.tables import columns_section, markdown_table, per_seed_table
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
    episodes = t["episodes"].astype(int)
    return line + f"; {episodes.min()}-{episodes.max()} training episodes a run."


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


def made_by(table: pd.DataFrame, short: bool = False) -> str | None:
    """Where the counted runs came from: td3lab commits, CPU, torch and gymnasium (their provenance.json), the
    wall time a run, and how many runs record none; ``short`` for a figure's footer. None without any record."""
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
    wall = pd.to_numeric(t["wall_s"], errors="coerce").dropna() / 60.0
    if len(wall):
        line += f"; wall time a run {wall.min():.0f}-{wall.max():.0f} min (median {wall.median():.0f})"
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
        r, runs = s.loc[name], t[t["configuration"] == name]
        base = s.loc[name, "baseline"] if "baseline" in s.columns else None
        verdict, counts = evaluate(study, claim, evidence(name), evidence(base),
                                   evidence(control_label(s, base, study.control)))
        n = int(r["n"])
        line = f"{head}: **{verdict}** ({counts}; n={n})"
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
        line += ". " + "; ".join(_seed_line(x) for x in runs.sort_values("seed").itertuples()) + "."
        out[claim.configuration] = line
    return out


def control_label(summary: pd.DataFrame, baseline, control: str | None) -> str | None:
    """The configuration of a study (``summary`` indexed by configuration) that is the claims' positive control: the
    configuration's own baseline where it bears the control's name, else the one configuration of that name."""
    if control is None:
        return None
    if isinstance(baseline, str) and baseline.split(SEP)[0] == control:
        return baseline
    named = [c for c in summary.index if c.split(SEP)[0] == control]
    return named[0] if len(named) == 1 else None


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_")


BUDGET = "train.total_steps"


def swept_keys(runs: Runs) -> list[tuple[str, str, int | None]]:
    """(name, key, budget) where exactly one numeric key differs among the configurations of one name and one
    step budget; the budget is None when every run has the same one. A longer baseline beside a tau sweep
    (Stage 2's 1M runs beside Stage 1's 300k) then leaves the sweep's figure in place, drawn per budget."""
    by_budget = BUDGET in runs.varying
    keys = [k for k in runs.varying if k not in schema.BUDGET_KEYS]  # a budget is never a swept dose
    out = []
    for group, g in runs.runs.groupby(["env_id", "name", *([BUDGET] if by_budget else [])]):
        name, budget = group[1], (int(group[2]) if by_budget else None)
        differ = [k for k in keys if g[k].astype(str).nunique() > 1]
        if len(differ) == 1 and pd.to_numeric(g[differ[0]], errors="coerce").notna().all() and \
                g[differ[0]].nunique() >= 2:
            out.append((name, differ[0], budget))
    return out


def env_window(runs: Runs, env_id: str, default: int = 100) -> int:
    """The moving-average window of an env's training returns: its runs' env.solve_window (100 on BipedalWalker,
    10 on Pendulum, where 75 episodes never fill 100), ``default`` where its runs disagree."""
    w = runs.runs.loc[runs.runs["env_id"] == env_id, "solve_window"].dropna().astype(int).unique()
    return int(w[0]) if len(w) == 1 else default


def seed_group(runs: Runs, rows: pd.DataFrame, curve: str, window: int, color: str, label: str,
               centre_only: bool = False) -> dict:
    """A panel group of plots.seed_panels: the runs of ``rows`` (per-run table rows) by seed, their ``curve`` and
    each one's dominant outcome."""
    t = rows.sort_values("seed") if len(rows) else rows
    return {"label": label, "color": color, "centre_only": centre_only,
            "series": run_series(runs, list(t["run_dir"]), curve, window) if len(t) else [],
            "marks": [plots.dominant_outcome(r) for _, r in t.iterrows()] if len(t) else []}


def included_runs(table: pd.DataFrame, column: str, value: str) -> pd.DataFrame:
    """The per-run table's rows counted in the statistics whose ``column`` is ``value``."""
    return table[(table[column] == value) & table["included"]] if len(table) else table


SEED_FIGURES = [  # (file stem, curve, what it shows, x label, one x axis for all panels)
    ("eval_returns", "eval_mean", "evaluation return during training (deterministic policy)", "env steps", True),
    ("training_returns", "train_return_ma_episode", "training return, {window}-episode moving average (full windows "
     "only)", "episode", False),
]
SEED_LEGEND = (f"thin: each seed; bold: their mean where every seed has a value; a band (95% bootstrap) only from "
               f"{plots.MIN_BAND_RUNS} seeds on")


def counted_runs(runs: Runs, table: pd.DataFrame) -> Runs:
    """The runs the per-run table counts in its statistics (not failed or left-out ones)."""
    return runs.where(runs.runs["run_dir"].isin(table.loc[table["included"], "run_dir"]) if len(table)
                      else runs.runs["run_dir"].isna())


def seed_figures(runs: Runs, table: pd.DataFrame, order: list[str], env_id: str, window: int,
                 summary: pd.DataFrame) -> dict[str, plt.Figure]:
    """The study's two figures as small multiples, one panel a configuration (the baseline's mean drawn in every
    panel): the evaluation return against env steps, and the training return's moving average against episodes,
    each panel's axis ending where its own runs end."""
    palette = plots.colors(order)
    base = next((c for c in order if palette[c] == plots.BASELINE_COLOR), None)
    at = summary["compared_at_step"].dropna() if "compared_at_step" in summary else pd.Series(dtype=float)
    cut = f", cut at step {int(at.iloc[0]):,}" if len(at) else ""
    if len(at):  # unfinished runs included: every run drawn to the step the table compares them at
        runs = dataclasses.replace(runs, episodes=runs.episodes[runs.episodes["global_step"] <= at.iloc[0]],
                                   evals=runs.evals[runs.evals["global_step"] <= at.iloc[0]])
    marks = bool(len(table)) and table["walks"].notna().any()
    figs = {}
    for stem, curve, what, xlabel, sharex in SEED_FIGURES:
        panels = []
        for config in order:
            mine = included_runs(table, "configuration", config)
            groups = [seed_group(runs, mine, curve, window, palette[config], config)]
            if base is not None and config != base:
                groups.insert(0, seed_group(runs, included_runs(table, "configuration", base), curve, window,
                                            palette[base], f"{base}: mean, in every panel", centre_only=True))
            xmax = float(mine["episodes"].max()) if not sharex and len(mine) else None
            panels.append({"title": config, "groups": groups, "xmax": xmax})
        ncols = 3 if len(panels) > 4 else max(1, min(len(panels), 2))
        rows = [panels[i:i + ncols] for i in range(0, len(panels), ncols)]
        figs[stem] = plots.seed_panels(rows, f"{env_id} {what.format(window=window)}{cut}\n{SEED_LEGEND}", xlabel,
                                       "return per episode", sharex=sharex, marks=marks, steps=sharex)
    return figs


def figures(runs: Runs, summary: pd.DataFrame, table: pd.DataFrame, curves: pd.DataFrame,
            profile: pd.DataFrame, window: int | None = None, last_n: int = 10,
            last_frac: float = 0.2) -> dict[str, plt.Figure]:
    """Every figure of the report, by file stem; a suffix per env when the study has several. ``window``: the
    moving average's, each env's own solve_window when None."""
    figs = {}
    several = len(runs.envs) > 1
    for env_id in runs.envs:
        before = set(figs)
        r = runs.env(env_id)
        order = r.configurations
        suffix = f"_{_slug(env_id)}" if several else ""
        c = curves[curves["env_id"] == env_id]
        s = summary[summary["env_id"] == env_id]
        bootstrapped = bool(len(table)) and bool(table.loc[table["env_id"] == env_id,
                                                           "value_bias_tail_bootstrapped"].all())
        shown = counted_runs(runs, table)
        figs.update({f"{stem}{suffix}": fig for stem, fig in seed_figures(
            shown.env(env_id) if len(shown.runs) else shown, table[table["env_id"] == env_id] if len(table)
            else table, order, env_id, window or env_window(runs, env_id), s).items()})
        if (s["n"] > 0).any():
            figs[f"final_scores{suffix}"] = plots.final_scores(s, order, env_id, last_n, last_frac)
            figs[f"performance_profile{suffix}"] = plots.performance_profile(
                profile[profile["env_id"] == env_id], order, env_id)
        figs[f"value_bias{suffix}"] = plots.value_bias(c, order, bootstrapped, env_id)
        for name, key, budget in swept_keys(r):
            at = f"_{budget}_steps" if budget is not None else ""
            configs = set(r.runs.loc[r.runs[BUDGET] == budget, "configuration"]) if budget is not None else None
            s_at = s[s["configuration"].isin(configs)] if configs is not None else s
            figs[f"dose_response_{_slug(name)}_{_slug(key)}{at}{suffix}"] = plots.dose_response(
                s_at, r.runs, key, name, env_id, budget)
        footer = made_by(table[table["env_id"] == env_id] if len(table) else table, short=True)
        if footer:
            for stem in set(figs) - before:
                plots.footer(figs[stem], footer)
    return figs


def study_claims(runs: Runs, claims=None) -> list[StudyClaims]:
    """The claims these runs are checked against: ``claims`` (a file, or a list of them) where given, else every
    shipped claims file (sweeps/claims) that lists one of the runs' studies; each is a section of the report."""
    if isinstance(claims, StudyClaims):
        return [claims]
    if isinstance(claims, list | tuple):
        return [c if isinstance(c, StudyClaims) else read_claims(c) for c in claims]
    if claims is not None:
        return [read_claims(claims)]
    return find_claims(sorted({str(s) for s in runs.runs["study"]}))


def build(path: str | Path | Runs, include_running: bool = False, n_boot: int = N_BOOT,
          window: int | None = None, last_n: int = 10, last_frac: float = 0.2,
          claims: str | Path | StudyClaims | list[StudyClaims] | None = None
          ) -> tuple[Runs, pd.DataFrame, pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """The runs, the summary and per-run tables, the curves and the performance profile of the study at ``path``
    (or of runs already loaded); the outcome fractions where a claims file (``study_claims``) gives the env's
    walk_return."""
    runs = path if isinstance(path, Runs) else load_runs(path)
    if not len(runs.evals):
        raise AnalysisError(f"no run under {path} has an evaluation yet")
    files = study_claims(runs, claims)
    summary, table = summarize(runs, include_running=include_running, n_boot=n_boot, last_n=last_n,
                               last_frac=last_frac, walk_returns=walk_returns(files))
    # The curves are of the runs the table counts (not failed ones), cut where the table compares them.
    shown = counted_runs(runs, table)
    for env_id, at in summary.dropna(subset=["compared_at_step"]).groupby("env_id")["compared_at_step"].first().items():
        for name in ("episodes", "evals"):
            df = getattr(shown, name)
            setattr(shown, name, df[(df["env_id"] != env_id) | (df["global_step"] <= at)])
    curves = pd.concat([make_curves(shown.env(e), window or env_window(runs, e)) for e in shown.envs],
                       ignore_index=True) if len(shown.runs) else make_curves(shown, window or 100)
    profile = performance_profile(table[table["included"]] if len(table) else table, n_boot)
    return runs, summary, table, curves, profile


def write_report(path: str | Path, out: str | Path | None = None, n_boot: int = N_BOOT,
                 include_running: bool = False, last_n: int = 10, last_frac: float = 0.2,
                 claims=None) -> tuple[pd.DataFrame, Path, list[str]]:
    """Load every run under ``path`` and write the report to ``out`` (default reports/<study>); the study's
    claims checked where a claims file speaks for it (``study_claims``)."""
    runs = load_runs(path)
    files = study_claims(runs, claims)
    runs, summary, table, curves, profile = build(runs, include_running, n_boot, last_n=last_n,
                                                  last_frac=last_frac, claims=files)
    summary.attrs["claims_envs"] = {c.env for c in files}  # whose measures a table shows
    studies = sorted({str(s) for s in runs.runs["study"]})
    out = Path(out) if out is not None else Path("reports") / "_".join(studies)
    out.mkdir(parents=True, exist_ok=True)
    for name, fig in figures(runs, summary, table, curves, profile, last_n=last_n, last_frac=last_frac).items():
        for ext in ("png", "pdf"):
            fig.savefig(out / f"{name}.{ext}", dpi=plots.STYLE["savefig.dpi"],
                        metadata={"CreationDate": None} if ext == "pdf" else None)
        plt.close(fig)
    summary.to_csv(out / "summary.csv", index=False)
    table.to_csv(out / "summary_runs.csv", index=False)
    pd.concat([curves, profile], ignore_index=True).to_csv(out / "curves.csv", index=False)
    md, notes = [f"# {', '.join(studies)}\n"], [f"read twice, counted once: {d}" for d in runs.duplicates]
    for env_id in runs.envs:
        s, t = summary[summary["env_id"] == env_id], table[table["env_id"] == env_id]
        lines = caption(s, t, n_boot, last_n, last_frac)
        notes += [f"{env_id}: {line}" for line in lines if line.startswith(("Failed", "Not in"))]
        ours = [c for c in files if c.env == env_id]
        md += [f"\n## {env_id}\n\n", markdown_table(s, bool(ours)), "\n", *(f"- {line}\n" for line in lines)]
        md += ["\n", per_seed_table(t, bool(ours))]
        for study in ours:
            if {c.configuration for c in study.claims} & set(s["name"]):
                answered = claim_lines(s, t, runs.evals[runs.evals["env_id"] == env_id], study, runs.swept,
                                       last_frac, runs.episodes[runs.episodes["env_id"] == env_id])
                missing = [c.configuration for c in study.claims if c.configuration not in answered]
                not_run = [f"\nNot run here: {', '.join(missing)} (claims of {study.path.name}).\n"] if missing else []
                rows = s[s["name"].isin({"baseline", *answered})]  # the claims' rows, if not the whole table
                sub = [markdown_table(rows, True), "\n"] if len(rows) < len(s) else []
                md += [f"\n### {study.title}\n\n", *sub, *(f"- {line}\n" for line in answered.values()), *not_run,
                       f"\n{rules(study)}\n"]
    md += columns_section(table, last_n, last_frac)
    (out / "summary.md").write_text("".join(md))
    return summary, out, notes


def readme_block(study: str, summary_md: str) -> str:
    """The block of a README that shows a study's table: between its two markers, the report's summary.md."""
    body = summary_md.split("\n### Columns", 1)[0].strip()
    if body.startswith("# "):  # the report's own title; the README has its own headings
        body = body.split("\n", 1)[1].strip() if "\n" in body else ""
    body = "\n".join("#" + line if line.startswith("#") else line for line in body.splitlines())  # one level down
    return f"<!-- results:{study}:start (td3lab report --readme) -->\n{body}\n<!-- results:{study}:end -->"


def update_readme(readme: Path, study: str, summary_md: str) -> bool:
    """Replace the study's block in ``readme`` (it must have the two markers); whether anything changed."""
    text = readme.read_text(encoding="utf-8")
    start, end = f"<!-- results:{study}:start", f"<!-- results:{study}:end -->"
    if start not in text or end not in text:
        raise AnalysisError(f"{readme} has no '{start} ...' / '{end}' markers for the table")
    head, rest = text.split(start, 1)
    tail = rest.split(end, 1)[1]
    new = head + readme_block(study, summary_md) + tail
    if new != text:
        readme.write_text(new, encoding="utf-8")
    return new != text


__all__ = ["SEP", "build", "figures", "markdown_table", "readme_block", "update_readme", "write_report"]
