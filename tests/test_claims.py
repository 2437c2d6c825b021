"""A study's claims as data (td3lab.analysis.claims): each rule checked on runs written by hand, a made-up claims
file on a small study checked end to end, bad claims files refused by field, and no study's words in src/."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from helpers import MADE_UP, REPO, made_up_study, td3lab

from td3lab.analysis.claims import Claim, StudyClaims, evaluate, find_claims, read_claims, walk_returns
from td3lab.analysis.load import AnalysisError, load_runs
from td3lab.analysis.measures import Evidence, reached, train_first_reached
from td3lab.analysis.stats import dips, iqm, iqm_trims, outcomes, summarize

SEED = read_claims(REPO / "sweeps" / "claims" / "seed_study.yaml")
NAN = np.nan
ROW = pd.Series({"iqm": 100.0, "iqm_lo": 50.0, "iqm_hi": 150.0, "iqm_diff_vs_baseline": NAN})


def _runs(n: int, dips=None, episodes=None, threshold: float = 300.0, prefix: str = "r",
          solved=None, window: int = 100) -> pd.DataFrame:
    return pd.DataFrame({"run_dir": [f"{prefix}{i}" for i in range(n)], "dips": dips or [0] * n,
                         "episodes": episodes or [400] * n, "solve_threshold": [threshold] * n,
                         "solve_window": [window] * n, "episodes_to_solve": solved or [NAN] * n})


def _evals(curves: list[list[tuple[int, int, float]]], prefix: str = "r") -> pd.DataFrame:
    """One list of (global_step, episode, eval_mean) a run; each evaluation's worst episode 10 below its mean."""
    rows = [{"run_dir": f"{prefix}{i}", "global_step": s, "episode": e, "eval_mean": m, "eval_min": m - 10.0}
            for i, c in enumerate(curves) for s, e, m in c]
    return pd.DataFrame(rows, columns=["run_dir", "global_step", "episode", "eval_mean", "eval_min"])


def _episodes(returns: list[list[float]], prefix: str = "r") -> pd.DataFrame:
    """One list of training returns a run, episode 1 first."""
    rows = [{"run_dir": f"{prefix}{i}", "episode": e + 1, "return": r} for i, rs in enumerate(returns)
            for e, r in enumerate(rs)]
    return pd.DataFrame(rows, columns=["run_dir", "episode", "return"])


def claim_of(claims: StudyClaims, name: str) -> Claim | None:
    """The claim a claims file makes of configuration ``name``, if any."""
    return next((c for c in claims.claims if c.configuration == name), None)


def _ev(runs, evals=None, episodes=None, row=None) -> Evidence:
    return Evidence.of(runs, evals if evals is not None else _evals([]), episodes, row)


def _verdict(name: str, runs, evals, row=ROW, base_runs=None, base_evals=None, episodes=None, claims=SEED,
             base_episodes=None):
    """``name``'s claim on ``runs``; the baseline runs are also the control (the seed file's control)."""
    base = _ev(base_runs, base_evals, base_episodes) if base_runs is not None else None
    return evaluate(claims, claim_of(claims, name), _ev(runs, evals, episodes, row), base, base)


# -- "never" (holds: none): refuted by any run; confirmed only past the horizon beside a control that rose -----

BELOW = [[(5000, 10, -90.0), (10000, 900, -5.0)]] * 3  # three runs that never evaluated >= 0
CONTROL_ROSE = [[(5000, 300, 10.0)], [(5000, 850, 0.0)], [(5000, 100, -1.0)]]  # 2 of 3 by episode 850


@pytest.mark.parametrize("best, expected", [(-0.1, "not refuted at this budget"), (0.0, "refuted"),
                                            (0.1, "refuted")])
def test_never_is_refuted_by_one_evaluation_at_or_above_zero_whatever_the_budget(best, expected):
    evals = _evals([[(5000, 10, -90.0), (10000, 20, best)], *BELOW[:2]])
    v, counts = _verdict("small_tau", _runs(3, episodes=[30, 30, 30]), evals)
    assert v.split(", ")[0] == f"evaluations: {expected}"
    assert counts.startswith(f"{int(expected == 'refuted')} of 3 evaluated >= 0")


def test_never_is_confirmed_past_the_horizon_beside_a_control_that_rose():
    """Every run trained 850 episodes or more; the control evaluated >= 0 by episode 850 in 2 of 3 (one exactly
    at 0 at episode 850, the boundary counts), so the evaluations' never is confirmed."""
    v, counts = _verdict("small_tau", _runs(3, episodes=[850, 900, 1000]), _evals(BELOW), ROW,
                         _runs(3, prefix="b"), _evals(CONTROL_ROSE, prefix="b"))
    assert v.startswith("evaluations: confirmed, ")
    assert "0 of 3 evaluated >= 0; episodes run 850-1000 of the horizon's 850; control baseline: 2 of 3 " \
           "evaluated >= 0 by episode 850;" in counts


def test_never_is_not_refuted_one_episode_short_of_the_horizon():
    v, counts = _verdict("small_tau", _runs(3, episodes=[849, 900, 1000]), _evals(BELOW), ROW,
                         _runs(3, prefix="b"), _evals(CONTROL_ROSE, prefix="b"))
    assert v.startswith("evaluations: not refuted at this budget, ")
    assert "episodes run 849-1000 of the horizon's 850" in counts


def test_never_is_not_refuted_where_the_control_did_not_rise_within_the_horizon():
    """The control's second run reaches 0 at episode 851, one past the horizon: 1 of 3, not a majority."""
    late = [[(5000, 300, 10.0)], [(5000, 851, 0.0)], [(5000, 100, -1.0)]]
    v, counts = _verdict("small_tau", _runs(3, episodes=[900] * 3), _evals(BELOW), ROW, _runs(3, prefix="b"),
                         _evals(late, prefix="b"))
    assert v.startswith("evaluations: not refuted at this budget, ")
    assert "control baseline: 1 of 3 evaluated >= 0 by episode 850, not a majority" in counts
    # Half of the control is not a majority: 1 of 2.
    v, counts = _verdict("small_tau", _runs(3, episodes=[900] * 3), _evals(BELOW), ROW, _runs(2, prefix="b"),
                         _evals(CONTROL_ROSE[:1] + CONTROL_ROSE[2:], prefix="b"))
    assert v.startswith("evaluations: not refuted at this budget, ")
    assert "control baseline: 1 of 2 evaluated >= 0 by episode 850, not a majority" in counts
    v, counts = _verdict("small_tau", _runs(3, episodes=[900] * 3), _evals(BELOW))  # no control at all
    assert v.startswith("evaluations: not refuted at this budget, ")
    assert "no control (baseline) run here to show the measure can rise" in counts


def test_never_on_the_training_average_needs_the_controls_training_average():
    """Window 2: the control's returns -50 up to episode 400, then +50: its 2-episode average is (-50 + 50) / 2 = 0
    at episode 401, >= 0 there; mine stay at -50. Past the horizon both checks are read on their own measure."""
    mine = _episodes([[-50.0] * 900] * 3)
    control = _episodes([[-50.0] * 400 + [50.0] * 500] * 2 + [[-50.0] * 900], prefix="b")
    base = _runs(3, prefix="b", window=2)
    assert train_first_reached(_ev(base, None, control), 0.0) == {"b0": 401, "b1": 401}
    # The control's average reaching 0 at episode 850 itself is within the horizon: 2 of 3, confirmed.
    at_horizon = _episodes([[-50.0] * 849 + [50.0] * 51] * 2 + [[-50.0] * 900], prefix="b")
    v, _ = _verdict("no_exploration_noise", _runs(3, episodes=[900] * 3, window=2), _evals(BELOW), ROW, base,
                    _evals(CONTROL_ROSE, prefix="b"), mine, base_episodes=at_horizon)
    assert v == "evaluations: confirmed, training average: confirmed"
    past = _episodes([[-50.0] * 850 + [50.0] * 50] * 2 + [[-50.0] * 900], prefix="b")  # at 851: past it
    v, _ = _verdict("no_exploration_noise", _runs(3, episodes=[900] * 3, window=2), _evals(BELOW), ROW, base,
                    _evals(CONTROL_ROSE, prefix="b"), mine, base_episodes=past)
    assert v == "evaluations: confirmed, training average: not refuted at this budget"
    v, counts = _verdict("no_exploration_noise", _runs(3, episodes=[900] * 3, window=2), _evals(BELOW), ROW, base,
                         _evals(CONTROL_ROSE, prefix="b"), mine, base_episodes=control)
    assert v == "evaluations: confirmed, training average: confirmed"
    assert "0 of 3 reached a 2-episode training average >= 0; control baseline: 2 of 3 reached a 2-episode " \
           "training average >= 0 by episode 850" in counts
    # The control rises on the evaluations only: the training average's never stays open.
    flat = _episodes([[-50.0] * 900] * 3, prefix="b")
    v, counts = _verdict("no_exploration_noise", _runs(3, episodes=[900] * 3, window=2), _evals(BELOW), ROW, base,
                         _evals(CONTROL_ROSE, prefix="b"), mine, base_episodes=flat)
    assert v == "evaluations: confirmed, training average: not refuted at this budget"
    assert "control baseline: 0 of 3 reached a 2-episode training average >= 0 by episode 850, not a majority" \
        in counts
    # One of mine reaches an average of exactly 0 (at episode 3: (-50 + 50) / 2): refuted, at any episode.
    rises = _episodes([[-50.0, -50.0, 50.0] + [-50.0] * 897] + [[-50.0] * 900] * 2)
    v, _ = _verdict("no_exploration_noise", _runs(3, episodes=[900] * 3, window=2), _evals(BELOW), ROW, base,
                    _evals(CONTROL_ROSE, prefix="b"), rises, base_episodes=control)
    assert v == "evaluations: confirmed, training average: refuted"


def test_a_never_is_read_at_any_budget_so_a_by_episode_is_refused(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text(MADE_UP.replace("threshold: -200, holds: none}", "threshold: -200, holds: none, by_episode: 3}"))
    with pytest.raises(AnalysisError) as e:
        read_claims(path)
    assert str(e.value) == (f"{path}: claims[1].checks[0].by_episode = 3: absent: a never (holds: none) is refuted "
                            "by any run at any budget, and read against the file's horizon")


def test_a_never_on_solving_in_training_reads_its_control_too(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text(MADE_UP.replace("- {measure: eval_reached, threshold: -200, holds: none}",
                                    "- {measure: solved_in_training, holds: none}"))
    claims = read_claims(path)
    mine, control = _runs(3, episodes=[10] * 3), _runs(3, prefix="b", solved=[4, 5, NAN])  # 2 of 3 by episode 5
    v, counts = evaluate(claims, claim_of(claims, "slow"), _ev(mine), _ev(control), _ev(control))
    assert v == "confirmed" and "control baseline: 2 of 3 reached it by episode 5" in counts
    control = _runs(3, prefix="b", solved=[4, 6, NAN])
    v, _ = evaluate(claims, claim_of(claims, "slow"), _ev(mine), _ev(control), _ev(control))
    assert v == "not refuted at this budget"


def test_a_never_without_a_horizon_or_control_is_refused(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text(MADE_UP.replace("horizon: 5\n", ""))
    with pytest.raises(AnalysisError) as e:
        read_claims(path)
    assert str(e.value) == (f"{path}: claims[1].checks[0].holds = 'none': a never needs the file's horizon (training "
                            "episodes) and control (the configuration that must rise within it)")


# -- "learns" (holds: majority) ------------------------------------------------------------------------------

@pytest.mark.parametrize("means, episodes, expected", [
    ([5.0, 0.0, -1.0], [400] * 3, "confirmed"),  # 2 of 3 > half (0.0 counts as reaching 0)
    ([5.0, -0.1, -1.0], [900] * 3, "not seen"),  # 1 of 3, every run past the horizon
    ([5.0, -0.1, -1.0], [900, 900, 849], "not yet at this budget"),  # one run short of it
    ([5.0, -0.1, -1.0], [900, 900, 850], "not seen"),  # at the horizon is past it
])
def test_learns_needs_more_than_half_and_reads_not_yet_short_of_the_horizon(means, episodes, expected):
    evals = _evals([[(5000, 10, m)] for m in means])
    v, _ = _verdict("policy_delay_3", _runs(3, episodes=episodes), evals)
    assert v.startswith(f"learns: {expected}, ")


def test_half_is_not_a_majority():
    evals = _evals([[(5000, 10, m)] for m in (5.0, 1.0, -1.0, -2.0)])
    assert _verdict("policy_delay_3", _runs(4, episodes=[900] * 4), evals)[0].startswith("learns: not seen")


# -- several dips, against the baseline's ------------------------------------------------------------------------

@pytest.mark.parametrize("mine, base, expected, text", [
    ([3, 4, 5], [1, 1, 1], "confirmed", "4.0 dips a run against the baseline's 1.0 (difference 3.0 [2.0, 4.0])"),
    ([0, 0, 1], [7, 8, 8], "refuted (fewer)", "0.3 dips a run against the baseline's 7.7"),
    ([2, 2, 2], [2, 2, 2], "inconclusive", "2.0 dips a run against the baseline's 2.0 (difference 0.0 [0.0, 0.0])"),
    ([1, 1, 2], [1, 1, 1], "inconclusive", "(difference 0.3 [0.0, 1.0])"),  # the interval touches 0: not above it
    ([3, 4], [1, 1, 1], "inconclusive (fewer than 3 runs)", "3.5 dips a run"),
    ([3, 4, 5], [1, 1], "inconclusive (fewer than 3 runs)", "against the baseline's 1.0"),  # the baseline's n
])
def test_several_dips_is_a_difference_to_the_baselines_dips(mine, base, expected, text):
    evals = _evals([[(5000, 10, 5.0)]] * len(mine))
    v, counts = _verdict("policy_delay_3", _runs(len(mine), dips=mine), evals, ROW,
                         _runs(len(base), dips=base, prefix="b"), _evals([[(5000, 10, 5.0)]] * len(base), "b"))
    assert v.endswith(f"several dips: {expected}")
    assert text in counts


def test_several_dips_without_a_baseline_is_inconclusive():
    v, counts = _verdict("policy_delay_3", _runs(3, dips=[5, 5, 5]), _evals([[(5000, 10, 5.0)]] * 3))
    assert v.endswith("several dips: inconclusive") and "no baseline to compare with" in counts



@pytest.mark.parametrize("dips, at_least, expected, text", [
    ([1, 2, 3], 2, "confirmed", "2.0 dips a run"),  # the mean count a run, 2.0, reaches 2: at_least is >=
    ([1, 2, 3], 2.5, "not seen", "2.0 dips a run"),
    ([0, 0, 1], 0.3, "confirmed", "0.3 dips a run"),  # 1/3 >= 0.3
])
def test_a_dips_check_is_confirmed_at_the_mean_count_a_run_given(tmp_path, dips, at_least, expected, text):
    """The dips measure (no baseline: a count of the configuration's own), confirmed where the mean count of dips
    a run reaches at_least, else not seen; its evidence is that mean."""
    claims = tmp_path / "dips.yaml"
    claims.write_text(f"studies: [s]\nenv: Pendulum-v1\nhorizon: 5\ncontrol: baseline\nclaims:\n"
                      f"  - configuration: bumpy\n    words: dips a run\n    checks:\n"
                      f"      - {{measure: dips, at_least: {at_least}}}\n")
    v, counts = _verdict("bumpy", _runs(3, dips=dips), _evals([[(5000, 10, 5.0)]] * 3), claims=read_claims(claims))
    assert v == expected and counts.startswith(text)

def test_a_dip_is_counted_from_the_first_evaluation_above_zero():
    """Best so far minus more than 100: -300 after -150 is 150 below, but before any evaluation above 0; 0.0 is
    not above 0; after 10.0, -90.0 is exactly 100 below (not a dip) and -90.1 is one."""
    assert dips([-150.0, -300.0, 0.0, -150.0]) == 0
    assert dips([-100.0, -250.0, 10.0]) == 0  # -250 is 150 below -100, but before the first evaluation above 0
    assert dips([10.0, -90.0]) == 0 and dips([10.0, -90.1]) == 1
    # From 1.0: -99.0 is exactly 100 below (no), -100.0 is 101 below (a dip); from 50.0: -50.0 no, -51.0 a dip.
    assert dips([-150.0, 1.0, -99.0, -100.0, 50.0, -50.0, -51.0]) == 2


# -- the comparisons with the baseline -------------------------------------------------------------------------

@pytest.mark.parametrize("lo, hi, word", [(10.0, 50.0, "confirmed"), (-5.0, 30.0, "inconclusive"),
                                          (0.0, 30.0, "inconclusive"), (0.01, 30.0, "confirmed"),
                                          (-50.0, -1.0, "refuted (lower)"), (-50.0, 0.0, "inconclusive")])
def test_slightly_higher_only_where_the_interval_excludes_zero(lo, hi, word):
    row = pd.Series({**ROW, "iqm_diff_vs_baseline": (lo + hi) / 2, "iqm_diff_lo": lo, "iqm_diff_hi": hi})
    evals = _evals([[(5000, 10, 1.0)]] * 3)
    v, counts = _verdict("policy_delay_1", _runs(3, dips=[2, 2, 2]), evals, row, _runs(3, prefix="b"),
                         _evals([[(5000, 10, 1.0)]] * 3, prefix="b"))
    assert v.split(", ")[2] == f"slightly higher: {word}"
    # Three runs a side: the IQM trims none, so the difference is the means' and says so.
    assert f"mean - baseline {(lo + hi) / 2:.1f} [{lo:.1f}, {hi:.1f}]" in counts


def test_higher_or_lower_needs_min_runs_of_each():
    """One run against one baseline: the 'interval' is a single point and excludes 0 trivially; no verdict."""
    row = pd.Series({**ROW, "iqm_diff_vs_baseline": -61.7, "iqm_diff_lo": -61.7, "iqm_diff_hi": -61.7})
    ev = _evals([[(5000, 10, -1.0)]] * 3)
    for n, base_n, expected in [(1, 1, "inconclusive (fewer than 3 runs)"), (3, 2, "inconclusive (fewer than 3 runs)"),
                                (2, 3, "inconclusive (fewer than 3 runs)"), (3, 3, "refuted (lower)")]:
        v, _ = _verdict("policy_delay_1", _runs(n), ev, row, _runs(base_n, prefix="b"), ev.iloc[0:0])
        assert f"slightly higher: {expected}" in v


def test_at_times_faster_counts_runs_before_the_baselines_median_first():
    base = _evals([[(50_000, 100, 3.0)], [(100_000, 200, 1.0)], [(150_000, 300, 9.0)]], prefix="b")  # median 100k
    mine = _evals([[(90_000, 150, 2.0)], [(200_000, 400, 1.0)], [(100_000, 200, -1.0)]])  # 90k, 200k, never
    v, counts = _verdict("policy_delay_1", _runs(3), mine, ROW, _runs(3, prefix="b"), base)
    assert "at times faster: confirmed" in v
    assert "1 of 3 first evaluated >= 0 before the baseline's median 100k (here: 90k, 200k)" in counts
    at_median = mine.assign(global_step=[100_000, 200_000, 100_000])  # at the median is not before it
    assert "at times faster: not seen" in _verdict("policy_delay_1", _runs(3), at_median, ROW,
                                                   _runs(3, prefix="b"), base)[0]
    just_before = mine.assign(global_step=[99_999, 200_000, 100_000])
    assert "at times faster: confirmed" in _verdict("policy_delay_1", _runs(3), just_before, ROW,
                                                    _runs(3, prefix="b"), base)[0]


def test_at_times_faster_reads_an_evaluation_at_the_threshold_as_reached(tmp_path):
    """An evaluation exactly at the threshold (0.0 against 0) reaches it: the baseline's runs first reach 0 at 50k,
    120k and 150k (median 120k); this configuration's at 110k (its 0.0) and 130k, the third never (-0.1): 1 of 3
    before 120k. A baseline that never reached it, or none at all, leaves the check inconclusive. threshold: solved
    is the runs' own solve threshold (300 here)."""
    base = _evals([[(50_000, 100, 0.0)], [(100_000, 200, -0.5), (120_000, 240, 0.0)], [(150_000, 300, 9.0)]], "b")
    mine = _evals([[(110_000, 220, 0.0)], [(130_000, 260, 5.0)], [(100_000, 200, -0.1)]])
    v, counts = _verdict("policy_delay_1", _runs(3), mine, ROW, _runs(3, prefix="b"), base)
    assert "at times faster: confirmed" in v
    assert "1 of 3 first evaluated >= 0 before the baseline's median 120k (here: 110k, 130k)" in counts
    late = mine.assign(eval_mean=[-1.0, -5.0, -0.1])  # none of them reached 0
    v, counts = _verdict("policy_delay_1", _runs(3), late, ROW, _runs(3, prefix="b"), base)
    assert "at times faster: not seen" in v
    assert "0 of 3 first evaluated >= 0 before the baseline's median 120k (here: none)" in counts
    never = base.assign(eval_mean=-1.0)
    for base_runs, base_evals in ((_runs(3, prefix="b"), never), (None, None)):
        v, counts = _verdict("policy_delay_1", _runs(3), mine, ROW, base_runs, base_evals)
        assert "at times faster: inconclusive" in v and "no baseline run evaluated >= 0" in counts
    claims = tmp_path / "solved.yaml"
    claims.write_text("studies: [s]\nenv: Pendulum-v1\nhorizon: 5\ncontrol: baseline\nclaims:\n"
                      "  - configuration: quick\n    words: faster\n    checks:\n"
                      "      - {measure: earlier_than_baseline, threshold: solved, holds: any}\n")
    solved = mine.assign(eval_mean=[300.0, 250.0, 299.9])  # 300 at 110k: before the baseline's 120k
    at_300 = base.assign(eval_mean=[300.0, 299.0, 300.0, 300.0])  # first at 50k, 120k, 150k
    v, counts = _verdict("quick", _runs(3), solved, ROW, _runs(3, prefix="b"), at_300, claims=read_claims(claims))
    assert v == "confirmed"
    assert counts.startswith("1 of 3 first evaluated >= 300 before the baseline's median 120k (here: 110k)")


@pytest.mark.parametrize("mine, base, expected, diff", [
    ([10.0, 12.0, 14.0], [-5.0, -4.0, -6.0], "confirmed", "17.0"),  # every resample lies in [14, 20]
    ([0.0, 5.0, -5.0], [-1.0, 1.0, 0.0], "inconclusive", "0.0"),
    ([-10.0, -12.0, -14.0], [5.0, 4.0, 6.0], "refuted (lower)", "-17.0"),
    ([10.0, 12.0], [-5.0, -4.0, -6.0], "inconclusive (fewer than 3 runs)", "16.0"),
])
def test_overestimation_is_the_value_bias_difference_to_the_baseline(mine, base, expected, diff):
    """The TD3 paper's rows without clipped double Q: their value bias against the baseline's, by interval."""
    td3 = read_claims(REPO / "sweeps" / "claims" / "td3_paper.yaml")
    runs = _runs(len(mine)).assign(value_bias=mine)
    base_runs = _runs(len(base), prefix="b").assign(value_bias=base)
    v, counts = _verdict("single_critic", runs, _evals([[(5000, 10, 1.0)]] * len(mine)), ROW, base_runs,
                         _evals([[(5000, 10, 1.0)]] * len(base), prefix="b"), claims=td3)
    assert v.split(", ")[-1] == f"overestimates: {expected}"
    assert f"(difference {diff} [" in counts


def test_overestimation_names_both_value_biases_and_the_interval_of_their_difference():
    """Runs alike on each side: every resample's difference of means is 12 - (-5) = 17, so the interval is [17, 17];
    the words give each side's mean value bias, the difference and that interval."""
    td3 = read_claims(REPO / "sweeps" / "claims" / "td3_paper.yaml")
    v, counts = _verdict("single_critic", _runs(3).assign(value_bias=12.0), _evals([[(5000, 10, 1.0)]] * 3), ROW,
                         _runs(3, prefix="b").assign(value_bias=-5.0), _evals([[(5000, 10, 1.0)]] * 3, prefix="b"),
                         claims=td3)
    assert v.split(", ")[-1] == "overestimates: confirmed"
    assert "; value bias 12.0 against the baseline's -5.0 (difference 17.0 [17.0, 17.0]);" in f"; {counts};"


@pytest.mark.parametrize("mine, base", [
    ([10.0, 12.0, 14.0], None),  # no baseline run at all
    ([10.0, 12.0, 14.0], [NAN, NAN, NAN]),  # baseline runs that logged no value bias (no losses.csv)
    ([NAN, NAN, NAN], [-5.0, -4.0, -6.0]),  # and the configuration's own
])
def test_overestimation_without_a_value_bias_on_either_side_is_inconclusive(mine, base):
    """value_bias_vs_baseline needs a value bias on both sides: a side with none (no runs, or NaNs only, which
    are dropped) is inconclusive, saying why, not a difference to nothing."""
    td3 = read_claims(REPO / "sweeps" / "claims" / "td3_paper.yaml")
    runs = _runs(len(mine)).assign(value_bias=mine)
    base_runs = None if base is None else _runs(len(base), prefix="b").assign(value_bias=base)
    v, counts = _verdict("single_critic", runs, _evals([[(5000, 10, 1.0)]] * len(mine)), ROW, base_runs,
                         None if base is None else _evals([[(5000, 10, 1.0)]] * len(base), prefix="b"), claims=td3)
    assert v.split(", ")[-1] == "overestimates: inconclusive"
    assert "; no baseline value bias to compare with; " in counts  # the reason whole, between its neighbours


def test_the_baseline_headline_counts_evaluations_and_the_training_average_by_episode_850():
    """Three parts: an evaluation mean >= 300, an evaluation whose every episode is >= 300 (its min), and the
    100-episode training average at 300, each by episode 850."""
    evals = _evals([[(1, 700, 305.0), (2, 900, 200.0)], [(1, 840, 250.0), (2, 860, 315.0)]])
    assert reached(evals, 300.0, 850) == {"r0"}  # r0 at episode 700; r1 only at 860, past 850
    assert reached(evals, 300.0, 850, of="min") == set()  # r0's worst episode then: 305 - 10 < 300
    assert reached(evals, 305.0, 700) == {"r0"} and reached(evals, 305.0, 699) == set()  # both bounds inclusive
    v, counts = _verdict("baseline", _runs(2, episodes=[900, 600], solved=[800, NAN]), evals)
    assert v == ("average test score: inconclusive at this budget, every test episode: inconclusive at this "
                 "budget, training average: inconclusive at this budget")  # one run stopped at episode 600
    assert counts.startswith("1 of 2 evaluated >= 300 by episode 850; episodes run 600-900; 0 of 2 had every "
                             "evaluation episode >= 300 by episode 850; 1 of 2 reached a "
                             "100-episode training average of 300 by episode 850 (first at episode 800)")
    v, _ = _verdict("baseline", _runs(2, episodes=[900, 1000], solved=[800, 860]), evals)
    assert v == "average test score: refuted, every test episode: refuted, training average: refuted"
    # A run that trained exactly 850 episodes is past the episode named: still refuted, not "inconclusive".
    v, _ = _verdict("baseline", _runs(2, episodes=[850, 1000], solved=[800, 860]), evals)
    assert v == "average test score: refuted, every test episode: refuted, training average: refuted"
    both = evals.assign(eval_mean=[305.0, 200.0, 315.0, 250.0])  # r1 at 315 by episode 840
    both = both.assign(eval_min=both["eval_mean"] - 10.0)  # r1's worst episode 305, r0's 295
    v, _ = _verdict("baseline", _runs(2, episodes=[900, 1000], solved=[800, 850]), both)
    assert v == "average test score: confirmed, every test episode: refuted, training average: confirmed"
    # threshold: solved is the runs' own solve threshold.
    assert _verdict("baseline", _runs(2, threshold=250.0), evals)[1].startswith("2 of 2 evaluated >= 250")


# -- small n: the IQM of fewer than 4 runs is their mean -------------------------------------------------------

def test_threshold_solved_over_runs_of_two_solve_thresholds_is_refused_naming_both():
    """threshold: solved is the runs' one solve threshold; runs of 300 and 200 have none, and the error says so."""
    runs = pd.concat([_runs(2), _runs(1, threshold=200.0, prefix="b")], ignore_index=True)
    with pytest.raises(AnalysisError, match=r"^threshold: solved, but these runs have 2 solve thresholds "
                                            r"\(300, 200\)$"):
        _verdict("baseline", runs, _evals([[(5000, 10, 1.0)]] * 3))


def test_threshold_solved_over_runs_that_record_no_solve_threshold_is_refused_saying_none_was_recorded():
    """Runs whose env has no solve threshold (gymnasium's reward_threshold is None for many tasks) leave the column
    empty: threshold: solved then has nothing to read, and the error says none was recorded."""
    with pytest.raises(AnalysisError, match=r"^threshold: solved, but these runs have 0 solve thresholds "
                                            r"\(none recorded\)$"):
        _verdict("baseline", _runs(2, threshold=NAN), _evals([[(5000, 10, 1.0)]] * 2))

def test_solving_in_training_lists_the_first_episodes_and_joins_a_nevers_notes(tmp_path):
    """solved_in_training with no episode named: 2 of 3 runs reached the 100-episode training average of 300, first
    at episodes 500 and 300, listed in order, and no "by episode". A never's count comes first, then its notes, each
    joined by "; "."""
    path = tmp_path / "c.yaml"
    path.write_text(MADE_UP.replace("- {measure: dips, at_least: 1}",
                                    "- {measure: solved_in_training, holds: majority}")
                    .replace("- {measure: eval_reached, threshold: -200, holds: none}",
                             "- {measure: solved_in_training, holds: none}"))
    claims = read_claims(path)
    assert evaluate(claims, claim_of(claims, "absent"), _ev(_runs(3, solved=[500, NAN, 300])), None, None) == (
        "confirmed", "2 of 3 reached a 100-episode training average of 300 (first at episode 300, 500)")
    control = _runs(3, prefix="b", solved=[4, 5, NAN])
    assert evaluate(claims, claim_of(claims, "slow"), _ev(_runs(3, episodes=[10] * 3)), _ev(control),
                    _ev(control)) == (
        "confirmed", "0 of 3 reached a 100-episode training average of 300; episodes run 10 of the horizon's 5; "
                     "control baseline: 2 of 3 reached it by episode 5")


def test_slightly_higher_without_a_difference_to_the_baseline_is_inconclusive():
    """No baseline, so the summary row has no difference (NaN), or no summary row at all: inconclusive, and the
    counts say why."""
    for row in (ROW, None):
        v, counts = _verdict("policy_delay_1", _runs(3, dips=[2, 2, 2]), _evals([[(5000, 10, 1.0)]] * 3), row)
        assert v.split(", ")[2] == "slightly higher: inconclusive"
        assert "; no baseline to compare with; " in counts


def test_a_configuration_without_a_completed_run_has_no_verdict_and_no_counts():
    assert evaluate(SEED, claim_of(SEED, "baseline"), _ev(_runs(0))) == ("no completed run", "")


def test_a_claims_files_min_runs_is_the_runs_a_comparison_needs(tmp_path):
    """min_runs: 2 in the file: two runs a side compare (higher: confirmed, the interval [10, 50] above 0); by
    default (3) the same two are too few."""
    claims = tmp_path / "two.yaml"
    text = ("studies: [s]\nenv: Pendulum-v1\nmin_runs: 2\nclaims:\n  - configuration: quick\n    words: higher\n"
            "    checks:\n      - {measure: final_vs_baseline, direction: higher}\n")
    claims.write_text(text)
    row = pd.Series({**ROW, "iqm_diff_vs_baseline": 30.0, "iqm_diff_lo": 10.0, "iqm_diff_hi": 50.0})
    mine, base = _evals([[(5000, 10, 1.0)]] * 2), _evals([[(5000, 10, 1.0)]] * 2, "b")
    judged = {}
    for rule, file in (("min_runs 2", text), ("default", text.replace("min_runs: 2\n", ""))):
        claims.write_text(file)
        judged[rule] = _verdict("quick", _runs(2), mine, row, _runs(2, prefix="b"), base, claims=read_claims(claims))[0]
    assert judged == {"min_runs 2": "confirmed", "default": "inconclusive (fewer than 3 runs)"}


def test_the_training_average_by_an_episode_counts_runs_that_reached_it_then(tmp_path):
    """train_reached, threshold 0 by episode 3, every run (holds: all), on 2-episode windows (full ones only): run
    0's returns -10, 10 average 0.0 at episode 2; run 1's -10, -10, 5, 20 first reach it at episode 4, past 3; run
    2's -10, -10, 10, 10 at episode 3, at the episode named: 2 of 3, refuted. With run 2 on a 3-episode window
    (-3.3 at 3, 3.3 at 4) the runs have no one window: 1 of 3 on a "solve-window" average. Learns (majority) not
    seen past the horizon says its count alone."""
    claims = tmp_path / "c.yaml"
    claims.write_text("studies: [s]\nenv: Pendulum-v1\nclaims:\n  - configuration: quick\n    words: w\n"
                      "    checks:\n      - {measure: train_reached, threshold: 0, by_episode: 3, holds: all}\n")
    episodes = _episodes([[-10.0, 10.0, 10.0, 10.0], [-10.0, -10.0, 5.0, 20.0], [-10.0, -10.0, 10.0, 10.0]])
    runs = _runs(3, window=2)
    v, counts = _verdict("quick", runs, _evals([]), None, episodes=episodes, claims=read_claims(claims))
    assert (v, counts) == ("refuted", "2 of 3 reached a 2-episode training average >= 0 by episode 3")
    v, counts = _verdict("quick", runs.assign(solve_window=[2, 2, 3]), _evals([]), None, episodes=episodes,
                         claims=read_claims(claims))
    assert (v, counts) == ("refuted", "1 of 3 reached a solve-window training average >= 0 by episode 3")
    learns = tmp_path / "learns.yaml"
    learns.write_text("studies: [s]\nenv: Pendulum-v1\nhorizon: 5\ncontrol: baseline\nclaims:\n"
                      "  - configuration: quick\n    words: w\n    checks:\n"
                      "      - {measure: eval_reached, threshold: 0, holds: majority}\n")
    evals = _evals([[(5000, 10, m)] for m in (5.0, -0.1, -1.0)])
    assert _verdict("quick", _runs(3), evals, None, claims=read_claims(learns)) == ("not seen", "1 of 3 evaluated >= 0")


def test_the_iqm_trims_from_four_runs_on():
    assert [iqm_trims(n) for n in (1, 2, 3, 4, 5, 8)] == [False, False, False, True, True, True]
    assert iqm([1.0, 2.0, 9.0]) == pytest.approx(4.0)  # n = 3: nothing trimmed, the mean
    assert iqm([1.0, 2.0, 3.0, 10.0]) == pytest.approx(2.5)  # n = 4: the middle two; the mean is 4.0
    assert iqm([1.0, 2.0, 3.0, 4.0, 100.0]) == pytest.approx(3.0)  # n = 5: one trimmed from each end


def test_counts_name_the_mean_below_four_runs_and_the_iqm_from_four():
    evals = _evals([[(5000, 10, 5.0)]] * 4)
    assert _verdict("policy_delay_3", _runs(3), evals.iloc[:3])[1].endswith("; mean 100.0 [50.0, 150.0]")
    assert _verdict("policy_delay_3", _runs(4), evals)[1].endswith("; IQM 100.0 [50.0, 150.0]")


def test_outcomes_of_a_run_built_by_hand():
    """Ten episodes: the last 20% are episodes 9 and 10; then the last half (walk_return 200)."""
    ep = pd.DataFrame({"episode": range(1, 11),
                       "terminated": [1, 1, 0, 0, 1, 1, 0, 1, 1, 0],
                       "return": [-120.0, 250.0, -30.0, 15.0, 180.0, 300.0, -50.0, 240.0, 210.0, 40.0]})
    o = outcomes(ep, 200.0)
    assert o == {"outcome_episodes": 2, "walks": 0.5, "falls": 0.0, "stands": 0.0, "times_out": 0.5}
    o = outcomes(ep, 200.0, last_frac=0.5)  # episodes 6-10: walk 300, stand -50, walk 240, walk 210, out 40
    assert o == {"outcome_episodes": 5, "walks": 0.6, "falls": 0.0, "stands": 0.2, "times_out": 0.2}
    o = outcomes(ep, 245.0, last_frac=1.0)  # 250 and 300 walk; -120, 180, 240, 210 fall; -30, -50 stand
    assert (o["walks"], o["falls"], o["stands"], o["times_out"]) == (0.2, 0.4, 0.2, 0.2)
    no_rule = outcomes(ep, None, last_frac=1.0)
    assert np.isnan(no_rule["walks"]) and np.isnan(no_rule["falls"]) and no_rule["stands"] == 0.2


def test_outcome_classes_at_their_boundaries():
    """A terminated return exactly at walk_return walks, one just below falls; a time-limit cut at exactly 0 times
    out, one just below stands."""
    ep = pd.DataFrame({"episode": [1, 2, 3, 4], "terminated": [1, 1, 0, 0], "return": [200.0, 199.99, 0.0, -0.01]})
    for i, expected in enumerate(["walks", "falls", "times_out", "stands"]):
        o = outcomes(ep.iloc[[i]], 200.0, last_frac=1.0)
        assert {k for k in ("walks", "falls", "stands", "times_out") if o[k] == 1.0} == {expected}, i


def test_a_made_up_claims_file_on_a_small_study_is_checked_by_hand(tmp_path):
    root, claims = made_up_study(tmp_path)
    out = tmp_path / "report"
    r = td3lab("report", str(root), "--out", str(out), "--claims", str(claims))
    assert r.returncode == 0, r.stderr
    md = (out / "summary.md").read_text()
    lines = [ln for ln in md.split("### The study's claims")[1].split("\n\n")[1].splitlines()]
    # quick: both seeds evaluated >= -200 (-190 at 1200; -199 at 600); slow: -200 at 1200 counts as reaching it.
    assert lines[0].startswith("- **quick** (the study: reaches -200 in every seed): **confirmed** (2 of 2 "
                               "evaluated >= -200; mean -197.5 [-205.0, -190.0]; n=2)")
    assert lines[1].startswith("- **slow** (the study: never reaches -200): **refuted** (1 of 1 evaluated >= -200;")
    assert len(lines) == 2  # absent, neither run nor swept, is not answered but named
    assert "\nNot run here: absent (claims of made_up.yaml).\n" in md
    assert "claims from made_up.yaml" in md
    runs = pd.read_csv(out / "summary_runs.csv").set_index(["configuration", "seed"])
    # quick seed 0's last 20% of 6 episodes is 2 episodes: episode 5 (cut at -95) and 6 (terminated at -140).
    assert runs.loc[("quick", 0), ["outcome_episodes", "walks", "falls", "stands", "times_out"]].tolist() == \
        [2, 0.5, 0.0, 0.5, 0.0]
    assert runs.loc[("slow", 0), "stands"] == 1.0 and runs.loc[("slow", 0), "falls"] == 0.0


def test_claims_files_are_found_by_their_study(tmp_path):
    root, claims = made_up_study(tmp_path)
    found = find_claims(["s"], claims.parent)
    assert [c.path.name for c in found] == ["made_up.yaml"] and found[0].env == "Pendulum-v1"
    assert [c.configuration for c in found[0].claims] == ["quick", "slow", "absent"]
    assert find_claims(["other"], claims.parent) == []
    assert [c.path.name for c in find_claims(["ablation_seed_study"])] == ["seed_study.yaml"]  # the shipped ones
    assert [c.path.name for c in find_claims(["ablation"])] == ["seed_study.yaml", "td3_paper.yaml"]
    assert [c.path.name for c in find_claims(["ablation", "ablation_seed_study"], every=True)] == ["seed_study.yaml"]
    # every=False: a file listing any of the studies (not_a_study is listed by none); every=True: a file listing
    # all of them, its own list exactly included
    assert [c.path.name for c in find_claims(["ablation", "not_a_study"])] == ["seed_study.yaml", "td3_paper.yaml"]
    assert [c.path.name for c in find_claims(SEED.studies, every=True)] == ["seed_study.yaml"]
    summary, table = summarize(load_runs(root), n_boot=50)
    assert table["walks"].isna().all()  # no walk_return given: terminations not told apart


def test_two_claims_files_are_two_sections_of_the_report(tmp_path):
    root, claims = made_up_study(tmp_path)
    second = tmp_path / "second.yaml"
    second.write_text(MADE_UP.replace("claims:", "title: A second look\nclaims:"))
    out = tmp_path / "report"
    r = td3lab("report", str(root), "--out", str(out), "--claims", str(claims), "--claims", str(second))
    assert r.returncode == 0, r.stderr
    md = (out / "summary.md").read_text()
    assert md.count("- **quick** (the study: reaches -200 in every seed)") == 2
    assert "### The study's claims, against these runs\n" in md and "### A second look\n" in md


def test_claims_files_give_each_env_one_walk_return(tmp_path):
    """walk_returns: each env's walk_return from the files that give one; two files that disagree are an error
    naming both values; a file without one gives none and the files after it still give theirs."""
    claims, second = tmp_path / "made_up.yaml", tmp_path / "second.yaml"
    claims.write_text(MADE_UP)
    assert walk_returns([read_claims(claims), read_claims(claims)]) == {"Pendulum-v1": -150}
    second.write_text(MADE_UP.replace("walk_return: -150", "walk_return: -100"))
    with pytest.raises(AnalysisError) as e:
        walk_returns([read_claims(claims), read_claims(second)])
    assert str(e.value) == (f"{second}: outcomes.walk_return = -100.0: another claims file for Pendulum-v1 gives "
                            "-150.0; give the env one walk_return")
    # a file without a walk_return gives none, and the files after it still give theirs
    second.write_text(MADE_UP.replace("outcomes: {walk_return: -150}\n", ""))
    assert read_claims(second).walk_return is None
    assert walk_returns([read_claims(second), read_claims(claims)]) == {"Pendulum-v1": -150}


def test_a_claims_files_rules_name_its_horizon_its_control_and_the_runs_a_comparison_needs(tmp_path):
    """The seed study's rules caption: a never against its control (baseline) past its horizon of 850 episodes,
    and, since its dips and score checks compare with the baseline, the 3 runs each a comparison needs. A file of
    count checks alone (MADE_UP: horizon 5) says nothing of a comparison."""
    from td3lab.analysis.claims import rules

    text = rules(SEED)
    assert "past the horizon of 850 episodes and the control (baseline) did within it" in text
    assert text.endswith("; a comparison with the baseline needs at least 3 runs of each.")
    (tmp_path / "made_up.yaml").write_text(MADE_UP.replace("control: baseline", "control: slow"))
    made_up = rules(read_claims(tmp_path / "made_up.yaml"))
    assert "past the horizon of 5 episodes and the control (slow) did within it" in made_up
    assert "comparison" not in made_up and made_up.endswith("; dips is confirmed at the mean count a run given, else "
                                                           "not seen.")  # its last rule, and nothing after it


CHECK_0, DIPS = "claims[0].checks[0]", "claims[2].checks[0]"  # MADE_UP's first check (eval_reached), its dips check


@pytest.mark.parametrize("edit, field, value, allowed", [
    (("measure: dips", "measure: dipz"), f"{DIPS}.measure", "'dipz'",
     "one of eval_reached, train_reached, solved_in_training, dips, dips_vs_baseline, final_vs_baseline, "
     "value_bias_vs_baseline, earlier_than_baseline"),
    (("horizon: 5", "horizon: 0"), "horizon", "0", "an integer >= 1 (training episodes)"),
    (("control: baseline", "control: ''"), "control", "''",
     "a configuration's name (the positive control of a never)"),
    (("holds: none", "holds: never"), "claims[1].checks[0].holds", "'never'", "one of none, all, majority"),
    (("threshold: -200, holds: all", "threshold: high, holds: all"), f"{CHECK_0}.threshold", "'high'",
     "a finite number or 'solved'"),
    (("at_least: 1", "at_least: 1, direction: up"), f"{DIPS}.direction", "'up'",
     "not a field of dips (its fields: at_least, label)"),
    (("holds: all}", "holds: all, at_least: 2}"), f"{CHECK_0}.at_least", "2",
     "not a field of eval_reached (its fields: by_episode, holds, label, of, threshold)"),
    (("- {measure: dips, at_least: 1}", "- dips"), DIPS, "'dips'", "a mapping with a measure and its rule"),
    (("{measure: dips, at_least: 1}", "{measure: dips}"), f"{DIPS}.at_least", "None", "dips needs it"),
    (("holds: all}", "holds: all, by_episode: 0}"), f"{CHECK_0}.by_episode", "0", "an integer >= 1"),
    (("holds: all}", "holds: all, by_episode: true}"), f"{CHECK_0}.by_episode", "True", "an integer >= 1"),
    (("holds: all}", "holds: all, by_episode: 1.5}"), f"{CHECK_0}.by_episode", "1.5", "an integer >= 1"),
    (("holds: all}", "holds: all, of: max}"), f"{CHECK_0}.of", "'max'", "mean or min (of an evaluation's episodes)"),
    (("studies: [s]", "studies: []"), "studies", "[]", "a non-empty list of study names"),
    (("walk_return: -150", "walk_retrun: -150"), "outcomes", "{'walk_retrun': -150}",
     "a mapping with walk_return (a number) or nothing"),
    (("at_least: 1", "at_least: lots"), f"{DIPS}.at_least", "'lots'", "a finite number"),  # no 'solved' here
    (("studies: [s]", "studies: [s]\nzeta: 1\nalpha: 2"), "alpha", "2",  # the first unknown field by name
     "not a field (fields: title, source, studies, env, outcomes, min_runs, horizon, control, claims)"),
    (("studies: [s]", "title: ''\nstudies: [s]"), "title", "''",
     "one line of text, the heading of the claims' section"),
    (("studies: [s]", "source: 7\nstudies: [s]"), "source", "7",
     "one line of text, who made the claims, as a claim line names them"),
    (("studies: [s]", "title: \"a\\nb\"\nstudies: [s]"), "title", "'a\\nb'",
     "one line of text, the heading of the claims' section"),
    (("studies: [s]", "title: 5\nstudies: [s]"), "title", "5", "one line of text, the heading of the claims' section"),
    (("studies: [s]", "studies: [s, '']"), "studies", "['s', '']", "a non-empty list of study names"),
    (("env: Pendulum-v1", "env: ''"), "env", "''", "an env id, e.g. BipedalWalker-v3"),
    (("walk_return: -150", "walk_return: far"), "outcomes.walk_return", "'far'", "a finite number"),
    (("studies: [s]", "min_runs: 1\nstudies: [s]"), "min_runs", "1", "an integer >= 2"),
    (("studies: [s]", "min_runs: 2.5\nstudies: [s]"), "min_runs", "2.5", "an integer >= 2"),
    (("studies: [s]", "min_runs: '3'\nstudies: [s]"), "min_runs", "'3'", "an integer >= 2"),
    (("horizon: 5", "horizon: 2.5"), "horizon", "2.5", "an integer >= 1 (training episodes)"),
    (("checks:\n      - {measure: dips, at_least: 1}", "checks: []"), "claims[2].checks", "[]",
     "a non-empty list of checks"),
    (("- {measure: dips, at_least: 1}",
      "- {measure: dips, at_least: 1}\n      - {measure: dips, at_least: 2, label: b}"),
     "claims[2].checks[0].label", "None", "a claim of several checks labels each"),
    (("configuration: slow", "configuration: quick"), "claims[1].configuration", "'quick'",
     "one claim a configuration (it is listed twice)"),
    (("configuration: slow", "configuration: ''"), "claims[1].configuration", "''", "an ablation name"),
    (("words: never reaches -200", "words: ' '"), "claims[1].words", "' '", "the study's own words, as text"),
    (("- configuration: absent\n    words: not run here\n", "- configuration: absent\n    words: not run here\n"
      "    note: x\n"), "claims[2]", "{'configuration': 'absent', 'words': 'not run here', 'note': 'x', 'checks': "
     "[{'measure': 'dips', 'at_least': 1}]}", "a mapping with configuration, words and checks only"),
    (("- configuration: absent\n    words: not run here\n    checks:\n      - {measure: dips, at_least: 1}\n",
      "- just a line\n"), "claims[2]", "'just a line'", "a mapping with configuration, words and checks only"),
    (("{measure: dips, at_least: 1}", "{measure: dips_vs_baseline, direction: up}"), f"{DIPS}.direction", "'up'",
     "more or fewer"),
])
def test_a_bad_claims_file_names_the_field_the_value_and_what_is_allowed(tmp_path, edit, field, value, allowed):
    """The whole message, word for word: the file, the field's path in it, the value as given and what is allowed."""
    claims = tmp_path / "made_up.yaml"
    claims.write_text(MADE_UP.replace(*edit))
    with pytest.raises(AnalysisError) as e:
        read_claims(claims)
    assert str(e.value) == f"{claims}: {field} = {value}: {allowed}"


def test_a_checks_by_episode_is_an_episode_count_from_one_and_its_other_fields_are_kept(tmp_path):
    """by_episode 1 is the smallest allowed (0 is refused above); a label, by_episode and of are read as given, and
    a check without them gets no label, no episode bound and the evaluation's mean."""
    claims = tmp_path / "made_up.yaml"
    claims.write_text(MADE_UP.replace("holds: all}", "holds: all, by_episode: 1, label: first, of: min}"))
    check = read_claims(claims).claims[0].checks[0]
    assert (check.label, check.by_episode, check.of, check.threshold, check.holds) == ("first", 1, "min", -200.0, "all")
    claims.write_text(MADE_UP)
    check = read_claims(claims).claims[0].checks[0]
    assert (check.label, check.by_episode, check.of) == (None, None, "mean")


def test_a_claims_file_that_is_not_a_mapping_or_cannot_be_read_is_refused_naming_it(tmp_path):
    listed, missing, broken = tmp_path / "listed.yaml", tmp_path / "missing.yaml", tmp_path / "broken.yaml"
    listed.write_text("- just\n- a list\n")
    broken.write_text("studies: [s\n")
    with pytest.raises(AnalysisError) as e:
        read_claims(listed)
    assert str(e.value) == f"{listed}: (top level) = ['just', 'a list']: a mapping with studies, env and claims"
    with pytest.raises(AnalysisError) as e:
        read_claims(missing)
    assert str(e.value) == f"cannot read the claims file {missing}: [Errno 2] No such file or directory: '{missing}'"
    with pytest.raises(AnalysisError) as e:
        read_claims(broken)
    assert str(e.value).startswith(f"cannot read the claims file {broken}: while parsing a flow sequence in ")
    assert "\n" not in str(e.value)  # YAML's several lines, one


@pytest.mark.parametrize("claims_text", ["claims: []\n", "claims: none\n", ""])
def test_a_claims_file_without_a_list_of_claims_is_refused(tmp_path, claims_text):
    path = tmp_path / "c.yaml"
    path.write_text(MADE_UP[:MADE_UP.index("claims:")] + claims_text)
    value = {"claims: []\n": "[]", "claims: none\n": "'none'", "": "None"}[claims_text]
    with pytest.raises(AnalysisError) as e:
        read_claims(path)
    assert str(e.value) == f"{path}: claims = {value}: a non-empty list of {{configuration, words, checks}}"


def test_an_evaluations_mean_is_a_claims_files_of_as_its_min_is(tmp_path):
    claims = tmp_path / "c.yaml"
    for of in ("mean", "min"):
        claims.write_text(MADE_UP.replace("threshold: -200, holds: all}", f"threshold: -200, holds: all, of: {of}}}"))
        assert read_claims(claims).claims[0].checks[0].of == of
    claims.write_text(MADE_UP.replace("horizon: 5", "horizon: 1\nmin_runs: 2"))  # the least of each allowed
    assert (read_claims(claims).horizon, read_claims(claims).min_runs) == (1, 2)


def test_td3lab_report_refuses_a_bad_claims_file_and_writes_nothing(tmp_path):
    root, claims = made_up_study(tmp_path)
    claims.write_text(MADE_UP.replace("holds: none", "holds: never"))
    out = tmp_path / "report"
    r = td3lab("report", str(root), "--out", str(out), "--claims", str(claims))
    assert r.returncode == 2 and r.stderr.startswith(f"td3lab report: {claims}: claims[1].checks[0].holds = "
                                                     "'never': one of none, all, majority"), r.stderr
    assert not out.exists()  # nothing written


def test_no_studys_words_are_in_the_framework():
    """The seed study's claims live in its claims file only: none of their words is in src/."""
    sources = "\n".join(p.read_text() for p in (REPO / "src" / "td3lab").rglob("*.py"))
    assert SEED.claims and all(c.words not in sources for c in SEED.claims)
    assert "301.9" not in sources and "episode ~850" not in sources
