"""`td3lab compare`: the seed study's claims under two training loops, each verdict from a fixed rule, checked on
tables written by hand, and the command on the shipped Stage 1 runs."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import REPO, TRAIN

from td3lab.analysis.loops import headline_reached, verdict

NAN = np.nan
TD3LAB = str(Path(TRAIN).with_name("td3lab"))


def _runs(steps_to_0, dips=None, episodes=None, threshold=300.0) -> pd.DataFrame:
    n = len(steps_to_0)
    return pd.DataFrame({"run_dir": [f"r{i}" for i in range(n)], "steps_to_eval_0": steps_to_0,
                         "dips": dips or [0] * n, "episodes": episodes or [400] * n,
                         "solve_threshold": [threshold] * n})


ROW = pd.Series({"iqm": 100.0, "iqm_lo": 50.0, "iqm_hi": 150.0, "iqm_diff_vs_baseline": NAN})


@pytest.mark.parametrize("steps, expected", [([NAN, NAN, NAN], "confirmed"), ([NAN, 150_000.0, NAN], "refuted")])
def test_never_above_zero_is_refuted_by_a_single_run(steps, expected):
    v, counts = verdict("small_tau", _runs(steps), ROW, pd.DataFrame())
    assert v == expected
    assert counts.startswith(f"{sum(not np.isnan(s) for s in steps)} of 3 above 0")
    assert "IQM 100.0 [50.0, 150.0]" in counts


def test_learns_needs_more_than_half_and_dips_their_mean():
    v, counts = verdict("policy_delay_3", _runs([1.0, 2.0, NAN], dips=[3, 2, 0]), ROW, pd.DataFrame())
    assert v == "learns: confirmed, several dips: not seen"  # 5/3 = 1.7 dips a run < 2
    assert "2 of 3 above 0" in counts and "1.7 dips a run" in counts
    v, _ = verdict("policy_delay_3", _runs([1.0, NAN, NAN], dips=[6, 0, 0]), ROW, pd.DataFrame())
    assert v == "learns: not seen, several dips: confirmed"


@pytest.mark.parametrize("lo, hi, word", [(10.0, 50.0, "higher"), (-5.0, 30.0, "inconclusive"),
                                          (-50.0, -1.0, "lower")])
def test_slightly_higher_only_where_the_interval_excludes_zero(lo, hi, word):
    row = pd.Series({**ROW, "iqm_diff_vs_baseline": (lo + hi) / 2, "iqm_diff_lo": lo, "iqm_diff_hi": hi})
    v, counts = verdict("policy_delay_1", _runs([1.0, 2.0, 3.0], dips=[2, 2, 2]), row, pd.DataFrame())
    assert v == f"learns: confirmed, slightly higher: {word}, several dips: confirmed"
    assert f"IQM - baseline {(lo + hi) / 2:.1f} [{lo:.1f}, {hi:.1f}]" in counts


def test_higher_or_lower_needs_three_runs_of_each():
    """One run against one baseline: the 'interval' is a single point and excludes 0 trivially; no verdict."""
    row = pd.Series({**ROW, "iqm_diff_vs_baseline": -61.7, "iqm_diff_lo": -61.7, "iqm_diff_hi": -61.7})
    v, _ = verdict("policy_delay_1", _runs([NAN], dips=[0]), row, pd.DataFrame(), baseline_n=1)
    assert "slightly higher: inconclusive (fewer than 3 runs)" in v
    v, _ = verdict("policy_delay_1", _runs([NAN, NAN, NAN]), row, pd.DataFrame(), baseline_n=2)
    assert "slightly higher: inconclusive (fewer than 3 runs)" in v  # the baseline's n counts too
    v, _ = verdict("policy_delay_1", _runs([NAN, NAN, NAN]), row, pd.DataFrame(), baseline_n=3)
    assert "slightly higher: lower" in v


def test_the_baseline_headline_counts_evaluations_by_episode_850():
    evals = pd.DataFrame({"run_dir": ["r0", "r0", "r1", "r1"], "episode": [700, 900, 840, 860],
                          "eval_mean": [310.0, 200.0, 250.0, 305.0]})
    assert headline_reached(evals, 300.0) == 1  # r0 at episode 700; r1 only at 860, past 850
    short = _runs([1.0, 2.0], episodes=[900, 600])
    v, counts = verdict("baseline", short, ROW, evals)
    assert v == "inconclusive at this budget" and "1 of 2 evaluated >= 300 by episode 850" in counts
    assert "episodes run 600-900" in counts
    v, _ = verdict("baseline", _runs([1.0, 2.0], episodes=[900, 1000]), ROW, evals)
    assert v == "refuted"  # both trained past episode 850, one never evaluated at 300 by then
    both = evals.assign(eval_mean=[310.0, 200.0, 305.0, 250.0])  # r1 now at 300 by episode 840
    v, _ = verdict("baseline", _runs([1.0, 2.0], episodes=[900, 1000]), ROW, both)
    assert v == "confirmed"


def test_compare_writes_the_table_the_figure_and_the_readme_block(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("intro\n<!-- results:loops:start (x) -->\nold\n<!-- results:loops:end -->\nafter\n")
    out = tmp_path / "loops"
    result = subprocess.run([TD3LAB, "compare", f"per_step={REPO / 'results' / 'ablation'}",
                             f"again={REPO / 'results' / 'ablation'}", "--out", str(out), "--readme", str(readme)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    md = (out / "loops.md").read_text()
    rows = {line.split(" | ")[0].strip("| "): line for line in md.splitlines() if line.startswith("| ")}
    # Stage 1's counts: no_target_noise 3 of 3 above 0, small_tau 0 of 3; both loops columns alike here.
    assert rows["no_target_noise"].count("**refuted** (3 of 3 above 0") == 2
    assert rows["small_tau"].count("**confirmed** (0 of 3 above 0") == 2
    assert rows["baseline"].count("**inconclusive at this budget** (1 of 3 evaluated >= 300 by episode 850") == 2
    text = readme.read_text()
    assert "\nold\n" not in text and "| small_tau |" in text and text.endswith("after\n")
    import matplotlib.image as mpimg

    assert mpimg.imread(out / "loops_eval.png").shape[1] == 1800  # 9 in at 200 dpi

    bad = subprocess.run([TD3LAB, "compare", "no_equals_sign", "--out", str(tmp_path / "x")], capture_output=True,
                         text=True, timeout=60)
    assert bad.returncode == 2 and "is not LABEL=PATH" in bad.stderr and not (tmp_path / "x").exists()
