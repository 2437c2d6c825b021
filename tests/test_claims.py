"""A study's claims as data (td3lab.analysis.claims): each rule checked on runs written by hand, a made-up claims
file on a small study checked end to end, bad claims files refused by field, and no study's words in src/."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import REPO, TRAIN, fake_run

from td3lab.analysis.claims import evaluate, find_claims, reached, read_claims, walk_returns
from td3lab.analysis.load import AnalysisError, load_runs
from td3lab.analysis.stats import outcomes, summarize

SEED = read_claims(REPO / "sweeps" / "claims" / "seed_study.yaml")
TD3LAB = str(Path(TRAIN).with_name("td3lab"))
NAN = np.nan
ROW = pd.Series({"iqm": 100.0, "iqm_lo": 50.0, "iqm_hi": 150.0, "iqm_diff_vs_baseline": NAN})


def _runs(n: int, dips=None, episodes=None, threshold: float = 300.0, prefix: str = "r",
          solved=None) -> pd.DataFrame:
    return pd.DataFrame({"run_dir": [f"{prefix}{i}" for i in range(n)], "dips": dips or [0] * n,
                         "episodes": episodes or [400] * n, "solve_threshold": [threshold] * n,
                         "solve_window": [100] * n, "episodes_to_solve": solved or [NAN] * n})


def _evals(curves: list[list[tuple[int, int, float]]], prefix: str = "r") -> pd.DataFrame:
    """One list of (global_step, episode, eval_mean) a run; each evaluation's worst episode 10 below its mean."""
    rows = [{"run_dir": f"{prefix}{i}", "global_step": s, "episode": e, "eval_mean": m, "eval_min": m - 10.0}
            for i, c in enumerate(curves) for s, e, m in c]
    return pd.DataFrame(rows, columns=["run_dir", "global_step", "episode", "eval_mean", "eval_min"])


def _verdict(name: str, runs, evals, row=ROW, base_runs=None, base_evals=None):
    return evaluate(SEED, SEED.for_configuration(name), runs, row, evals, base_runs, base_evals)


@pytest.mark.parametrize("best, expected", [((-5.0, -10.0, -0.1), "confirmed"), ((-5.0, 0.0, -0.1), "refuted")])
def test_never_above_zero_is_refuted_by_one_evaluation_at_zero(best, expected):
    evals = _evals([[(5000, 10, -90.0), (10000, 20, b)] for b in best])
    v, counts = _verdict("small_tau", _runs(3), evals)
    assert v == expected
    assert counts == f"{int(expected == 'refuted')} of 3 evaluated >= 0; IQM 100.0 [50.0, 150.0]"


def test_learns_needs_more_than_half_and_dips_their_mean():
    evals = _evals([[(5000, 10, 5.0)], [(5000, 10, 1.0)], [(5000, 10, -1.0)]])
    v, counts = _verdict("policy_delay_3", _runs(3, dips=[3, 2, 0]), evals)
    assert v == "learns: confirmed, several dips: not seen"  # 5/3 = 1.7 dips a run < 2
    assert counts.startswith("2 of 3 evaluated >= 0; 1.7 dips a run")
    evals = _evals([[(5000, 10, 5.0)], [(5000, 10, -1.0)], [(5000, 10, -1.0)]])
    v, _ = _verdict("policy_delay_3", _runs(3, dips=[6, 0, 0]), evals)
    assert v == "learns: not seen, several dips: confirmed"


@pytest.mark.parametrize("lo, hi, word", [(10.0, 50.0, "confirmed"), (-5.0, 30.0, "inconclusive"),
                                          (-50.0, -1.0, "refuted (lower)")])
def test_slightly_higher_only_where_the_interval_excludes_zero(lo, hi, word):
    row = pd.Series({**ROW, "iqm_diff_vs_baseline": (lo + hi) / 2, "iqm_diff_lo": lo, "iqm_diff_hi": hi})
    evals = _evals([[(5000, 10, 1.0)]] * 3)
    v, counts = _verdict("policy_delay_1", _runs(3, dips=[2, 2, 2]), evals, row, _runs(3, prefix="b"),
                         _evals([[(5000, 10, 1.0)]] * 3, prefix="b"))
    assert v.split(", ")[2] == f"slightly higher: {word}"
    assert f"IQM - baseline {(lo + hi) / 2:.1f} [{lo:.1f}, {hi:.1f}]" in counts


def test_higher_or_lower_needs_min_runs_of_each():
    """One run against one baseline: the 'interval' is a single point and excludes 0 trivially; no verdict."""
    row = pd.Series({**ROW, "iqm_diff_vs_baseline": -61.7, "iqm_diff_lo": -61.7, "iqm_diff_hi": -61.7})
    ev = _evals([[(5000, 10, -1.0)]] * 3)
    for n, base_n, expected in [(1, 1, "inconclusive (fewer than 3 runs)"), (3, 2, "inconclusive (fewer than 3 runs)"),
                                (3, 3, "refuted (lower)")]:
        v, _ = _verdict("policy_delay_1", _runs(n), ev, row, _runs(base_n, prefix="b"), ev.iloc[0:0])
        assert f"slightly higher: {expected}" in v


def test_at_times_faster_counts_runs_before_the_baselines_median_first():
    base = _evals([[(50_000, 100, 3.0)], [(100_000, 200, 1.0)], [(150_000, 300, 9.0)]], prefix="b")  # median 100k
    mine = _evals([[(90_000, 150, 2.0)], [(200_000, 400, 1.0)], [(100_000, 200, -1.0)]])  # 90k, 200k, never
    v, counts = _verdict("policy_delay_1", _runs(3), mine, ROW, _runs(3, prefix="b"), base)
    assert "at times faster: confirmed" in v
    assert "1 of 3 first evaluated >= 0 before the baseline's median 100k (here: 90k, 200k)" in counts
    late = mine.assign(global_step=[110_000, 200_000, 100_000])
    assert "at times faster: not seen" in _verdict("policy_delay_1", _runs(3), late, ROW, _runs(3, prefix="b"),
                                                   base)[0]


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
    v, counts = evaluate(td3, td3.for_configuration("single_critic"), runs, ROW, _evals([[(5000, 10, 1.0)]] *
                         len(mine)), base_runs, _evals([[(5000, 10, 1.0)]] * len(base), prefix="b"))
    assert v.split(", ")[-1] == f"overestimates: {expected}"
    assert f"(difference {diff} [" in counts


def test_the_baseline_headline_counts_evaluations_and_the_training_average_by_episode_850():
    """Three parts: an evaluation mean >= 300, an evaluation whose every episode is >= 300 (its min), and the
    100-episode training average at 300, each by episode 850."""
    evals = _evals([[(1, 700, 305.0), (2, 900, 200.0)], [(1, 840, 250.0), (2, 860, 315.0)]])
    assert reached(evals, 300.0, 850) == {"r0"}  # r0 at episode 700; r1 only at 860, past 850
    assert reached(evals, 300.0, 850, of="min") == set()  # r0's worst episode then: 305 - 10 < 300
    v, counts = _verdict("baseline", _runs(2, episodes=[900, 600], solved=[800, NAN]), evals)
    assert v == ("average test score: inconclusive at this budget, every test episode: inconclusive at this "
                 "budget, training average: inconclusive at this budget")  # one run stopped at episode 600
    assert counts.startswith("1 of 2 evaluated >= 300 by episode 850; episodes run 600-900; 0 of 2 had every "
                             "evaluation episode >= 300 by episode 850; 1 of 2 reached a "
                             "100-episode training average of 300 by episode 850 (first at episode 800)")
    v, _ = _verdict("baseline", _runs(2, episodes=[900, 1000], solved=[800, 860]), evals)
    assert v == "average test score: refuted, every test episode: refuted, training average: refuted"
    both = evals.assign(eval_mean=[305.0, 200.0, 315.0, 250.0])  # r1 at 315 by episode 840
    both = both.assign(eval_min=both["eval_mean"] - 10.0)  # r1's worst episode 305, r0's 295
    v, _ = _verdict("baseline", _runs(2, episodes=[900, 1000], solved=[800, 850]), both)
    assert v == "average test score: confirmed, every test episode: refuted, training average: confirmed"
    # threshold: solved is the runs' own solve threshold.
    assert _verdict("baseline", _runs(2, threshold=250.0), evals)[1].startswith("2 of 2 evaluated >= 250")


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


MADE_UP = """\
studies: [s]
env: Pendulum-v1
outcomes: {walk_return: -150}
claims:
  - configuration: quick
    words: reaches -200 in every seed
    checks:
      - {measure: eval_reached, threshold: -200, holds: all}
  - configuration: slow
    words: never reaches -200
    checks:
      - {measure: eval_reached, threshold: -200, holds: none}
  - configuration: absent
    words: not run here
    checks:
      - {measure: dips, at_least: 1}
"""


def _made_up_study(tmp_path: Path) -> tuple[Path, Path]:
    root = tmp_path / "s"
    fake_run(root, "baseline", 0, evals=[(600, -300.0), (1200, -250.0)])
    fake_run(root, "quick", 0, evals=[(600, -210.0), (1200, -190.0)])
    fake_run(root, "quick", 1, evals=[(600, -199.0), (1200, -205.0)])
    fake_run(root, "slow", 0, evals=[(600, -400.0), (1200, -200.0)])  # -200 reaches -200: refuted
    ep = root / "quick" / "seed_0" / "episodes.csv"  # its 6th and last episode terminated at -140: a walk
    lines = ep.read_text().splitlines()
    ep.write_text("\n".join(lines[:-1] + ["6,1200,-140.0,200,1,6.0"]) + "\n")
    claims = tmp_path / "made_up.yaml"
    claims.write_text(MADE_UP)
    return root, claims


def test_a_made_up_claims_file_on_a_small_study_is_checked_by_hand(tmp_path):
    root, claims = _made_up_study(tmp_path)
    out = tmp_path / "report"
    r = subprocess.run([TD3LAB, "report", str(root), "--out", str(out), "--claims", str(claims)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    md = (out / "summary.md").read_text()
    lines = [ln for ln in md.split("### The study's claims")[1].split("\n\n")[1].splitlines()]
    # quick: both seeds evaluated >= -200 (-190 at 1200; -199 at 600); slow: -200 at 1200 counts as reaching it.
    assert lines[0].startswith("- **quick** (the study: reaches -200 in every seed): **confirmed** (2 of 2 "
                               "evaluated >= -200; IQM -197.5 [-205.0, -190.0]; n=2)")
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
    root, claims = _made_up_study(tmp_path)
    found = find_claims(["s"], claims.parent)
    assert [c.path.name for c in found] == ["made_up.yaml"] and found[0].env == "Pendulum-v1"
    assert [c.configuration for c in found[0].claims] == ["quick", "slow", "absent"]
    assert find_claims(["other"], claims.parent) == []
    assert [c.path.name for c in find_claims(["ablation_seed_study"])] == ["seed_study.yaml"]  # the shipped ones
    assert [c.path.name for c in find_claims(["ablation"])] == ["seed_study.yaml", "td3_paper.yaml"]
    assert [c.path.name for c in find_claims(["ablation", "ablation_seed_study"], every=True)] == ["seed_study.yaml"]
    summary, table = summarize(load_runs(root), n_boot=50)
    assert table["walks"].isna().all()  # no walk_return given: terminations not told apart


def test_two_claims_files_are_two_sections_and_must_agree_on_walk_return(tmp_path):
    root, claims = _made_up_study(tmp_path)
    second = tmp_path / "second.yaml"
    second.write_text(MADE_UP.replace("claims:", "title: A second look\nclaims:"))
    out = tmp_path / "report"
    r = subprocess.run([TD3LAB, "report", str(root), "--out", str(out), "--claims", str(claims), "--claims",
                        str(second)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    md = (out / "summary.md").read_text()
    assert md.count("- **quick** (the study: reaches -200 in every seed)") == 2
    assert "### The study's claims, against these runs\n" in md and "### A second look\n" in md
    second.write_text(MADE_UP.replace("walk_return: -150", "walk_return: -100"))
    with pytest.raises(AnalysisError, match="another claims file for Pendulum-v1 gives -150"):
        walk_returns([read_claims(claims), read_claims(second)])


@pytest.mark.parametrize("edit, field, allowed", [
    (("measure: dips", "measure: dipz"), "claims[2].checks[0].measure",
     "one of eval_reached, solved_in_training, dips"),
    (("holds: none", "holds: never"), "claims[1].checks[0].holds", "one of none, all, majority"),
    (("threshold: -200, holds: all", "threshold: high, holds: all"), "claims[0].checks[0].threshold",
     "a finite number or 'solved'"),
    (("at_least: 1", "at_least: 1, direction: up"), "claims[2].checks[0].direction", "not a field of dips"),
    (("studies: [s]", "studies: []"), "studies", "a non-empty list of study names"),
    (("walk_return: -150", "walk_retrun: -150"), "outcomes", "a mapping with walk_return"),
])
def test_a_bad_claims_file_names_the_field_the_value_and_what_is_allowed(tmp_path, edit, field, allowed):
    claims = tmp_path / "made_up.yaml"
    claims.write_text(MADE_UP.replace(*edit))
    with pytest.raises(AnalysisError) as e:
        read_claims(claims)
    assert str(e.value).startswith(f"{claims}: {field} = ") and allowed in str(e.value), str(e.value)


def test_td3lab_report_refuses_a_bad_claims_file_and_writes_nothing(tmp_path):
    root, claims = _made_up_study(tmp_path)
    claims.write_text(MADE_UP.replace("holds: none", "holds: never"))
    out = tmp_path / "report"
    r = subprocess.run([TD3LAB, "report", str(root), "--out", str(out), "--claims", str(claims)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and r.stderr.startswith(f"td3lab report: {claims}: claims[1].checks[0].holds = "
                                                     "'never': one of none, all, majority"), r.stderr
    assert not out.exists()  # nothing written


def test_no_studys_words_are_in_the_framework():
    """The seed study's claims live in its claims file only: none of their words is in src/."""
    sources = "\n".join(p.read_text() for p in (REPO / "src" / "td3lab").rglob("*.py"))
    assert SEED.claims and all(c.words not in sources for c in SEED.claims)
    assert "301.9" not in sources and "episode ~850" not in sources
