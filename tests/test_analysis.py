"""td3lab.analysis: statistics on hand-computed numbers, loading, the report on a study trained here,
the notebook, and `td3lab enjoy`."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import REPO, TRAIN, run_cli

from td3lab.analysis import (
    AnalysisError,
    bootstrap_ci,
    episodes_to_solve,
    final_score,
    iqm,
    load_runs,
    moving_average,
    probability_of_improvement,
    summarize,
)
from td3lab.analysis.stats import steps_to_eval_solve

TD3LAB = str(Path(TRAIN).with_name("td3lab"))


# -- statistics, by hand -------------------------------------------------------------------------

def test_iqm_is_the_25_percent_trimmed_mean():
    assert iqm([1, 2, 3, 4, 5, 6, 7, 8]) == 4.5  # drop 1, 2 and 7, 8: mean(3, 4, 5, 6)
    assert iqm([10, 1, 2, 3, 100]) == 5.0  # int(0.25 * 5) = 1 from each end: mean(2, 3, 10)
    assert iqm([4.0, 6.0]) == 5.0


def test_percentile_bootstrap_interval():
    assert bootstrap_ci([3.0, 3.0, 3.0], np.mean) == (3.0, 3.0)
    # Two runs 0 and 1: a resample's mean is 0, 0.5 or 1 with probability 1/4, 1/2, 1/4,
    # so the 2.5% and 97.5% percentiles are 0 and 1.
    assert bootstrap_ci([0.0, 1.0], np.mean, n_boot=4000) == (0.0, 1.0)
    x = np.random.default_rng(1).normal(size=20)
    assert bootstrap_ci(x, seed=5) == bootstrap_ci(x, seed=5)  # seeded: a report is reproducible
    lo, hi = bootstrap_ci(x, np.mean, n_boot=4000)
    assert lo < x.mean() < hi and hi - lo == pytest.approx(2 * 1.96 * x.std(ddof=1) / np.sqrt(20), rel=0.25)


def test_probability_of_improvement_counts_ties_half():
    assert probability_of_improvement([1, 3], [2, 2]) == 0.5  # pairs: 0, 0, 1, 1
    assert probability_of_improvement([1, 2], [2]) == 0.25  # 0 and a tie (0.5), over 2 pairs
    assert probability_of_improvement([5, 6], [1, 2, 3]) == 1.0


def test_moving_average_and_episodes_to_solve():
    assert moving_average([1, 2, 3, 4], window=2).tolist() == [1.0, 1.5, 2.5, 3.5]
    # Full 2-episode windows: -, 5, 10, 5, 5 -> first reaching 10 is episode 3.
    assert episodes_to_solve([0, 10, 10, 0, 10], threshold=10, window=2) == 3
    assert episodes_to_solve([10], threshold=10, window=2) is None  # never a full window
    assert episodes_to_solve(np.full(100, 300.0), 300, 100) == 100
    assert steps_to_eval_solve([5000, 10000, 15000], [100, 301, 250], 300) == 10000
    assert steps_to_eval_solve([5000], [100], 300) is None


def test_final_score_is_the_mean_of_the_last_10_evaluations():
    assert final_score(np.arange(12.0)) == pytest.approx(np.mean(np.arange(2.0, 12.0)))
    assert final_score([1.0, 3.0]) == 2.0


# -- loading ---------------------------------------------------------------------------------------

def _fake_run(root: Path, ablation: str, seed: int, state: str, episodes: str, evals: str, tau: float) -> Path:
    d = root / "study" / ablation / f"seed_{seed}"
    d.mkdir(parents=True)
    (d / "config.yaml").write_text(f"name: {ablation}\nstudy: study\nseed: {seed}\nagent:\n  tau: {tau}\n"
                                   "env:\n  id: Pendulum-v1\n  solve_threshold: -200.0\n  solve_window: 2\n"
                                   "train:\n  total_steps: 1000\n")
    (d / "episodes.csv").write_text(episodes)
    (d / "evals.csv").write_text(evals)
    (d / "status.json").write_text(json.dumps({"state": state, "global_step": 600}))
    return d


EV_HEAD = "global_step,episode,eval_mean,eval_std,eval_min,eval_max,eval_length_mean,q_estimate,mc_return,wall_s\n"
EP_HEAD = "episode,global_step,return,length,terminated,wall_s\n"


def test_load_runs_reads_runs_in_progress_and_drops_a_torn_line(tmp_path):
    _fake_run(tmp_path, "baseline", 0, "completed", EP_HEAD + "1,200,-300.0,200,0,1.0\n2,400,-100.0,200,0,2.0\n",
              EV_HEAD + "400,2,-150.0,0,-150,-150,200,-10.0,-12.5,2.0\n", tau=0.005)
    _fake_run(tmp_path, "small_tau", 0, "running", EP_HEAD + "1,200,-900.0,200,0,1.0\n2,40",
              EV_HEAD + "200,1,-800.0,0,-800,-800,200,-1.0,-2.0,1.0\n300,1,-7", tau=0.0005)
    runs = load_runs(tmp_path)
    assert runs.ablations == ["baseline", "small_tau"]
    assert runs.varying == ["agent.tau"]
    assert list(runs.episodes.columns[:4]) == ["study", "ablation", "seed", "agent.tau"]
    small = runs.episodes[runs.episodes["ablation"] == "small_tau"]
    assert small["return"].tolist() == [-900.0]  # the torn second row is dropped
    assert len(runs.evals[runs.evals["ablation"] == "small_tau"]) == 1
    assert runs.runs.set_index("ablation")["state"].to_dict() == {"baseline": "completed", "small_tau": "running"}

    summary = summarize(runs).set_index("ablation")
    assert summary.loc["baseline", "frac_solved"] == 1.0  # (-300 - 100) / 2 = -200 reaches -200 at episode 2
    assert summary.loc["baseline", "median_episodes_to_solve"] == 2
    assert summary.loc["baseline", "value_bias"] == pytest.approx(2.5)  # -10 - (-12.5)
    assert summary.loc["small_tau", "in_progress"] == 1
    assert summary.loc["small_tau", "p_improve_vs_baseline"] == 0.0


def test_load_errors(tmp_path):
    with pytest.raises(AnalysisError, match="no td3lab runs"):
        load_runs(tmp_path)
    with pytest.raises(AnalysisError, match="does not exist"):
        load_runs(tmp_path / "missing")
    bad = _fake_run(tmp_path, "baseline", 0, "completed", EP_HEAD, EV_HEAD, 0.005)
    (bad / "episodes.csv").write_bytes(b'episode,global_step\n1,2\n"unterminated,3,4,5\n')
    with pytest.raises(AnalysisError, match="cannot read"):
        load_runs(tmp_path)


def test_analysis_does_not_import_torch_or_training():
    code = ("import sys, td3lab.analysis, td3lab.analysis.report; "
            "bad = [m for m in ('torch', 'td3lab.train', 'td3lab.td3', 'gymnasium') if m in sys.modules]; "
            "print(bad); sys.exit(1 if bad else 0)")
    assert subprocess.run([sys.executable, "-c", code], capture_output=True).returncode == 0


# -- the report, on a small study trained here -------------------------------------------------------

ABLATIONS = ["baseline", "no_target_noise", "policy_delay_3"]


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("study")
    result = run_cli(["+sweep=quick", f"ablation={','.join(ABLATIONS)}", "seed=0,1", "hydra.launcher.n_jobs=2",
                      "agent.hidden_sizes=[32,32]", "agent.start_steps=200", "agent.batch_size=32",
                      "train.total_steps=1200", "train.eval_every=300", "train.eval_episodes=2",
                      "train.log_losses_every=100"], cwd=root)
    assert result.returncode == 0, result.stderr
    return root / "runs" / "quick"


def test_report_writes_every_file_with_the_right_rows(study, tmp_path):
    out = tmp_path / "report"
    result = subprocess.run([TD3LAB, "report", str(study), "--out", str(out)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    for name in ("training_returns", "eval_returns", "final_scores", "value_bias"):
        for ext in ("png", "pdf"):
            assert (out / f"{name}.{ext}").stat().st_size > 1000
    summary = pd.read_csv(out / "summary.csv")
    assert summary["ablation"].tolist() == ABLATIONS
    assert summary["seeds"].tolist() == [2, 2, 2]
    assert {"iqm", "iqm_lo", "iqm_hi", "mean", "mean_lo", "mean_hi", "p_improve_vs_baseline", "frac_solved",
            "median_episodes_to_solve", "median_steps_to_eval_solve", "value_bias"} <= set(summary.columns)
    assert (summary["iqm_lo"] <= summary["iqm"]).all() and (summary["iqm"] <= summary["iqm_hi"]).all()
    # The IQM of two seeds is their mean; recompute it from the evals.
    evals = pd.concat(pd.read_csv(p).assign(run=str(p.parent)) for p in study.glob("baseline/*/evals.csv"))
    scores = evals.groupby("run")["eval_mean"].apply(lambda s: s.tail(10).mean())
    assert summary.loc[0, "iqm"] == pytest.approx(scores.mean())
    md = (out / "summary.md").read_text()
    assert md.count("\n| ") == 1 + len(ABLATIONS) and "| baseline | 2 |" in md
    assert "| baseline | 2 |" in result.stdout


def test_each_figure_has_one_legend_line_per_ablation(study):
    from matplotlib.colors import to_hex

    from td3lab.analysis.report import figures

    runs = load_runs(study)
    figs = figures(runs, summarize(runs))
    colours = {}
    for name, fig in figs.items():
        legend = next(ax.get_legend() for ax in fig.axes if ax.get_legend() is not None)
        assert [t.get_text() for t in legend.get_texts()] == ABLATIONS, name
        assert fig.axes[0].get_title() and fig.axes[0].get_xlabel() and fig.axes[0].get_ylabel(), name
        colours[name] = [to_hex(h.get_color()) for h in legend.legend_handles]
    assert len({tuple(c) for c in colours.values()}) == 1, colours  # the same colour per ablation everywhere
    assert colours["eval_returns"][0] == "#111111"  # the baseline darkest


def test_report_on_a_study_in_progress_and_on_nothing(study, tmp_path):
    partial = tmp_path / "partial"
    import shutil

    shutil.copytree(study, partial)
    status = partial / "policy_delay_3" / "seed_1" / "status.json"
    status.write_text(json.dumps({**json.loads(status.read_text()), "state": "running"}))
    (partial / "no_target_noise" / "seed_0" / "evals.csv").write_text(EV_HEAD)
    (partial / "no_target_noise" / "seed_1" / "evals.csv").write_text(EV_HEAD)
    result = subprocess.run([TD3LAB, "report", str(partial), "--out", str(tmp_path / "r")], capture_output=True,
                            text=True)
    assert result.returncode == 0, result.stderr
    assert "no_target_noise: no evaluation yet, left out" in result.stdout
    assert "| policy_delay_3 | 2 (1 running) |" in result.stdout
    assert pd.read_csv(tmp_path / "r" / "summary.csv")["ablation"].tolist() == ["baseline", "policy_delay_3"]

    empty = subprocess.run([TD3LAB, "report", str(tmp_path / "empty_dir_missing")], capture_output=True, text=True)
    assert empty.returncode == 2 and "does not exist" in empty.stderr and "Traceback" not in empty.stderr


def test_notebook_executes(study):
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(REPO / "analysis" / "ablation_study.ipynb", as_version=4)
    os.environ["TD3LAB_STUDY"] = str(study)
    try:
        NotebookClient(nb, timeout=300, kernel_name="python3",
                       resources={"metadata": {"path": str(REPO / "analysis")}}).execute()
    finally:
        del os.environ["TD3LAB_STUDY"]
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert "6 runs of 3 ablations" in text and "P(no_target_noise > baseline)" in text


def test_enjoy_writes_a_gif_with_one_frame_a_step(study, tmp_path):
    from PIL import Image

    gif = tmp_path / "walker.gif"
    result = subprocess.run([TD3LAB, "enjoy", str(study / "baseline" / "seed_0"), "--episodes", "2",
                             "--max-steps", "7", "--out", str(gif)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.count("length 7") == 2
    assert Image.open(gif).n_frames == 2 * (7 + 1)  # each episode's first frame, then one a step
    missing = subprocess.run([TD3LAB, "enjoy", str(study / "baseline" / "seed_0"), "--checkpoint", "actor_ep9"],
                             capture_output=True, text=True)
    assert missing.returncode == 2 and "no checkpoint actor_ep9.pt" in missing.stderr and "latest" in missing.stderr


def test_curve_band_is_a_bootstrap_interval_over_seeds():
    from td3lab.analysis.plots import mean_band

    m = np.array([[0.0, 1.0, 5.0], [2.0, 3.0, np.nan]])
    mean, lo, hi = mean_band(m)
    # Two seeds: a resample's mean is one seed, the other, or their mean; the 95% interval spans the two.
    assert mean.tolist() == [1.0, 2.0, 5.0]
    assert lo.tolist() == [0.0, 1.0, 5.0] and hi.tolist() == [2.0, 3.0, 5.0]  # one seed: no band
