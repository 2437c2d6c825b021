"""td3lab.analysis.curves: learning curves on a common grid, on hand-computed numbers and small studies written by
hand (misaligned evaluations, a 75-episode run, seeds that end at different episodes, the env's own moving-average
window), checked in curves.csv."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from helpers import fake_run, report_of

from td3lab.analysis import aggregate
from td3lab.analysis.figures import figures
from td3lab.analysis.report import build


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


def test_misaligned_evaluation_steps_are_aligned_on_a_common_grid(tmp_path):
    root = tmp_path / "s"
    fake_run(root, "baseline", 0, evals=[(300, 100.0), (600, 100.0), (900, 100.0), (1200, 100.0)])
    fake_run(root, "baseline", 1, evals=[(250, 0.0), (500, 0.0), (750, 0.0), (1000, 0.0), (1200, 0.0)])
    summary, runs, curves, _ = report_of(root, tmp_path)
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
    summary, runs, curves, out = report_of(root, tmp_path)
    assert not len(curves[curves["curve"].str.startswith("train_return_ma")])  # no full 100-episode window
    raw = curves[curves["curve"] == "train_return_episode"]
    assert len(raw) == 75 and raw["centre"].iloc[0] == -99.0
    assert runs["final_evals"].tolist() == [1, 1] and runs["final_score"].tolist() == [40.0, 41.0]
    assert "1 evaluations a run, from step 20,000 to 20,000" in (out / "summary.md").read_text()
    r = runs.set_index("seed")
    assert r.loc[0, "steps_to_eval_0"] == 5000 and np.isnan(r.loc[0, "steps_to_eval_solve"])
    assert r.loc[0, "mean_over_training"] == pytest.approx(25.0)  # a straight line 10 -> 40


def test_mean_against_episodes_stops_where_a_seed_ends(tmp_path):
    """Runs of one budget end at different episodes: the mean over seeds is drawn only over their common range,
    never over fewer seeds past it (a seed dropping out would look like a jump in learning)."""
    root = tmp_path / "s"
    fake_run(root, "baseline", 0, evals=[(1200, 0.0)], episodes=6)  # returns -99 .. -94
    fake_run(root, "baseline", 1, evals=[(1200, 0.0)], episodes=6)
    fake_run(root, "baseline", 2, evals=[(1200, 0.0)], episodes=4)  # returns -99 .. -96
    _, _, curves, _ = report_of(root, tmp_path)
    raw = curves[curves["curve"] == "train_return_episode"].set_index("x")
    assert raw.loc[4.0, "centre"] == -96.0 and raw.loc[4.0, "n"] == 3
    assert raw.loc[5.0, "n"] == 2 and pd.isna(raw.loc[5.0, "centre"]) and pd.isna(raw.loc[6.0, "centre"])
