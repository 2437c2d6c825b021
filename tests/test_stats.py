"""td3lab.analysis.stats: the statistics on hand-computed numbers (IQM, bootstrap intervals, P(improvement), final
scores, dips), and the summary of small studies written by hand (failed and interrupted runs, sample efficiency,
budgets) checked number by number in summary.csv and summary_runs.csv."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from helpers import REPO, fake_run, report_of

from td3lab.analysis import (
    bootstrap_ci,
    dips,
    episodes_to_solve,
    final_score,
    iqm,
    mean_over_training,
    moving_average,
    probability_of_improvement,
    two_sample_ci,
)
from td3lab.analysis.stats import (
    iqm_difference,
    iqm_trims,
    mean_difference,
    outcomes,
    steps_to_eval_solve,
    value_bias_target,
)

SEED_CLAIMS = REPO / "sweeps" / "claims" / "seed_study.yaml"


def test_iqm_is_the_25_percent_trimmed_mean():
    assert iqm([1, 2, 3, 4]) == 2.5  # int(0.25 * 4) = 1 cut each end: mean(2, 3)
    assert iqm([0, 10, 10, 10, 10, 100, 1000, 5]) == 10.0  # sorted 0 5 [10 10 10 10] 100 1000
    assert iqm([1, 2, 3, 4, 5, 6, 7]) == 4.0  # int(0.25 * 7) = 1: mean(2 .. 6)
    assert np.isnan(iqm([1.0, 2.0, np.nan, 4.0])) and np.isnan(iqm([]))  # a NaN anywhere, or nothing: NaN
    assert iqm([np.inf, 1.0, 2.0, 3.0]) == 2.5  # an infinite score is cut like any other extreme
    rows = iqm(np.array([[1.0, 2.0, 3.0, 4.0], [4.0, np.nan, 1.0, 1.0], [9.0, 0.0, 1.0, 2.0]]), axis=1)
    assert np.array_equal(rows, [2.5, np.nan, 1.5], equal_nan=True) and iqm(np.zeros((2, 0)), axis=1).shape == (2,)


def test_iqm_is_scipys_trim_mean_bit_for_bit_on_an_array_and_on_a_matrixs_rows():
    import warnings

    from scipy import stats

    rng = np.random.default_rng(0)
    for n in range(1, 13):
        x = rng.normal(size=n) * 10.0 ** rng.integers(0, 7)
        m = rng.normal(size=(50, n))
        m[rng.integers(0, 50), rng.integers(0, n)] = np.nan
        assert iqm(x) == stats.trim_mean(x, 0.25), n
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            assert np.array_equal(iqm(m, axis=1), stats.trim_mean(m, 0.25, axis=1), equal_nan=True), n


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
    # One run a side is enough to resample: [5, 6] against [1] differ by 4 to 5 (a resample is all 5s, or all 6s,
    # a quarter of the time each: the 2.5th and 97.5th percentiles); no run on either side gives no interval.
    assert two_sample_ci([5.0, 6.0], [1.0], mean_difference) == (4.0, 5.0)
    for x, y in (([], [1.0]), ([1.0], []), ([], [])):
        assert np.isnan(two_sample_ci(x, y, mean_difference)).all(), (x, y)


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
    assert final_score([7.0]) == final_score([7.0], [5000], 20000) == 7.0  # one evaluation is its own score
    assert np.isnan(final_score([])) and np.isnan(final_score([], [], 20000))  # none: no score
    # The window is the last 20% of the run's end step, not of its last evaluation: a run that ran to 20k with
    # its evaluations at 5k-10k has none at or after 16k, so the last (10k) stands alone; read from its last
    # evaluation's step, 8k-10k would hold two.
    assert final_score([10, 20], [5000, 10000], 20000) == 20.0 and final_score([10, 20], [5000, 10000]) == 20.0
    assert final_score([10, 20, 30], [8000, 9000, 10000], 20000) == 30.0
    assert final_score([10, 20, 30], [8000, 9000, 10000]) == 20.0  # end step: its last evaluation's, 8k-10k
    assert final_score([10, 20, 30], [8000, 9000, 10000], 20000, last_frac=0.6) == 20.0  # 8k and later


def test_dips_and_the_normalised_area():
    # After the first evaluation above 0 (10): best so far 10, 200, 200, 200, 250, 250; more than 100 below it:
    # 50 (< 100), 90 (< 100), 120 (< 150).
    assert dips([-50, 10, 200, 50, 90, 250, 120], margin=100) == 3
    assert dips([-50, -20], margin=100) == 0
    assert mean_over_training([0, 10, 20], [0, 10, 0]) == 5.0  # area 100 over 20 steps


def test_a_final_score_without_steps_is_the_mean_of_the_last_evaluations():
    """Twelve evaluations 1..12: the last 10 average 7.5 (the first 10 would be 5.5); with 3 of them, 11."""
    from td3lab.analysis.stats import final_score

    x = list(range(1, 13))
    assert final_score(x) == 7.5
    assert final_score(x, last_n=3) == 11.0
    assert final_score(x, global_steps=[1000 * i for i in x]) == 11.0  # only the last 20% of 12k steps: 10k-12k


def test_failed_and_interrupted_runs_stay_out_of_the_statistics(tmp_path):
    root = tmp_path / "s"
    fake_run(root, "baseline", 0, evals=[(600, 50.0), (1200, 100.0)])
    fake_run(root, "small_tau", 0, evals=[(600, 50.0), (1200, 75.0)])
    fake_run(root, "small_tau", 1, evals=[(600, -450.0)], state="failed", error="TrainingDiverged: nan")
    fake_run(root, "small_tau", 2, evals=[(600, 0.0)], state="interrupted")
    summary, runs, _, out = report_of(root, tmp_path)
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
    summary, runs, _, out = report_of(root, tmp_path / "with", include_running=True)
    s = summary.set_index("configuration")
    assert s.loc["small_tau", "n"] == 2 and s.loc["small_tau", "compared_at_step"] == 600
    assert s.loc["small_tau", "iqm"] == 25.0 and s.loc["baseline", "iqm"] == 50.0  # mean(50, 0); 50 at 600
    assert "cut at step 600" in (out / "summary.md").read_text()


def test_summarize_scores_the_last_ten_evaluations_and_joins_unfinished_runs_only_when_asked(tmp_path):
    """summarize on runs written by hand. A completed baseline run's last 20% of its 1200 steps (960 on) holds 12
    evaluations: 110 at 980, then eleven of 0: the final score is the mean of the last 10, 0.0 (of the last 11 it
    would be 10). A running one joins only with include_running=True: n 1, then 2, every run cut at the largest
    step all of them reached."""
    from td3lab.analysis.load import load_runs
    from td3lab.analysis.stats import summarize

    root = tmp_path / "s"
    fake_run(root, "baseline", 0, evals=[(960, 0.0), (980, 110.0), *((1000 + 20 * i, 0.0) for i in range(10))])
    fake_run(root, "baseline", 1, evals=[(600, 40.0), (980, 80.0)], state="running")
    summary, table = summarize(load_runs(root))
    assert summary.loc[0, "n"] == 1 and table.set_index("seed").loc[0, "final_score"] == 0.0
    assert (summary.loc[0, "failed"], summary.loc[0, "not_included"]) == (0, 1)  # unfinished, not failed
    # The running run is in the per-run table, left out: no final score, its window that of its own 980 steps.
    left = table.set_index("seed").loc[1]
    assert (left["included"], left["final_evals"], left["final_from_step"]) == (False, 1, 980)
    assert np.isnan(left["final_score"])
    only = tmp_path / "only"  # a study of the running run alone: nothing counted, the run still listed
    fake_run(only, "baseline", 1, evals=[(600, 40.0), (980, 80.0)], state="running")
    _, table = summarize(load_runs(only))
    assert table[["seed", "included"]].values.tolist() == [[1, False]]
    summary, table = summarize(load_runs(root), include_running=True)
    # Both are then cut at 980, the largest step both reached: the completed run scores its 0 and 110 (55.0), the
    # running one its 80 at 980 (its 40 at 600 lies before the last 20% of 980 steps): 67.5 over the two.
    assert (summary.loc[0, "n"], summary.loc[0, "compared_at_step"], summary.loc[0, "iqm"]) == (2, 980, 67.5)
    assert table.set_index("seed")["final_score"].to_dict() == {0: 55.0, 1: 80.0}


def test_summarize_compares_each_configuration_with_the_baseline_of_its_budget(tmp_path):
    """Baselines of two step budgets (1,200: -100; 2,400: -300) and quick at 2,400 (-200): quick is compared with the
    2,400-step baseline, 100 above it. The same with episode budgets (none, 5 and 9; quick at none and at 9): each
    quick with the baseline of its own, never the first of the names (5)."""
    from td3lab.analysis.load import load_runs
    from td3lab.analysis.stats import summarize

    def episodes(run_dir, n):
        config = run_dir / "config.yaml"
        config.write_text(config.read_text().replace("train:\n", f"train:\n  total_episodes: {n}\n"))

    steps, eps = tmp_path / "steps", tmp_path / "episodes"
    fake_run(steps, "baseline", 0, evals=[(1200, -100.0)], total=1200, sub="short")
    fake_run(steps, "baseline", 0, evals=[(2400, -300.0)], total=2400, sub="long")
    fake_run(steps, "quick", 0, evals=[(2400, -200.0)], total=2400)
    fake_run(eps, "baseline", 0, evals=[(1200, -300.0)], sub="plain")
    episodes(fake_run(eps, "baseline", 0, evals=[(1200, -500.0)], sub="five"), 5)
    episodes(fake_run(eps, "baseline", 0, evals=[(1200, -300.0)], sub="nine"), 9)
    fake_run(eps, "quick", 0, evals=[(1200, -200.0)], sub="plain")
    episodes(fake_run(eps, "quick", 0, evals=[(1200, -200.0)], sub="nine"), 9)
    for root, quick, baseline in ((steps, "quick · train.total_steps=2400", "baseline · train.total_steps=2400"),
                                  (eps, "quick · train.total_episodes=9", "baseline · train.total_episodes=9"),
                                  (eps, "quick · train.total_episodes=None", "baseline · train.total_episodes=None")):
        summary, _ = summarize(load_runs(root))
        row = summary.set_index("configuration").loc[quick]
        assert (row["baseline"], row["iqm_diff_vs_baseline"]) == (baseline, 100.0), quick


def test_a_completed_run_without_an_evaluation_is_listed_but_not_scored(tmp_path):
    """A completed run with no evaluation has no final score: the configuration's n and its mean are those of the
    run that has one (-100.0), not NaN."""
    from td3lab.analysis.load import load_runs
    from td3lab.analysis.stats import summarize

    fake_run(tmp_path / "s", "baseline", 0, evals=[(1200, -100.0)])
    fake_run(tmp_path / "s", "baseline", 1, evals=[])
    summary, table = summarize(load_runs(tmp_path / "s"))
    assert (summary.loc[0, "n"], summary.loc[0, "mean"]) == (1, -100.0)
    assert table.set_index("seed")["included"].to_dict() == {0: True, 1: True}


def test_summarize_gives_the_same_intervals_every_time(tmp_path):
    """The bootstrap is seeded: eight runs ending at -100 to 50 give the same interval on every call (at eight runs
    its ends are no longer the extremes, which a resample repeats a twentieth of the time at three), and it lies
    within [min, max]."""
    from td3lab.analysis.load import load_runs
    from td3lab.analysis.stats import summarize

    for seed, score in enumerate((-100.0, -71.0, -40.0, -20.0, 0.0, 13.0, 30.0, 50.0)):
        fake_run(tmp_path / "s", "baseline", seed, evals=[(1200, score)])
    first, again = (summarize(load_runs(tmp_path / "s"))[0].iloc[0] for _ in range(2))
    assert (first["iqm_lo"], first["iqm_hi"]) == (again["iqm_lo"], again["iqm_hi"])
    assert -100.0 <= first["iqm_lo"] < first["iqm_hi"] <= 50.0


def test_summarize_draws_its_intervals_with_the_seed_and_resamples_it_is_given(tmp_path):
    """Eight runs of quick and eight of the baseline, each ending at its own score: another bootstrap seed, or 50
    resamples in place of 2,000, moves the ends of the IQM's, the mean's and the difference's intervals (at eight runs
    they are not the extremes, which every seed and count would give); the same seed gives the same ends."""
    from td3lab.analysis.load import load_runs
    from td3lab.analysis.stats import summarize

    for seed, score in enumerate((-100.0, -71.0, -40.0, -20.0, 0.0, 13.0, 30.0, 50.0)):
        fake_run(tmp_path / "s", "baseline", seed, evals=[(1200, score)])
        fake_run(tmp_path / "s", "quick", seed, evals=[(1200, score + 3.0 * seed)])
    runs = load_runs(tmp_path / "s")
    rows = {kw: summarize(runs, **dict([kw]))[0].set_index("configuration").loc["quick"]
            for kw in (("seed", 0), ("seed", 1), ("n_boot", 50))}
    again = summarize(runs, seed=0)[0].set_index("configuration").loc["quick"]
    columns = [f"{c}_{end}" for c in ("iqm", "mean", "iqm_diff", "p_improve") for end in ("lo", "hi")]
    assert again[columns].tolist() == rows[("seed", 0)][columns].tolist()  # the same seed, the same intervals
    for other in (("seed", 1), ("n_boot", 50)):
        for column in ("iqm", "mean", "iqm_diff", "p_improve"):
            ends = [f"{column}_lo", f"{column}_hi"]
            assert rows[("seed", 0)][ends].tolist() != rows[other][ends].tolist(), (other, column)


def test_a_configuration_is_compared_with_the_baseline_of_its_own_budget():
    """baseline_for: the baseline-named configuration with the same (steps, episodes) budget, the plain "baseline"
    first among several; else the plain one, else the first baseline-named; none without any."""
    from td3lab.analysis.stats import baseline_for

    long, plain = "baseline · train.total_steps=1000000", "baseline"
    configs = [long, plain, "quick", "quick · train.total_steps=1000000", "slow · train.total_steps=2000000"]
    budget = pd.Series({long: (1_000_000, None), plain: (300_000, None), "quick": (300_000, None),
                        "quick · train.total_steps=1000000": (1_000_000, None), "slow · train.total_steps=2000000":
                        (2_000_000, None)})
    assert baseline_for("quick", configs, budget) == plain
    assert baseline_for("quick · train.total_steps=1000000", configs, budget) == long
    assert baseline_for("slow · train.total_steps=2000000", configs, budget) == plain  # no baseline of 2M
    assert baseline_for("slow · train.total_steps=2000000", [long, "slow · train.total_steps=2000000"], budget) == long
    assert baseline_for("quick", ["quick"], budget) is None


def test_sample_efficiency_is_k_of_n_and_the_median_among_those(tmp_path):
    root = tmp_path / "s"
    walker = "BipedalWalker-v3"  # with the seed study's claims, on its env: its measures (eval >= 0, dips) shown
    fake_run(root, "baseline", 0, evals=[(400, -5.0), (800, 60.0), (1200, 70.0)], env=walker)  # >= 0, >= 50 at 800
    fake_run(root, "baseline", 1, evals=[(400, 5.0), (800, 20.0), (1200, 55.0)], env=walker)  # at 400, at 1200
    fake_run(root, "baseline", 2, evals=[(400, -5.0), (800, -4.0), (1200, -3.0)], env=walker)  # never
    summary, _, _, out = report_of(root, tmp_path, claims=SEED_CLAIMS)
    s = summary.iloc[0]
    assert s["reached_eval_0"] == 2 and s["median_steps_to_eval_0"] == 600.0
    assert s["reached_eval_solve"] == 2 and s["median_steps_to_eval_solve"] == 1000.0
    md = (out / "summary.md").read_text()
    assert "| baseline | 3 |" in md and "2 of 3, median 600" in md
    assert "| eval >= 0 |" in md and "The study's claims" in md


def test_budgets_are_named_and_compared_alike(tmp_path):
    """A longer baseline (Stage 2) beside 300k runs: labelled by its budget, never an ablation's reference."""
    root = tmp_path / "s"
    fake_run(root, "baseline", 0, evals=[(300, 10.0)], total=300)
    fake_run(root, "baseline", 0, evals=[(300, 10.0), (1000, 90.0)], total=1000, sub="long")
    fake_run(root, "small_tau", 0, evals=[(300, 30.0)], total=300)
    summary, _, _, _ = report_of(root, tmp_path)
    s = summary.set_index("configuration")
    assert set(s.index) == {"baseline · train.total_steps=300", "baseline · train.total_steps=1000",
                            "small_tau · train.total_steps=300"}
    small = s.loc["small_tau · train.total_steps=300"]
    assert small["baseline"] == "baseline · train.total_steps=300" and small["iqm_diff_vs_baseline"] == 20.0


def test_final_score_of_a_run_dir_is_what_a_tuner_reads(tmp_path):
    """final_score_of (a tuning sweeper's objective): a run that ended at its episode budget, at step 600 of 1,200,
    evaluated every 100 steps at the step's value, scores its evaluations within the last 20% of the 600 steps it
    ran (>= 480: 500 and 600), 550; a status written before global_step existed reads its total_steps (600: 550
    again; 1,200: no evaluation at or after 960, so the last alone, 600). A failed run is NaN (a result: the
    configuration fails); a running one, one without evaluations or without a status is None (ask again)."""
    import json

    from td3lab.analysis.stats import final_score_of

    run = fake_run(tmp_path, "a", 0, evals=[(s, float(s)) for s in range(100, 601, 100)], total=1200)
    status = json.loads((run / "status.json").read_text())
    assert (status["global_step"], status["total_steps"]) == (600, 1200) and final_score_of(run) == 550.0
    assert final_score_of(str(run)) == 550.0  # a path as a string, as the sweeper's row holds it
    (run / "status.json").write_text(json.dumps({**{k: v for k, v in status.items() if k != "global_step"},
                                                 "total_steps": 600}))
    assert final_score_of(run) == 550.0
    (run / "status.json").write_text(json.dumps({k: v for k, v in status.items() if k != "global_step"}))
    assert final_score_of(run) == 600.0  # the budget it read is total_steps, not the last evaluation's step
    (run / "status.json").write_text(json.dumps({**status, "state": "failed"}))
    assert np.isnan(final_score_of(run))
    (run / "status.json").write_text(json.dumps({**status, "state": "running"}))
    assert final_score_of(run) is None
    (run / "status.json").write_text(json.dumps(status))
    (run / "evals.csv").write_text((run / "evals.csv").read_text().splitlines()[0] + "\n")
    assert final_score_of(run) is None
    (run / "status.json").unlink()
    assert final_score_of(run) is None


def test_the_iqm_trims_from_four_runs_and_a_mean_difference_is_of_plain_means():
    """scipy's 25% trim cuts int(0.25 n) runs from each end: none of 3 (int(0.75) = 0), one of 4. The difference
    of means of [1, 2, 6] and [4] is 3 - 4 = -1."""
    assert [iqm_trims(n) for n in (0, 1, 3, 4, 5, 10)] == [False, False, False, True, True, True]
    assert mean_difference([1.0, 2.0, 6.0], [4.0]) == -1.0


def test_the_value_bias_target_adds_the_tail_a_time_limit_cut_off_where_it_was_recorded():
    """Q is compared with the discounted return plus mc_return_tail: 10 + 1.5, 20 + nothing recorded (NaN: 0),
    30 - 2. A run older than the column compares with the return alone."""

    ev = pd.DataFrame({"mc_return": [10.0, 20.0, 30.0], "mc_return_tail": [1.5, np.nan, -2.0]})
    assert value_bias_target(ev).tolist() == [11.5, 20.0, 28.0]
    assert value_bias_target(ev.drop(columns="mc_return_tail")).tolist() == [10.0, 20.0, 30.0]


def test_outcomes_are_the_fractions_of_the_last_episodes_by_how_they_ended():
    """Ten episodes, given last first; last_frac 0.5 reads episodes 6-10 in episode order, whatever the rows' order.
    With walk_return 300: episode 6 terminated at 310 and 10 at 300 walk (>= 300), 7 terminated at -100 falls,
    8 cut by the time limit at -20 stands, 9 cut at 0 times out (>= 0): 2, 1, 1, 1 of 5. Episodes 1-5 all fell
    and count nowhere. Without walk_return a termination is not told apart: walks and falls are NaN. A last_frac
    of 0.01 still reads one episode (10, which walks); no episodes: nothing to read."""

    rows = [(e, True, -100.0) for e in range(1, 6)] + [(6, True, 310.0), (7, True, -100.0), (8, False, -20.0),
                                                        (9, False, 0.0), (10, True, 300.0)]
    episodes = pd.DataFrame(rows[::-1], columns=["episode", "terminated", "return"])
    assert outcomes(episodes, 300.0, last_frac=0.5) == {"outcome_episodes": 5, "walks": 0.4, "falls": 0.2,
                                                        "stands": 0.2, "times_out": 0.2}
    no_walk = outcomes(episodes, None, last_frac=0.5)
    assert np.isnan(no_walk["walks"]) and np.isnan(no_walk["falls"])
    assert (no_walk["outcome_episodes"], no_walk["stands"], no_walk["times_out"]) == (5, 0.2, 0.2)
    assert outcomes(episodes, 300.0, last_frac=0.01) == {"outcome_episodes": 1, "walks": 1.0, "falls": 0.0,
                                                         "stands": 0.0, "times_out": 0.0}
    empty = outcomes(episodes.iloc[:0], 300.0)
    assert empty["outcome_episodes"] == 0 and all(np.isnan(empty[k]) for k in ("walks", "falls", "stands"))


def test_each_runs_episode_measures_come_from_its_own_episodes(tmp_path):
    """summary_runs.csv reads a run's episodes.csv for its episode measures: 4 episodes for seed 0, 10 for seed 1;
    the outcomes' last 20% is ceil(0.8) = 1 and ceil(2.0) = 2 of them; every episode of fake_run is cut by the time
    limit below 0, so each run stands in all of them. A run with no episodes logged has none of these."""
    root = tmp_path / "s"
    for seed, n in ((0, 4), (1, 10), (2, 0)):
        fake_run(root, "baseline", seed, evals=[(600, 5.0), (1200, 6.0)], episodes=n)
    _, runs, _, _ = report_of(root, tmp_path)
    r = runs.set_index("seed")
    assert r["episodes"].tolist() == [4, 10, 0]
    assert r.loc[[0, 1], "outcome_episodes"].tolist() == [1, 2] and r.loc[[0, 1], "stands"].tolist() == [1.0, 1.0]
    assert r.loc[2, "outcome_episodes"] == 0 and np.isnan(r.loc[2, "stands"])
