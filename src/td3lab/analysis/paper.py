"""td3lab's runs beside the TD3 paper's own learning curves (Fujimoto et al. 2018; 10 seeds a task, published in
the authors' repository sfujim/TD3, ``learning_curves/``), on the paper's MuJoCo tasks.

The reference curves are data in the repository (``results/td3_paper_reference/learning_curves.csv``), loaded as
a study of their own: one run a paper seed, its evaluations every 5,000 steps. The paper trained on gym's v1
tasks, td3lab on gymnasium's v5: a task is matched by its name (HalfCheetah-v1 beside HalfCheetah-v5).

The rule a verdict follows (``VERDICT_RULE``): at each step compared, td3lab's seeds are *consistent* with the
paper where the percentile-bootstrap interval of their mean overlaps the paper's; *below* or *above* where it
lies wholly on one side (none from fewer than two seeds); beside it, how many of td3lab's seeds lie within the
range of the paper's ten. The overlap is a lenient test at 3 seeds against 10, so beside each verdict stands the
difference of the means (td3lab minus the paper) with its own interval (``DIFFERENCE_RULE``): the differences the
comparison cannot rule out, and where that interval excludes 0 under a "consistent", the table says so.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from td3lab.analysis import plots
from td3lab.analysis.blocks import check_page, update_readme
from td3lab.analysis.captions import made_by
from td3lab.analysis.figures import save_figures
from td3lab.analysis.load import SEP, AnalysisError, Runs, load_runs
from td3lab.analysis.stats import CONFIDENCE, N_BOOT, bootstrap_ci, mean_difference, summarize, two_sample_ci

STEPS = (100_000, 200_000, 300_000)
PAPER = "TD3 paper (2018 code, gym v1)"
NO_PROVENANCE = "no provenance recorded"  # runs without a provenance.json (hand-written ones)
MIN_SEEDS = 2  # one seed's "interval" is its value: no verdict from it
VERDICT_RULE = ("consistent where the 95% percentile-bootstrap interval of td3lab's mean over its seeds overlaps "
                "the paper's (over its 10 seeds); below or above where it lies wholly on one side; "
                f"no verdict ('too few seeds') below {MIN_SEEDS} seeds, where td3lab's interval is a single value")
DIFFERENCE_RULE = ("beside each verdict, the difference of the means (td3lab minus the paper) and its 95% "
                   "two-sample percentile-bootstrap interval (td3lab's seeds and the paper's each resampled on their "
                   "own): the differences the comparison cannot rule out. An interval that holds 0 leaves the means "
                   "possibly equal, its ends how far apart they may still be; one that excludes 0 says td3lab's "
                   "mean differs from the paper's even where the two intervals overlap and the verdict reads "
                   "consistent (marked 'excludes 0'), an overlap that 3 seeds against 10 pass easily; "
                   f"none below {MIN_SEEDS} seeds")


def task(env_id: str) -> str:
    """A task's name without its version: HalfCheetah-v1 and HalfCheetah-v5 are one task."""
    return str(env_id).split("-v")[0]


def load_reference(csv: str | Path) -> Runs:
    """The paper's curves (columns env, seed, step, eval_return) as a study: one run a task and seed."""
    try:
        df = pd.read_csv(csv)
    except (OSError, pd.errors.ParserError) as e:
        raise AnalysisError(f"cannot read the reference curves {csv}: {e}") from None
    missing = {"env", "seed", "step", "eval_return"} - set(df.columns)
    if missing:
        raise AnalysisError(f"{csv}: no column {sorted(missing)[0]} (columns: env, seed, step, eval_return)")
    df = df.assign(run_dir=[f"{PAPER}/{e}/seed_{s}" for e, s in zip(df["env"], df["seed"], strict=True)])
    runs = df.groupby("run_dir", sort=False).agg(env_id=("env", "first"), seed=("seed", "first"),
                                                 global_step=("step", "max")).reset_index()
    runs = runs.assign(configuration=PAPER, name=PAPER, state="completed", total_steps=runs["global_step"])
    evals = df.rename(columns={"env": "env_id", "step": "global_step", "eval_return": "eval_mean"}).assign(
        configuration=PAPER)
    empty = pd.DataFrame(columns=["run_dir", "env_id", "configuration", "seed"])
    return Runs(runs=runs, episodes=empty, evals=evals, losses=empty, varying=[], order=[PAPER])


def by_loop(mine: Runs) -> Runs:
    """``mine`` with each configuration named by its name and its training loop where the study holds runs of more
    than one (``protocol=td3_paper``: per-episode blocks with the warm-up's updates; ``protocol=seed_study``: without;
    ``protocol=per_step``), one label across tasks, in place of the keys that differ within a task (the loops' start
    steps differ by task): a loop keeps its colour and its name in every panel and row."""
    if "train.update_every" not in mine.runs:
        return mine
    warmup = (mine.runs["train.warmup_updates"] if "train.warmup_updates" in mine.runs
              else pd.Series(False, index=mine.runs.index)).map(lambda v: str(v).lower() == "true")
    loop = [("per_step" if every == "step" else "td3_paper" if w else "seed_study")
            for every, w in zip(mine.runs["train.update_every"], warmup, strict=True)]
    labels = pd.Series([f"{n}{SEP}protocol={lp}" for n, lp in zip(mine.runs["name"], loop, strict=True)],
                       index=mine.runs.index)
    by_dir = dict(zip(mine.runs["run_dir"], labels, strict=True))
    old = dict(zip(mine.runs["configuration"], labels, strict=True))

    def relabel(df: pd.DataFrame) -> pd.DataFrame:  # load_runs's logs hold run_dir even when empty
        return df.assign(configuration=df["run_dir"].map(by_dir))

    order = list(dict.fromkeys(old[c] for c in mine.order if c in old))
    return replace(mine, runs=mine.runs.assign(configuration=labels), episodes=relabel(mine.episodes),
                   evals=relabel(mine.evals), losses=relabel(mine.losses), order=order)


def values_at(evals: pd.DataFrame, step: int) -> pd.Series:
    """Each run's evaluation mean at ``step`` (runs that did not evaluate there: absent)."""
    at = evals[evals["global_step"] == step]
    return at.groupby("run_dir")["eval_mean"].first()


def _side(mine: tuple[float, float], theirs: tuple[float, float]) -> str:
    if mine[1] < theirs[0]:
        return "below"
    if mine[0] > theirs[1]:
        return "above"
    return "consistent"


def comparison(mine: Runs, paper: Runs, steps=STEPS, n_boot: int = N_BOOT) -> pd.DataFrame:
    """One row a task, configuration of ``mine`` and step: td3lab's mean and interval over its completed seeds
    beside the paper's mean, interval, standard deviation and range, the verdict (VERDICT_RULE) and the difference
    of the means with its interval (DIFFERENCE_RULE; NaN below MIN_SEEDS)."""
    rows = []
    done = mine.runs[mine.runs["state"] == "completed"]
    for env_id in mine.envs:
        theirs = paper.runs[paper.runs["env_id"].map(task) == task(env_id)]
        if not len(theirs):
            continue
        their_evals = paper.evals[paper.evals["run_dir"].isin(theirs["run_dir"])]
        for config in mine.configurations:
            runs = done[(done["env_id"] == env_id) & (done["configuration"] == config)]
            evals = mine.evals[mine.evals["run_dir"].isin(runs["run_dir"])]
            for step in steps:
                x, y = values_at(evals, step).to_numpy(float), values_at(their_evals, step).to_numpy(float)
                if not len(x) or not len(y):
                    continue
                ci, their_ci = bootstrap_ci(x, np.mean, n_boot), bootstrap_ci(y, np.mean, n_boot)
                enough = len(x) >= MIN_SEEDS
                diff, diff_ci = ((mean_difference(x, y), two_sample_ci(x, y, mean_difference, n_boot)) if enough
                                 else (np.nan, (np.nan, np.nan)))
                rows.append({
                    "env_id": env_id, "configuration": config, "step": step, "n": len(x), "mean": x.mean(),
                    "lo": ci[0], "hi": ci[1], "min": x.min(), "max": x.max(),
                    "paper_env": theirs["env_id"].iloc[0], "paper_n": len(y), "paper_mean": y.mean(),
                    "paper_std": y.std(ddof=0), "paper_lo": their_ci[0], "paper_hi": their_ci[1],
                    "paper_min": y.min(), "paper_max": y.max(),
                    "in_range": int(((x >= y.min()) & (x <= y.max())).sum()),
                    "verdict": _side(ci, their_ci) if enough else "too few seeds",
                    "diff": diff, "diff_lo": diff_ci[0], "diff_hi": diff_ci[1],
                })
    return pd.DataFrame(rows)


def _verdict_cell(r) -> str:
    """The verdict, then the difference of the means and its interval, flagged where the interval excludes 0 but
    the verdict reads consistent (DIFFERENCE_RULE)."""
    if pd.isna(r.diff):
        return f"**{r.verdict}**"
    flag = " (excludes 0)" if r.verdict == "consistent" and (r.diff_hi < 0 or r.diff_lo > 0) else ""
    return f"**{r.verdict}**; difference {r.diff:.0f} [{r.diff_lo:.0f}, {r.diff_hi:.0f}]{flag}"


def markdown(table: pd.DataFrame) -> str:
    head = ["task", "configuration", "step", "td3lab: mean [95% CI] (n)", "td3lab: range",
            "paper: mean [95% CI] (n)", "paper: std", "paper: range", "td3lab seeds in the paper's range",
            "verdict; difference of means, td3lab - paper [95% CI]"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in table.itertuples():
        lines.append("| " + " | ".join([
            f"{task(r.env_id)} ({r.env_id} / {r.paper_env})", r.configuration, f"{r.step / 1e3:g}k",
            f"{r.mean:.0f} [{r.lo:.0f}, {r.hi:.0f}] ({r.n})", f"{r.min:.0f} to {r.max:.0f}",
            f"{r.paper_mean:.0f} [{r.paper_lo:.0f}, {r.paper_hi:.0f}] ({r.paper_n})", f"{r.paper_std:.0f}",
            f"{r.paper_min:.0f} to {r.paper_max:.0f}", f"{r.in_range} of {r.n}", _verdict_cell(r)]) + " |")
    return "\n".join(lines) + "\n"


def figure(mine: Runs, paper: Runs, table: pd.DataFrame) -> plt.Figure:  # pragma: no mutate block (its look only)
    """One panel a task: the paper's ten seeds as their mean and range (grey), td3lab's seeds as thin lines and
    their mean bold, one colour a configuration, to the last step td3lab's runs reached."""
    envs = [e for e in mine.envs if e in set(table["env_id"])]
    palette = plots.colors(mine.configurations)
    with plt.rc_context(plots.STYLE):
        fig, axes = plt.subplots(1, len(envs), figsize=(4.6 * len(envs), 3.6), squeeze=False,
                                 constrained_layout=True)
        for ax, env_id in zip(axes[0], envs, strict=True):
            ev = mine.evals[mine.evals["env_id"] == env_id]
            end = float(ev["global_step"].max())
            ref = paper.evals[(paper.evals["env_id"].map(task) == task(env_id)) & (paper.evals["global_step"] <= end)]
            grid = ref.pivot_table(index="global_step", columns="run_dir", values="eval_mean")
            ax.fill_between(grid.index, grid.min(axis=1), grid.max(axis=1), color="#cccccc", lw=0,
                            label=f"{PAPER}: range of {grid.shape[1]} seeds")
            ax.plot(grid.index, grid.mean(axis=1), color="#666666", lw=1.6, ls="--", label=f"{PAPER}: mean")
            for config in mine.configurations:
                runs = mine.runs[(mine.runs["env_id"] == env_id) & (mine.runs["configuration"] == config)]
                mine_grid = ev[ev["run_dir"].isin(runs["run_dir"])].pivot_table(
                    index="global_step", columns="run_dir", values="eval_mean")
                if not mine_grid.shape[1]:
                    continue
                for col in mine_grid:
                    ax.plot(mine_grid.index, mine_grid[col], color=palette[config], lw=0.7, alpha=0.6)
                full = mine_grid.dropna()
                ax.plot(full.index, full.mean(axis=1), color=palette[config], lw=2.0,
                        label=f"td3lab {config} (n={mine_grid.shape[1]})")
            paper_env = ref["env_id"].iloc[0] if len(ref) else "none"
            ax.set(title=plots.fit_title(f"{task(env_id)}\ntd3lab on {env_id}, the paper on {paper_env}",
                                         fig.get_figwidth() / len(envs), fontsize=10),
                   xlabel="env steps", ylabel="evaluation return (10 episodes)")
            ax.legend(fontsize=7, loc="upper left")
        fig.suptitle(plots.fit_title("td3lab's seeds over the TD3 paper's learning curves (thin: each td3lab seed; "
                                     "bold: their mean where every seed has a value; no interval drawn)",
                                     fig.get_figwidth(), fontsize=9), fontsize=9)
    return fig


def write_comparison(path: str | Path, reference: str | Path, out: str | Path,
                     readme: str | Path | None = None, n_boot: int = N_BOOT, figures: bool = True) -> tuple[Path, str]:
    """The comparison's table (paper.md, paper.csv) and figure (paper_curves.png, .pdf) in ``out``, from td3lab's
    runs under ``path`` (a study: its loops are configurations, told apart by their keys) and the reference
    curves; the table also into ``readme``'s results:td3_paper_curves block. Everything is computed before
    anything is written. ``figures=False``: the table and the block only, the same bytes."""
    if readme is not None:
        check_page(Path(readme), "td3_paper_curves")
    paper = load_reference(reference)
    mine = by_loop(load_runs(path))
    table = comparison(mine, paper, n_boot=n_boot)
    if not len(table):
        raise AnalysisError(f"no completed td3lab run under {path} of a task the reference "
                            f"curves hold ({', '.join(sorted(set(paper.runs['env_id'])))}) at "
                            f"{', '.join(f'{s:,}' for s in STEPS)} steps")
    _, per_run = summarize(mine.where(mine.runs["env_id"].isin(table["env_id"])), n_boot=50)
    counted = per_run.assign(included=per_run["state"] == "completed")
    origin = made_by(counted) or NO_PROVENANCE
    md = "".join(["# td3lab beside the TD3 paper's learning curves\n\n", markdown(table), "\n",
                  f"- Verdict rule: {VERDICT_RULE}. Intervals: {CONFIDENCE:.0%} percentile bootstrap over seeds "
                  f"({n_boot} resamples); at n = 3 td3lab's is about [min, max].\n",
                  f"- Difference: {DIFFERENCE_RULE}.\n",
                  "- The paper: its authors' published curves (sfujim/TD3, learning_curves/), gym v1 tasks, 10 "
                  "seeds, each an evaluation of 10 deterministic episodes every 5,000 steps; "
                  "results/td3_paper_reference/.\n",
                  f"- td3lab: {origin}\n"])
    figs = {}
    if figures:
        figs["paper_curves"] = figure(mine, paper, table)
        plots.footer(figs["paper_curves"], made_by(counted, short=True) or NO_PROVENANCE)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    save_figures(figs, out)
    table.to_csv(out / "paper.csv", index=False)
    (out / "paper.md").write_text(md)
    if readme is not None:
        update_readme(Path(readme), "td3_paper_curves", md, "td3lab paper --readme")
    return out, md

