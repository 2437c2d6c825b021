"""td3lab.analysis: statistics on hand-computed numbers; small studies written by hand (two envs, an override
under one name, a key sweep, failed and interrupted runs, misaligned evaluations, a 75-episode run, a
4-evaluation run) checked number by number in summary.csv, summary_runs.csv and curves.csv; the report on a study
trained here; the notebook; `td3lab enjoy`."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import REPO, TRAIN, fake_run, run_cli

from td3lab.analysis import (
    AnalysisError,
    aggregate,
    bootstrap_ci,
    dips,
    episodes_to_solve,
    final_score,
    iqm,
    load_runs,
    mean_over_training,
    moving_average,
    probability_of_improvement,
    summarize,
    two_sample_ci,
)
from td3lab.analysis.figures import figures
from td3lab.analysis.plots import footer
from td3lab.analysis.report import build, write_report
from td3lab.analysis.stats import iqm_difference, steps_to_eval_solve

SEED_CLAIMS = REPO / "sweeps" / "claims" / "seed_study.yaml"

TD3LAB = str(Path(TRAIN).with_name("td3lab"))


# -- statistics, by hand -------------------------------------------------------------------------

def test_iqm_is_the_25_percent_trimmed_mean():
    assert iqm([1, 2, 3, 4]) == 2.5  # int(0.25 * 4) = 1 cut each end: mean(2, 3)
    assert iqm([0, 10, 10, 10, 10, 100, 1000, 5]) == 10.0  # sorted 0 5 [10 10 10 10] 100 1000


def test_percentile_bootstrap_interval_1d_and_2d():
    lo, hi = bootstrap_ci([5.0, 5.0, 5.0], np.mean)
    assert lo == hi == 5.0
    lo, hi = bootstrap_ci([0.0, 10.0], np.mean, n_boot=4000)
    assert lo == 0.0 and hi == 10.0  # a 2-run resample is one run, the other, or their mean
    m = np.array([[0.0, 1.0, 5.0], [2.0, 3.0, np.nan]])
    lo, hi = bootstrap_ci(m, np.nanmean, n_boot=4000)
    assert lo.tolist() == [0.0, 1.0, 5.0] and hi.tolist() == [2.0, 3.0, 5.0]


def test_probability_of_improvement_and_two_sample_intervals():
    assert probability_of_improvement([3.0, 1.0], [1.0, 0.0]) == 0.875  # (1 + 1 + 0.5 + 1) / 4
    assert two_sample_ci([5.0, 6.0], [1.0, 2.0], probability_of_improvement) == (1.0, 1.0)
    assert two_sample_ci([5.0, 5.0], [1.0, 1.0], iqm_difference) == (4.0, 4.0)
    lo, hi = two_sample_ci([0.0, 10.0], [0.0, 0.0], iqm_difference, n_boot=4000)
    assert lo == 0.0 and hi == 10.0


def test_moving_average_is_over_full_windows_only():
    ma = moving_average([1.0, 2.0, 3.0], window=2)
    assert np.isnan(ma[0]) and ma[1:].tolist() == [1.5, 2.5]
    assert np.isnan(moving_average(np.ones(75), 100)).all()  # 75 episodes: no full window
    assert episodes_to_solve([0, 10, 10, 0, 10], threshold=10, window=2) == 3
    assert episodes_to_solve([10], threshold=10, window=2) is None
    assert steps_to_eval_solve([5000, 10000, 15000], [100, 301, 250], 300) == 10000


def test_final_score_never_reaches_back_past_the_last_20_percent():
    steps = np.arange(5000, 20001, 5000)  # 4 evaluations of a 20k-step run
    assert final_score([10, 20, 30, 40], steps, 20000) == 40.0  # only 20k is >= 16k
    steps = np.arange(1000, 100001, 1000)  # 100 evaluations: the last 10 are all in the last 20%
    assert final_score(np.arange(100.0), steps, 100000) == pytest.approx(np.mean(np.arange(90.0, 100.0)))
    assert final_score([1.0, 3.0]) == 2.0  # without steps: the last 10


def test_dips_and_the_normalised_area():
    # After the first evaluation above 0 (10): best so far 10, 200, 200, 200, 250, 250; more than 100 below it:
    # 50 (< 100), 90 (< 100), 120 (< 150).
    assert dips([-50, 10, 200, 50, 90, 250, 120], margin=100) == 3
    assert dips([-50, -20], margin=100) == 0
    assert mean_over_training([0, 10, 20], [0, 10, 0]) == 5.0  # area 100 over 20 steps


def test_aggregate_interpolates_within_each_run_and_needs_two_runs():
    # Seed 0 = 100 at 300..1200, seed 1 = 0 at 250..1200: on the union grid every point from 300 on has both.
    s0 = (np.array([300, 600, 900, 1200]), np.full(4, 100.0))
    s1 = (np.array([250, 500, 750, 1000, 1200]), np.zeros(5))
    a = aggregate([s0, s1]).set_index("x")
    assert a.index.tolist() == [250, 300, 500, 600, 750, 900, 1000, 1200]
    assert a.loc[250, "n"] == 1 and np.isnan(a.loc[250, "centre"])  # one seed: no centre, no band
    assert (a.loc[300:, "n"] == 2).all() and (a.loc[300:, "centre"] == 50.0).all()
    assert (a.loc[300:, "lo"] == 0.0).all() and (a.loc[300:, "hi"] == 100.0).all()
    one = aggregate([s0])
    assert one["centre"].tolist() == [100.0] * 4 and one["n"].tolist() == [1] * 4 and one["lo"].isna().all()


# -- small studies written by hand ------------------------------------------------------------------

def _report(root: Path, tmp_path: Path, **kw) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame, Path]:
    out = tmp_path / "report"
    write_report(root, out, n_boot=500, **kw)
    return (pd.read_csv(out / "summary.csv"), pd.read_csv(out / "summary_runs.csv"), pd.read_csv(out / "curves.csv"),
            out)


def test_a_run_made_before_a_switch_existed_pools_with_its_default_and_never_with_the_switch_on(tmp_path):
    """Stage 1's run dirs predate train.update_every: read beside the seed study's loop (update_every=episode) in
    one tree, they are per-step runs, labelled apart, and pool with a per-step run that names the key."""
    from td3lab.analysis.load import load_runs

    root = tmp_path / "s"
    fake_run(root / "stage1", "baseline", 0, evals=[(1200, 10.0)])  # its config has no train.update_every
    for seed, schedule in ((1, "step"), (0, "episode"), (1, "episode")):
        d = fake_run(root / f"new_{schedule}", "baseline", seed, evals=[(1200, 20.0 + seed)])
        d.joinpath("config.yaml").write_text(d.joinpath("config.yaml").read_text() + f"  update_every: {schedule}\n")
    runs = load_runs(root).runs.set_index("run_dir")["configuration"].to_dict()
    by_dir = {str(Path(k).relative_to(root)): v for k, v in runs.items()}
    assert by_dir == {"stage1/baseline/seed_0": "baseline · train.update_every=step",
                      "new_step/baseline/seed_1": "baseline · train.update_every=step",
                      "new_episode/baseline/seed_0": "baseline · train.update_every=episode",
                      "new_episode/baseline/seed_1": "baseline · train.update_every=episode"}
    # Without the per-step run naming the key, the older run is still told apart (it once pooled, as 'baseline').
    import shutil

    shutil.rmtree(root / "new_step")
    labels = load_runs(root).runs.groupby("configuration")["seed"].apply(sorted).to_dict()
    assert labels == {"baseline · train.update_every=step": [0], "baseline · train.update_every=episode": [0, 1]}


def test_two_envs_are_never_pooled(tmp_path):
    root = tmp_path / "s"
    fake_run(root, "baseline", 0, evals=[(1200, 62.5)])
    fake_run(root, "baseline", 1, evals=[(1200, 61.7)])
    fake_run(root / "w", "baseline", 0, evals=[(1200, -100.0)], env="BipedalWalker-v3")
    summary, runs, curves, out = _report(root, tmp_path)
    s = summary.set_index("env_id")
    assert s.loc["Pendulum-v1", "n"] == 2 and s.loc["Pendulum-v1", "iqm"] == pytest.approx(62.1)
    assert s.loc["BipedalWalker-v3", "n"] == 1 and s.loc["BipedalWalker-v3", "iqm"] == -100.0
    assert set(summary["configuration"]) == {"baseline"}  # the same label, in two sections
    md = (out / "summary.md").read_text()
    assert "## Pendulum-v1" in md and "## BipedalWalker-v3" in md
    assert (out / "eval_returns_Pendulum-v1.png").exists() and (out / "eval_returns_BipedalWalker-v3.png").exists()
    assert set(curves["env_id"]) == {"Pendulum-v1", "BipedalWalker-v3"}


def test_an_override_and_a_key_sweep_are_configurations(tmp_path):
    root = tmp_path / "s"
    for seed in (0, 1):
        fake_run(root, "small_tau", seed, evals=[(1200, 10.0 + seed)], tau=0.0005)
    for tau, score in ((0.005, 60.0), (0.002, 40.0), (0.001, 20.0)):
        fake_run(root, "baseline", 0, evals=[(1200, score)], tau=tau, sub=f"agent.tau={tau}")
    runs = load_runs(root)
    assert runs.varying == ["agent.tau"]  # seed, threads, checkpoint_every never make a configuration
    assert runs.configurations == ["baseline · agent.tau=0.001", "baseline · agent.tau=0.002",
                                   "baseline · agent.tau=0.005", "small_tau"]
    summary, _, _, out = _report(root, tmp_path)
    s = summary.set_index("configuration")
    assert s.loc["small_tau", "n"] == 2 and s.loc["small_tau", "iqm"] == 10.5  # small_tau keeps its plain label
    assert s.loc["baseline · agent.tau=0.002", "iqm"] == 40.0
    assert (out / "dose_response_baseline_agent.tau.png").exists()
    # No configuration is named exactly "baseline": the first baseline-named one is the reference.
    assert np.isnan(s.loc["baseline · agent.tau=0.001", "p_improve_vs_baseline"])
    assert s.loc["small_tau", "iqm_diff_vs_baseline"] == pytest.approx(10.5 - 20.0)


def test_a_key_sweep_keeps_its_dose_response_beside_a_longer_baseline(tmp_path):
    """A tau sweep at 1,200 steps and a baseline run to 2,400: two keys differ among the baselines (tau and the
    budget), yet the sweep's figure is drawn, for its own budget, from its three configurations alone."""
    root = tmp_path / "s"
    for tau, score in ((0.005, 60.0), (0.002, 40.0), (0.001, 20.0)):
        fake_run(root, "baseline", 0, evals=[(1200, score)], tau=tau, sub=f"agent.tau={tau}")
    fake_run(root, "baseline", 1, evals=[(2400, 90.0)], total=2400, sub="long")
    from td3lab.analysis.figures import swept_keys

    assert swept_keys(load_runs(root)) == [("baseline", "agent.tau", 1200)]
    _, _, _, out = _report(root, tmp_path)
    assert (out / "dose_response_baseline_agent.tau_1200_steps.png").exists()
    assert not list(out.glob("dose_response_*2400*"))


def test_the_moving_average_runs_over_the_envs_own_window(tmp_path):
    """Pendulum's solve_window is 10: the quick study's 75 episodes fill it from episode 10 on, and the figure says
    10-episode; the returns are -99, -98, ..., so the average at episode 10 is the mean of -99..-90."""
    root = tmp_path / "s"
    for seed in (0, 1):
        fake_run(root, "baseline", seed, evals=[(20000, 40.0)], total=20000, episodes=75, window=10)
    runs, summary, table, curves, profile = build(root, n_boot=50)
    ma = curves[curves["curve"] == "train_return_ma_episode"].set_index("x")["centre"].dropna()
    assert ma.index.min() == 10 and ma.loc[10] == pytest.approx(-94.5) and ma.index.max() == 75
    fig = figures(runs, summary, table, curves, profile)["training_returns"]
    assert "10-episode moving average" in fig._suptitle.get_text()


def test_failed_and_interrupted_runs_stay_out_of_the_statistics(tmp_path):
    root = tmp_path / "s"
    fake_run(root, "baseline", 0, evals=[(600, 50.0), (1200, 100.0)])
    fake_run(root, "small_tau", 0, evals=[(600, 50.0), (1200, 75.0)])
    fake_run(root, "small_tau", 1, evals=[(600, -450.0)], state="failed", error="TrainingDiverged: nan")
    fake_run(root, "small_tau", 2, evals=[(600, 0.0)], state="interrupted")
    summary, runs, _, out = _report(root, tmp_path)
    s = summary.set_index("configuration")
    assert s.loc["small_tau", "n"] == 1 and s.loc["small_tau", "iqm"] == 75.0  # the completed seed alone
    assert s.loc["small_tau", "failed"] == 1 and s.loc["small_tau", "not_included"] == 1
    r = runs.set_index(["configuration", "seed"])
    assert r.loc[("small_tau", 1), "state"] == "failed" and r.loc[("small_tau", 1), "error"] == "TrainingDiverged: nan"
    assert not r.loc[("small_tau", 1), "included"] and np.isnan(r.loc[("small_tau", 1), "final_score"])
    md = (out / "summary.md").read_text()
    assert "| small_tau | 1 (+1 failed, 1 unfinished) |" in md
    assert "Failed, left out: small_tau seed 1 at step 600: TrainingDiverged: nan" in md

    # With unfinished runs included, every run is compared at the largest step all reached: 600.
    summary, runs, _, out = _report(root, tmp_path / "with", include_running=True)
    s = summary.set_index("configuration")
    assert s.loc["small_tau", "n"] == 2 and s.loc["small_tau", "compared_at_step"] == 600
    assert s.loc["small_tau", "iqm"] == 25.0 and s.loc["baseline", "iqm"] == 50.0  # mean(50, 0); 50 at 600
    assert "cut at step 600" in (out / "summary.md").read_text()


def test_a_running_run_whose_status_went_silent_is_stopped(tmp_path):
    root = tmp_path / "s"
    d = fake_run(root, "baseline", 0, evals=[(600, 1.0)], state="running")
    status = json.loads((d / "status.json").read_text())
    status["updated_at"] = (datetime.now(UTC) - timedelta(hours=1)).isoformat()
    (d / "status.json").write_text(json.dumps(status))
    fake_run(root, "baseline", 1, evals=[(600, 1.0)], state="running")
    gone = fake_run(root, "baseline", 2, evals=[(600, 1.0)], state="running")  # fresh status, but its process ended
    proc = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    (gone / ".lock").write_text(json.dumps({"pid": int(proc.stdout), "host": socket.gethostname(),
                                            "started_at": "then"}))
    alive = fake_run(root, "baseline", 3, evals=[(600, 1.0)], state="running")
    (alive / ".lock").write_text(json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "started_at": "now"}))
    states = load_runs(root).runs.set_index("seed")["state"].to_dict()
    assert states == {0: "stopped", 1: "running", 2: "stopped", 3: "running"}


def test_misaligned_evaluation_steps_are_aligned_on_a_common_grid(tmp_path):
    root = tmp_path / "s"
    fake_run(root, "baseline", 0, evals=[(300, 100.0), (600, 100.0), (900, 100.0), (1200, 100.0)])
    fake_run(root, "baseline", 1, evals=[(250, 0.0), (500, 0.0), (750, 0.0), (1000, 0.0), (1200, 0.0)])
    summary, runs, curves, _ = _report(root, tmp_path)
    ev = curves[curves["curve"] == "eval_mean"].set_index("x")
    assert ev.loc[250, "n"] == 1 and np.isnan(ev.loc[250, "centre"])
    assert (ev.loc[300:, "centre"] == 50.0).all() and (ev.loc[300:, "n"] == 2).all()
    assert (ev.loc[300:, "lo"] == 0.0).all() and (ev.loc[300:, "hi"] == 100.0).all()
    # value_bias = q_estimate - (mc_return + mc_return_tail) = (m + 5) - (m + 1) = 4 everywhere.
    assert (curves.loc[curves["curve"] == "value_bias", "centre"].dropna() == 4.0).all()
    # Final scores: the evaluations at >= 960 of 1200: seed 0 [100], seed 1 [0 at 1000, 0 at 1200].
    r = runs.set_index("seed")
    assert r.loc[0, "final_score"] == 100.0 and r.loc[0, "final_evals"] == 1
    assert r.loc[1, "final_score"] == 0.0 and r.loc[1, "final_evals"] == 2 and r.loc[1, "final_from_step"] == 1000
    assert summary.loc[0, "iqm"] == 50.0 and bool(r.loc[0, "value_bias_tail_bootstrapped"])


def test_a_75_episode_run_has_no_moving_average_and_a_4_evaluation_run_scores_its_last(tmp_path):
    root = tmp_path / "s"
    for seed in (0, 1):
        fake_run(root, "baseline", seed, evals=[(5000, 10.0), (10000, 20.0), (15000, 30.0), (20000, 40.0 + seed)],
                 total=20000, episodes=75, window=100)
    summary, runs, curves, out = _report(root, tmp_path)
    assert not len(curves[curves["curve"].str.startswith("train_return_ma")])  # no full 100-episode window
    raw = curves[curves["curve"] == "train_return_episode"]
    assert len(raw) == 75 and raw["centre"].iloc[0] == -99.0
    assert runs["final_evals"].tolist() == [1, 1] and runs["final_score"].tolist() == [40.0, 41.0]
    assert "1 evaluations a run, from step 20,000 to 20,000" in (out / "summary.md").read_text()
    r = runs.set_index("seed")
    assert r.loc[0, "steps_to_eval_0"] == 5000 and np.isnan(r.loc[0, "steps_to_eval_solve"])
    assert r.loc[0, "mean_over_training"] == pytest.approx(25.0)  # a straight line 10 -> 40


def test_sample_efficiency_is_k_of_n_and_the_median_among_those(tmp_path):
    root = tmp_path / "s"
    walker = "BipedalWalker-v3"  # with the seed study's claims, on its env: its measures (eval >= 0, dips) shown
    fake_run(root, "baseline", 0, evals=[(400, -5.0), (800, 60.0), (1200, 70.0)], env=walker)  # >= 0, >= 50 at 800
    fake_run(root, "baseline", 1, evals=[(400, 5.0), (800, 20.0), (1200, 55.0)], env=walker)  # at 400, at 1200
    fake_run(root, "baseline", 2, evals=[(400, -5.0), (800, -4.0), (1200, -3.0)], env=walker)  # never
    summary, _, _, out = _report(root, tmp_path, claims=SEED_CLAIMS)
    s = summary.iloc[0]
    assert s["reached_eval_0"] == 2 and s["median_steps_to_eval_0"] == 600.0
    assert s["reached_eval_solve"] == 2 and s["median_steps_to_eval_solve"] == 1000.0
    md = (out / "summary.md").read_text()
    assert "| baseline | 3 |" in md and "2 of 3, median 600" in md
    assert "| eval >= 0 |" in md and "The study's claims" in md


def test_another_envs_table_leaves_out_the_seed_studys_measures_and_claims(tmp_path):
    """On Pendulum every return is below 0: 'eval >= 0', dips of 100 and the BipedalWalker claims say nothing."""
    root = tmp_path / "s"
    for seed in (0, 1):
        fake_run(root, "baseline", seed, evals=[(400, -900.0), (1200, -150.0 - seed)])
    _, _, _, out = _report(root, tmp_path)
    body = (out / "summary.md").read_text().split("### Columns")[0]
    assert "| baseline | 2 |" in body and "eval >= solved" in body
    assert "eval >= 0" not in body and "dips" not in body and "The study's claims" not in body


def test_load_errors(tmp_path):
    with pytest.raises(AnalysisError, match="no td3lab runs"):
        load_runs(tmp_path)
    with pytest.raises(AnalysisError, match="does not exist"):
        load_runs(tmp_path / "missing")
    bad = fake_run(tmp_path, "baseline", 0, evals=[(1, 1.0)])
    (bad / "episodes.csv").write_bytes(b'episode,global_step\n1,2\n"unterminated,3,4,5\n')
    with pytest.raises(AnalysisError, match="cannot read"):
        load_runs(tmp_path)


def test_a_torn_last_line_is_dropped(tmp_path):
    d = fake_run(tmp_path, "baseline", 0, evals=[(600, 1.0)], state="running")
    with open(d / "evals.csv", "a") as f:
        f.write("1200,2,-7")
    assert load_runs(tmp_path).evals["eval_mean"].tolist() == [1.0]


def test_analysis_does_not_import_torch_or_training_nor_touch_matplotlib_state():
    code = ("import matplotlib; before = (matplotlib.get_backend(), dict(matplotlib.rcParams)); "
            "import sys, td3lab.analysis, td3lab.analysis.report; "
            "bad = [m for m in ('torch', 'td3lab.train', 'td3lab.td3', 'gymnasium') if m in sys.modules]; "
            "after = (matplotlib.get_backend(), dict(matplotlib.rcParams)); "
            "print(bad, before == after); sys.exit(1 if bad or before != after else 0)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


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


def _one(study: Path, name: str, seed: int) -> Path:
    (d,) = study.glob(f"{name}/*/seed_{seed}")
    return d


def test_report_writes_every_file_with_the_right_rows(study, tmp_path):
    out = tmp_path / "report"
    result = subprocess.run([TD3LAB, "report", str(study), "--out", str(out)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    for name in ("training_returns", "eval_returns", "final_scores", "value_bias", "performance_profile"):
        for ext in ("png", "pdf"):
            assert (out / f"{name}.{ext}").stat().st_size > 1000
    summary = pd.read_csv(out / "summary.csv")
    assert summary["configuration"].tolist() == ABLATIONS  # the sweep's own order, baseline first
    assert summary["n"].tolist() == [2, 2, 2]
    assert (summary["iqm_lo"] <= summary["iqm"]).all() and (summary["iqm"] <= summary["iqm_hi"]).all()
    # The final score by hand: the evaluations at >= 960 of 1200 (1200 alone), the IQM of two seeds their mean.
    scores = [pd.read_csv(_one(study, "baseline", s) / "evals.csv").set_index("global_step").loc[1200, "eval_mean"]
              for s in (0, 1)]
    assert summary.loc[0, "iqm"] == pytest.approx(np.mean(scores))
    runs = pd.read_csv(out / "summary_runs.csv")
    assert len(runs) == 6 and runs["final_evals"].eq(1).all() and runs["included"].all()
    curves = pd.read_csv(out / "curves.csv")
    assert set(curves["curve"]) >= {"eval_mean", "value_bias", "train_return_episode", "performance_profile"}
    ev = curves[(curves["curve"] == "eval_mean") & (curves["configuration"] == "baseline")]
    assert ev["x"].tolist() == [300, 600, 900, 1200] and ev["n"].eq(2).all()
    md = (out / "summary.md").read_text()
    assert "| baseline | 2 |" in md and "### Columns" in md and "Bonferroni" in md
    assert "| baseline | 2 |" in result.stdout


def test_each_figure_uses_one_colour_a_configuration(study):
    from matplotlib.colors import to_hex


    figs = figures(*build(study, n_boot=200))
    colours = {}
    for name, fig in figs.items():
        if name == "final_scores":  # no legend: each row's tick label names the configuration and its n
            ticks = [t.get_text() for t in fig.axes[0].get_yticklabels()]
            assert ticks == [f"{a} (n=2)" for a in ABLATIONS][::-1] or ticks == [f"{a} (n=2)" for a in ABLATIONS]
            continue
        # Legends sit outside the data: beside the axes, or the figure's own for two panels.
        legend = next((ax.get_legend() for ax in fig.axes if ax.get_legend() is not None), None) or fig.legends[0]
        # The small multiples add the baseline's mean drawn in every panel ("baseline: mean, in every panel").
        names = [t.get_text().split(",")[0].split(" (")[0].split(":")[0] for t in legend.get_texts()]
        assert list(dict.fromkeys(names)) == ABLATIONS, name
        assert all("n=2" in t.get_text() for t in legend.get_texts()), name
        assert any(ax.get_xlabel() for ax in fig.axes) and fig.axes[0].get_ylabel(), name
        by_name = {}
        for n, h in zip(names, legend.legend_handles, strict=True):
            assert by_name.setdefault(n, to_hex(h.get_color())) == to_hex(h.get_color()), (name, n)
        colours[name] = [by_name[n] for n in ABLATIONS]
    assert len({tuple(c) for c in colours.values()}) == 1, colours  # the same colour per configuration everywhere
    assert colours["eval_returns"][0] == "#111111"  # the baseline black


def test_a_sweep_over_a_key_is_one_command_and_separate_configurations(tmp_cwd):
    result = run_cli(["+sweep=quick", "ablation=baseline", "seed=0", "agent.tau=0.005,0.001",
                      "hydra.launcher.n_jobs=2", "agent.hidden_sizes=[16]", "agent.start_steps=100",
                      "train.total_steps=400", "train.eval_every=200", "train.eval_episodes=1"], cwd=tmp_cwd)
    assert result.returncode == 0, result.stderr
    dirs = sorted((tmp_cwd / "runs" / "quick" / "baseline").glob("*/seed_0"))
    assert len(dirs) == 2 and "agent.tau=0.001" in str(dirs[0]) and "agent.tau=0.005" in str(dirs[1])
    report = subprocess.run([TD3LAB, "report", str(tmp_cwd / "runs" / "quick"), "--out", str(tmp_cwd / "r")],
                            capture_output=True, text=True)
    assert report.returncode == 0, report.stderr
    assert pd.read_csv(tmp_cwd / "r" / "summary.csv")["configuration"].tolist() == [
        "baseline · agent.tau=0.001", "baseline · agent.tau=0.005"]
    assert (tmp_cwd / "r" / "dose_response_baseline_agent.tau.png").exists()


def test_report_on_nothing(tmp_path):
    empty = subprocess.run([TD3LAB, "report", str(tmp_path / "missing")], capture_output=True, text=True)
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
    assert "6 runs of 3 configurations" in text and "P(no_target_noise > baseline)" in text


def test_enjoy_writes_a_gif_with_one_frame_a_step(study, tmp_path):
    from PIL import Image

    gif = tmp_path / "walker.gif"
    run = _one(study, "baseline", 0)
    result = subprocess.run([TD3LAB, "enjoy", str(run), "--episodes", "2", "--max-steps", "7", "--out", str(gif)],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.count("length 7") == 2
    assert Image.open(gif).n_frames == 2 * (7 + 1)  # each episode's first frame, then one a step
    missing = subprocess.run([TD3LAB, "enjoy", str(run), "--checkpoint", "actor_ep9"], capture_output=True, text=True)
    assert missing.returncode == 2 and "no checkpoint actor_ep9.pt" in missing.stderr and "latest" in missing.stderr


def test_summarize_api_for_notebooks(study):
    summary, table = summarize(load_runs(study), n_boot=200)
    assert summary["configuration"].tolist() == ABLATIONS and len(table) == 6


def test_budgets_are_named_and_compared_alike(tmp_path):
    """A longer baseline (Stage 2) beside 300k runs: labelled by its budget, never an ablation's reference."""
    root = tmp_path / "s"
    fake_run(root, "baseline", 0, evals=[(300, 10.0)], total=300)
    fake_run(root, "baseline", 0, evals=[(300, 10.0), (1000, 90.0)], total=1000, sub="long")
    fake_run(root, "small_tau", 0, evals=[(300, 30.0)], total=300)
    summary, _, _, _ = _report(root, tmp_path)
    s = summary.set_index("configuration")
    assert set(s.index) == {"baseline · train.total_steps=300", "baseline · train.total_steps=1000",
                            "small_tau · train.total_steps=300"}
    small = s.loc["small_tau · train.total_steps=300"]
    assert small["baseline"] == "baseline · train.total_steps=300" and small["iqm_diff_vs_baseline"] == 20.0


def test_the_same_run_read_twice_counts_once(tmp_path):
    fake_run(tmp_path / "runs", "baseline", 0, evals=[(1200, 5.0)])
    fake_run(tmp_path / "results", "baseline", 0, evals=[(1200, 5.0)])
    runs = load_runs(tmp_path)
    assert len(runs.runs) == 1 and len(runs.duplicates) == 1 and len(runs.evals) == 1


def test_the_final_score_window_is_configurable(tmp_path):
    root = tmp_path / "s"
    fake_run(root, "baseline", 0, evals=[(s, float(s)) for s in range(100, 1201, 100)])  # 12 evaluations
    out = tmp_path / "r"
    result = subprocess.run([TD3LAB, "report", str(root), "--out", str(out), "--final-evals", "3",
                             "--final-fraction", "0.5"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    r = pd.read_csv(out / "summary_runs.csv").iloc[0]
    assert r["final_evals"] == 3 and r["final_score"] == 1100.0  # 1000, 1100, 1200
    assert "last <=3 evaluations within its last 50% of steps" in (out / "summary.md").read_text()


def test_configs_of_two_td3lab_versions_load_together(tmp_path):
    """An older run's config lacks keys a newer one has (NaN in the table): loading and deduplicating work."""
    fake_run(tmp_path, "baseline", 0, evals=[(1200, 5.0)])
    newer = fake_run(tmp_path, "baseline", 1, evals=[(1200, 7.0)])
    (newer / "config.yaml").write_text((newer / "config.yaml").read_text() + "  time_phases: false\n")
    runs = load_runs(tmp_path)
    assert len(runs.runs) == 2 and runs.configurations == ["baseline"]


def test_report_names_the_commits_cpu_and_versions_its_runs_came_from(tmp_path):
    root = tmp_path / "s"

    def launch(commit, dirty=False, cpu="Some CPU"):
        return {"commit": commit, "dirty": dirty, "cpu": cpu, "cores": 2, "torch": "2.13.0+cpu",
                "gymnasium": "1.4.0"}

    for seed, launches, wall in [(0, [launch("a" * 40), launch("b" * 40)], 600.0),
                                 (1, [launch("b" * 40), launch("c" * 40, dirty=True)], 1800.0)]:
        d = fake_run(root, "baseline", seed, evals=[(1200, 60.0 + seed)])
        (d / "provenance.json").write_text(json.dumps({"launches": launches}))
        status = json.loads((d / "status.json").read_text())
        (d / "status.json").write_text(json.dumps({**status, "wall_s": wall}))
    fake_run(root, "small_tau", 0, evals=[(1200, 10.0)])  # made before provenance was recorded
    broken = fake_run(root, "small_tau", 1, evals=[(1200, 12.0)])
    (broken / "provenance.json").write_text(json.dumps({"launches": None}))  # unreadable: as if none
    _, runs, _, out = _report(root, tmp_path)
    commits = runs.set_index(["configuration", "seed"])["commits"]
    assert commits[("baseline", 0)] == "aaaaaaa, bbbbbbb"
    assert commits[("baseline", 1)] == "bbbbbbb, ccccccc+dirty"
    assert pd.isna(commits[("small_tau", 0)]) and pd.isna(commits[("small_tau", 1)])
    md = (out / "summary.md").read_text()
    assert ("Made by td3lab commits aaaaaaa, bbbbbbb, ccccccc+dirty on Some CPU (2 cores), torch 2.13.0+cpu, "
            "gymnasium 1.4.0; wall time a run 10-30 min (median 20); 2 of 4 runs record no provenance") in md
    # (Pendulum: the per-seed table leaves out the seed study's first eval >= 0 and dips.)
    assert "| baseline | 1 | completed | 61.0 (1, 1,200-1,200) | 4.0 | bbbbbbb, ccccccc+dirty |" in md
    assert "| small_tau | 0 | completed | 10.0 (1, 1,200-1,200) | 4.0 | - |" in md

    figs = figures(*build(root, n_boot=100))
    footers = {stem: " ".join(fig._supxlabel.get_text().split()) for stem, fig in figs.items()}  # wrapped at 8 pt
    import matplotlib.pyplot as plt

    for fig in figs.values():
        plt.close(fig)
    assert set(footers.values()) == {"runs made by td3lab aaaaaaa, bbbbbbb, ccccccc+dirty on Some CPU (2 cores), "
                                     "torch 2.13.0+cpu; 2 of 4 runs without provenance"}
    assert {"eval_returns", "training_returns", "final_scores"} <= set(footers)


def test_mean_against_episodes_stops_where_a_seed_ends(tmp_path):
    """Runs of one budget end at different episodes: the mean over seeds is drawn only over their common range,
    never over fewer seeds past it (a seed dropping out would look like a jump in learning)."""
    root = tmp_path / "s"
    fake_run(root, "baseline", 0, evals=[(1200, 0.0)], episodes=6)  # returns -99 .. -94
    fake_run(root, "baseline", 1, evals=[(1200, 0.0)], episodes=6)
    fake_run(root, "baseline", 2, evals=[(1200, 0.0)], episodes=4)  # returns -99 .. -96
    _, _, curves, _ = _report(root, tmp_path)
    raw = curves[curves["curve"] == "train_return_episode"].set_index("x")
    assert raw.loc[4.0, "centre"] == -96.0 and raw.loc[4.0, "n"] == 3
    assert raw.loc[5.0, "n"] == 2 and pd.isna(raw.loc[5.0, "centre"]) and pd.isna(raw.loc[6.0, "centre"])


def test_the_claims_answered_are_those_of_the_configurations_run_or_swept(tmp_path):
    """A study of the baseline alone (Stage 2) answers the baseline's claim, computed, and none of the ablations';
    an ablation its sweep lists but that has no completed run yet is named as such."""
    root = tmp_path / "s"
    walker = "BipedalWalker-v3"  # the claims are the seed study's, on its env
    fake_run(root, "baseline", 0, evals=[(600, -20.0), (1200, 62.5)], env=walker)
    fake_run(root, "baseline", 1, evals=[(600, 10.0), (1200, 301.0)], env=walker)
    (root / "multirun.yaml").write_text("hydra:\n  sweeper:\n    params:\n      ablation: baseline\n")
    out = _report(root, tmp_path, claims=SEED_CLAIMS)[3]
    md = (out / "summary.md").read_text()
    section = md.split("### The study's claims")[1].split("### Columns")[0]
    claims = [ln for ln in section.splitlines() if ln.startswith("- ")]
    # Seed 0's final evaluation is 62.5 >= the solve threshold of 50, seed 1's 301 (each its only episode, so its
    # min too): both reached it, at the evaluations' episode 1; the training returns (-99..-94) never average 50 over
    # the 2-episode window, in 6 episodes of 850. Every episode is cut by the time limit below 0: all stand.
    assert claims == ["- **baseline** (the study: 301.9 average test score by episode ~850, every test episode "
                      "above 300): **average test score: confirmed, every test episode: confirmed, training "
                      "average: inconclusive at this budget** (2 of 2 evaluated >= 50 by episode 850; episodes run "
                      "6; 2 of 2 had every evaluation episode >= 50 by episode 850; 0 of 2 reached a 2-episode "
                      "training average of 50 by episode 850; mean 181.8 [62.5, 301.0]; n=2); 2 of 2 evaluated >= 50; "
                      "dips 0.0 a run; 0 of 2 seeds walk to the end in their last 20% of episodes. seed 0: first "
                      "eval >= 0 at 1.2k, final 62.5, 0 dips, walks 0%, falls 0%, stands 100%, times out 0%; seed 1: "
                      "first eval >= 0 at 0.6k, final 301.0, 0 dips, walks 0%, falls 0%, stands 100%, times out 0%."]
    (root / "multirun.yaml").write_text("hydra:\n  sweeper:\n    params:\n      ablation: baseline,small_tau\n")
    md = (_report(root, tmp_path, claims=SEED_CLAIMS)[3] / "summary.md").read_text()
    assert "- **small_tau** (the study: never rises above 0): no completed run yet.\n" in md
    assert "- **no_target_noise**" not in md  # neither run nor swept: only named as not run
    assert ("\nNot run here: no_target_noise, no_exploration_noise, policy_delay_1, policy_delay_3 (claims of "
            "seed_study.yaml).\n") in md
    # With a run, an ablation's line sets it beside the baseline (P(> baseline), the baseline's dips); the
    # baseline's own line does not compare it with itself.
    fake_run(root, "small_tau", 0, evals=[(600, 5.0), (1200, 120.0)], env=walker, tau=0.0005)
    md = (_report(root, tmp_path, claims=SEED_CLAIMS)[3] / "summary.md").read_text()
    small = next(ln for ln in md.splitlines() if ln.startswith("- **small_tau**"))
    assert "; P(> baseline) 0.50; dips 0.0 a run (baseline 0.0); " in small
    base = next(ln for ln in md.splitlines() if ln.startswith("- **baseline**"))
    assert "P(> baseline)" not in base and "; dips 0.0 a run; " in base


def test_a_final_score_without_steps_is_the_mean_of_the_last_evaluations():
    """Twelve evaluations 1..12: the last 10 average 7.5 (the first 10 would be 5.5); with 3 of them, 11."""
    from td3lab.analysis.stats import final_score

    x = list(range(1, 13))
    assert final_score(x) == 7.5
    assert final_score(x, last_n=3) == 11.0
    assert final_score(x, global_steps=[1000 * i for i in x]) == 11.0  # only the last 20% of 12k steps: 10k-12k


def test_a_one_configuration_figure_keeps_its_whole_title_inside(tmp_path):
    """Stage 2's report has one panel: the title, the seed legend's line and the footer saying where the runs came
    from are wrapped, not cut off at the edge."""
    root = tmp_path / "s"
    fake_run(root, "baseline", 0, evals=[(600, -50.0), (1200, 10.0)], episodes=6)
    checked = 0
    for stem, fig in figures(*build(root, n_boot=50)).items():
        footer(fig, "runs made by td3lab 0123abc on a machine with a long name (2 cores), torch 2.13.0+cpu")
        renderer = fig.canvas.get_renderer()
        fig.draw(renderer)
        for text in (fig._suptitle, fig._supxlabel):
            if text is not None:
                box, page = text.get_window_extent(renderer), fig.bbox
                assert page.x0 <= box.x0 and box.x1 <= page.x1, (stem, text.get_text(), box, page)
                checked += 1
    assert checked >= 7  # the two seed figures' titles, and every figure's footer


def test_the_final_score_figure_compares_with_the_baseline_only_where_there_is_something_to_compare(tmp_path):
    """A study of the baseline alone (Stage 2) draws its final score only, not two empty comparison panels; with
    an ablation beside it, the IQM difference and P(> baseline) panels each hold the ablation's point."""
    root = tmp_path / "s"
    fake_run(root, "baseline", 0, evals=[(600, -50.0), (1200, 10.0)], episodes=6)
    fig = figures(*build(root, n_boot=50))["final_scores"]
    assert [ax.get_title().split("\n")[0] for ax in fig.axes] == ["Pendulum-v1 final score"]
    fake_run(root, "small_tau", 0, evals=[(600, -80.0), (1200, -60.0)], episodes=6)
    fig = figures(*build(root, n_boot=50))["final_scores"]
    assert [ax.get_title().split("\n")[0] for ax in fig.axes] == [
        "Pendulum-v1 final score", "mean - baseline", "P(configuration > baseline)"]  # one run a side: the mean
    # One point a configuration in the first panel; the ablation's alone in the other two: -60 - 10, and 0 of 1.
    assert [len(ax.containers) for ax in fig.axes] == [2, 1, 1]
    (d,), (p,) = (ax.containers[0].lines[0].get_xdata() for ax in fig.axes[1:])
    assert (d, p) == (-70.0, 0.0)


def test_the_studys_two_figures_are_small_multiples_with_every_seed_a_line(tmp_path):
    """One panel a configuration: each seed a thin line ending in its outcome's marker, the mean bold, the
    baseline's mean in the other panels, a band only at n >= 5, and the episode axis where each panel's runs end."""
    import matplotlib.pyplot as plt

    root = tmp_path / "s"
    for seed in (0, 1):
        fake_run(root, "baseline", seed, evals=[(600, -50.0 + seed), (1200, 10.0)], episodes=6)
    for seed in range(5):
        fake_run(root, "small_tau", seed, evals=[(600, -80.0 - seed), (1200, -60.0)], episodes=8 + seed)
    claims = tmp_path / "claims.yaml"
    claims.write_text("studies: [s]\nenv: Pendulum-v1\noutcomes: {walk_return: 0}\nclaims:\n"
                      "  - {configuration: small_tau, words: x, checks: [{measure: dips, at_least: 1}]}\n")
    figs = figures(*build(root, n_boot=50, claims=claims))
    for stem in ("eval_returns", "training_returns"):
        fig = figs[stem]
        base_ax, tau_ax = [ax for ax in fig.axes if ax.get_visible()]
        assert (base_ax.get_title(), tau_ax.get_title()) == ("baseline (n=2)", "small_tau (n=5)"), stem

        def widths(ax):
            return sorted(ln.get_linewidth() for ln in ax.get_lines() if ln.get_linestyle() != "None"
                          and ln.get_linestyle() != "--")

        assert widths(base_ax) == [0.6, 0.6, 1.8], stem  # two seeds and their mean
        assert widths(tau_ax) == [0.6] * 5 + [1.3, 1.8], stem  # five seeds, the baseline's mean, their mean
        assert len(base_ax.collections) == 0 and len(tau_ax.collections) == 1, stem  # a band only at n = 5
        # Every episode is cut by the time limit below 0: each seed's line ends in the 'stands' marker.
        assert [ln.get_marker() for ln in tau_ax.get_lines() if ln.get_linestyle() == "None"] == ["s"] * 5, stem
    train = figs["training_returns"]
    base_ax, tau_ax = [ax for ax in train.axes if ax.get_visible()]
    assert base_ax.get_xlim()[1] == pytest.approx(6 * 1.04) and tau_ax.get_xlim()[1] == pytest.approx(12 * 1.04)
    for fig in figs.values():
        plt.close(fig)


def test_configurations_no_sweep_lists_come_after_every_listed_one(tmp_path):
    """A study's order is its sweep's (baseline first); runs of names its multirun.yaml does not list, such as rows
    trained later by another sweep, follow all of them, by name (the sweep's own baseline is not counted twice)."""
    study = tmp_path / "s"
    for name in ("omega", "policy_delay_3", "alpha", "zeta", "baseline"):
        fake_run(study, name, 0, evals=[(600, -200.0), (1200, -150.0)])
    (study / "multirun.yaml").write_text(
        "hydra:\n  sweeper:\n    params:\n      ablation: baseline,zeta,policy_delay_3\n      seed: range(1)\n")
    assert load_runs(study).order == ["baseline", "zeta", "policy_delay_3", "alpha", "omega"]
