"""The horizon table (td3lab horizon, td3lab.analysis.horizon): each rule a cell follows, checked on small studies
written by hand with the verdict worked out beside each, and the command's output and errors."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
from helpers import EP_HEAD, EV_HEAD, td3lab

from td3lab.analysis.claims import read_claims
from td3lab.analysis.horizon import NOT_RUN, cell, load_studies, summarized

# The horizon is 5 episodes of 100 steps. "never" never evaluates >= 0; "learner" learns; the baseline's headline
# is "every run evaluates >= 0 by episode 5".
CLAIMS = """\
studies: [s]
env: Pendulum-v1
horizon: 5
control: baseline
claims:
  - configuration: baseline
    words: reaches 0 by episode 5 in every seed
    checks:
      - {label: by episode 5, measure: eval_reached, threshold: 0, by_episode: 5, holds: all}
  - configuration: never
    words: never rises above 0
    checks:
      - {label: evaluations, measure: eval_reached, threshold: 0, holds: none}
      - {label: training average, measure: train_reached, threshold: 0, holds: none}
  - configuration: learner
    words: learns, higher than the baseline
    checks:
      - {label: learns, measure: eval_reached, threshold: 0, holds: majority}
      - {label: higher, measure: final_vs_baseline, direction: higher}
"""


def run(study: Path, name: str, seed: int, episodes: int, evals: dict[int, float], returns: float = -50.0,
        rose_at: int | None = None) -> None:
    """A completed run of ``episodes`` training episodes of 100 steps, evaluated after the episodes ``evals``
    names (episode: mean); its training return ``returns``, and 50 from episode ``rose_at`` on."""
    d = study / name / f"seed_{seed}"
    d.mkdir(parents=True)
    total = episodes * 100
    (d / "config.yaml").write_text(
        f"name: {name}\ndescription: x\nstudy: s\nseed: {seed}\nthreads: 1\nagent:\n  tau: 0.005\n  gamma: 0.99\n"
        f"env:\n  id: Pendulum-v1\n  solve_threshold: 50.0\n  solve_window: 1\ntrain:\n  total_steps: {total}\n")
    ret = [50.0 if rose_at is not None and i >= rose_at else returns for i in range(1, episodes + 1)]
    (d / "episodes.csv").write_text(EP_HEAD + "".join(f"{i},{i * 100},{r},100,0,{i}.0\n"
                                                      for i, r in enumerate(ret, 1)))
    (d / "evals.csv").write_text(EV_HEAD + "".join(f"{e * 100},{e},{m},0,{m},{m},100,{m},{m},1.0,0.0\n"
                                                   for e, m in sorted(evals.items())))
    (d / "status.json").write_text(json.dumps({"state": "completed", "global_step": total, "total_steps": total,
                                               "name": name}))


@pytest.fixture
def claims(tmp_path):
    path = tmp_path / "claims.yaml"
    path.write_text(CLAIMS)
    return read_claims(path)


def _cell(claims, loop: list[Path], name: str, label: str):
    studies = summarized(load_studies({"loop": loop}), [claims])["loop"]
    claim = next(c for c in claims.claims if c.configuration == name)
    return cell(claims, claim, next(k for k in claim.checks if k.label == label), studies)


LOW = {2: -300.0, 4: -300.0, 6: -300.0}
ROSE = {2: -300.0, 4: 20.0, 6: 40.0}  # evaluates >= 0 first after episode 4, within the horizon of 5


def test_a_never_refuted_at_a_short_budget_is_refuted_beside_a_horizon_study_that_does_not_refute(tmp_path, claims):
    """short (3 episodes, short of the horizon): one of two 'never' runs evaluates 10 after episode 2. long (6
    episodes, past it): neither evaluates >= 0, and its baseline rose in 2 of 2, so long alone would confirm it.
    Any budget refutes a never: refuted, 1 of 2, by short, first at episode 2."""
    short, long = tmp_path / "short", tmp_path / "long"
    run(short, "never", 0, 3, {2: 10.0})
    run(short, "never", 1, 3, {2: -300.0})
    for seed in (0, 1):
        run(long, "never", seed, 6, LOW)
        run(long, "baseline", seed, 6, ROSE)
    c = _cell(claims, [long, short], "never", "evaluations")
    assert (c.verdict, c.counts, c.study.name, c.note) == ("refuted", "1 of 2", "short", "first at episode 2")
    assert c.markdown() == "**refuted** (1 of 2) · short, 300 steps · first at episode 2"
    alone = _cell(claims, [long], "never", "evaluations")
    assert (alone.verdict, alone.counts, alone.note) == ("confirmed", "0 of 2", "control baseline: 2 of 2")


def test_a_never_refuted_in_both_reads_the_horizon_study_and_the_loops_first_rise(tmp_path, claims):
    """Both refute: the horizon study's counts (2 of 2) are the cell's, not short's 1 of 2; the first rise is the
    loop's earliest, short's episode 2 (named), not long's 4; long's second run rose after episode 6, past the
    horizon of 5: 1 of 2 by it."""
    short, long = tmp_path / "short", tmp_path / "long"
    run(short, "never", 0, 3, {2: 10.0})
    run(short, "never", 1, 3, {2: -300.0})
    run(long, "never", 0, 6, {2: -300.0, 4: 5.0})
    run(long, "never", 1, 6, {2: -300.0, 6: 5.0})
    c = _cell(claims, [short, long], "never", "evaluations")
    assert (c.verdict, c.counts, c.study.name) == ("refuted", "2 of 2", "long")
    assert c.note == "first at episode 2 (short); 1 of 2 by episode 5"


def test_a_never_that_rose_only_past_the_horizon_says_so(tmp_path, claims):
    """One of two runs first evaluated >= 0 after episode 8, past the horizon of 5: still refuted (a never is
    refuted at any budget), and the cell says none did by the horizon. The budget in episodes names its cap."""
    s = tmp_path / "s"
    for seed in (0, 1):
        run(s, "never", seed, 8, {4: -300.0, 8: 5.0 if seed else -300.0})
        for f in (s / "never" / f"seed_{seed}").glob("*.*"):
            f.write_text(f.read_text().replace('"total_steps": 800', '"total_steps": 1600, "total_episodes": 8'))
    c = _cell(claims, [s], "never", "evaluations")
    assert c.markdown() == "**refuted** (1 of 2) · s, 8 episodes (cap 1.6k steps) · first at episode 8; 0 of 2 by " \
                           "episode 5"


def test_a_never_on_the_training_average_names_the_first_episode_its_average_rose(tmp_path, claims):
    """The window is 1 episode: run 1's training return is 50 from episode 3 on, so its average rose at 3."""
    s = tmp_path / "s1"
    run(s, "never", 0, 4, LOW)
    run(s, "never", 1, 4, LOW, rose_at=3)
    c = _cell(claims, [s], "never", "training average")
    assert (c.verdict, c.counts, c.note) == ("refuted", "1 of 2", "first at episode 3")


def test_a_never_against_the_solve_threshold_reads_it_from_the_runs(tmp_path):
    """threshold: solved on the training average is the runs' own solve threshold (50 in their config): run 1's
    return is 50 from episode 3 on, reaching it there; run 0's, 20, is above 0 but never reaches 50."""
    path = tmp_path / "solved.yaml"
    path.write_text(CLAIMS.replace("{label: training average, measure: train_reached, threshold: 0,",
                                   "{label: training average, measure: train_reached, threshold: solved,"))
    s = tmp_path / "s1"
    run(s, "never", 0, 4, LOW, returns=20.0)
    run(s, "never", 1, 4, LOW, rose_at=3)
    c = _cell(read_claims(path), [s], "never", "training average")
    assert (c.verdict, c.counts, c.note) == ("refuted", "1 of 2", "first at episode 3")


def test_a_never_on_the_evaluations_rises_at_an_evaluation_equal_to_the_solve_threshold(tmp_path):
    """threshold: solved on the evaluations is the runs' own solve threshold (50 in their config), reached at an
    evaluation equal to it (>=): run 0 evaluates 49.9 after episode 2, exactly 50 after 4, 60 after 6, so it
    first rose at episode 4 (not 6), within the horizon of 5; run 1 never does."""
    path = tmp_path / "solved.yaml"
    path.write_text(CLAIMS.replace("{label: evaluations, measure: eval_reached, threshold: 0,",
                                   "{label: evaluations, measure: eval_reached, threshold: solved,"))
    s = tmp_path / "s1"
    run(s, "never", 0, 6, {2: 49.9, 4: 50.0, 6: 60.0})
    run(s, "never", 1, 6, LOW)
    c = _cell(read_claims(path), [s], "never", "evaluations")
    assert (c.verdict, c.counts, c.note) == ("refuted", "1 of 2", "first at episode 4")


def test_a_never_no_study_refutes_short_of_the_horizon_is_not_run_to_it(tmp_path, claims):
    """Only 3 of the horizon's 5 episodes: the cell says so, with short's own verdict labelled by its budget."""
    short = tmp_path / "short"
    for seed in (0, 1):
        run(short, "never", seed, 3, {2: -300.0})
        run(short, "baseline", seed, 3, {2: 10.0})
    c = _cell(claims, [short], "never", "evaluations")
    assert c.verdict == NOT_RUN and c.study is None
    assert c.markdown() == ("**not run to the horizon** · at 300 steps (short; episodes run 3): not refuted at this "
                            "budget (0 of 2)")


def test_a_never_takes_its_control_from_another_study_of_the_loop_and_names_it(tmp_path, claims):
    """alone (6 episodes) has no baseline; ctrl (8 episodes) has one that rose in 2 of 2 by episode 4: confirmed,
    the control named with its study. Where the only baseline past the horizon never rose: not refuted."""
    alone, ctrl = tmp_path / "alone", tmp_path / "ctrl"
    for seed in (0, 1):
        run(alone, "never", seed, 6, LOW)
        run(ctrl, "baseline", seed, 8, {**ROSE, 8: 50.0})
    c = _cell(claims, [alone, ctrl], "never", "evaluations")
    assert (c.verdict, c.counts, c.study.name) == ("confirmed", "0 of 2", "alone")
    assert c.note == "control baseline: 2 of 2 in ctrl, 800 steps"
    flat = tmp_path / "flat"
    for seed in (0, 1):
        run(flat, "baseline", seed, 8, LOW)
    c = _cell(claims, [alone, flat], "never", "evaluations")
    assert (c.verdict, c.note) == ("not refuted at this budget", "control baseline: 0 of 2 in flat, 800 steps")


def test_a_control_short_of_the_horizon_is_no_control(tmp_path, claims):
    """The baseline beside the never ran 4 episodes, one short of the horizon, and rose: no control past it."""
    s = tmp_path / "s"
    for seed in (0, 1):
        run(s, "never", seed, 6, LOW)
        run(s, "baseline", seed, 4, ROSE)
    c = _cell(claims, [s], "never", "evaluations")
    assert (c.verdict, c.note) == ("not refuted at this budget", "control baseline: none past the horizon")


def test_the_headline_by_an_episode_is_read_from_runs_past_the_horizon(tmp_path, claims):
    """short: every baseline run evaluated >= 0 by its 3rd episode (confirmed there); long: 1 of 2 by episode 5,
    both past it, so refuted. The horizon reading is long's; with short alone the cell is not run to the horizon,
    short's own verdict beside it."""
    short, long = tmp_path / "short", tmp_path / "long"
    for seed in (0, 1):
        run(short, "baseline", seed, 3, {2: 10.0})
    run(long, "baseline", 0, 6, ROSE)
    run(long, "baseline", 1, 6, {**LOW, 6: 10.0})  # rises after episode 6: past the claim's episode 5
    c = _cell(claims, [short, long], "baseline", "by episode 5")
    assert (c.verdict, c.counts, c.study.name) == ("refuted", "1 of 2", "long")
    c = _cell(claims, [short], "baseline", "by episode 5")
    assert c.markdown() == "**not run to the horizon** · at 300 steps (short; episodes run 3): confirmed (2 of 2)"


def test_learns_is_read_past_the_horizon_only(tmp_path, claims):
    """short: 2 of 2 rose (confirmed at 300 steps, short of the horizon); long: 0 of 2 past it: not seen."""
    short, long = tmp_path / "short", tmp_path / "long"
    for seed in (0, 1):
        run(short, "learner", seed, 3, {2: 10.0})
        run(long, "learner", seed, 6, LOW)
    assert _cell(claims, [short], "learner", "learns").markdown() == \
        "**not run to the horizon** · at 300 steps (short; episodes run 3): confirmed (2 of 2)"
    c = _cell(claims, [short, long], "learner", "learns")
    assert (c.verdict, c.counts, c.study.name) == ("not seen", "0 of 2", "long")


def test_a_comparison_is_read_within_one_study_never_across_budgets(tmp_path, claims):
    """long holds the learner (final 40, 50, 60) past the horizon but no baseline; short holds both (learner 10, 20,
    30 against baseline 0, 0, 0), short of it. Never learner-of-long against baseline-of-short: the cell is short's
    comparison, labelled with its budget. Then a baseline in long too (-100 x 3): read there, difference +150."""
    short, long = tmp_path / "short", tmp_path / "long"
    for seed, (a, b) in enumerate([(10.0, 40.0), (20.0, 50.0), (30.0, 60.0)]):
        run(short, "learner", seed, 3, {3: a})
        run(short, "baseline", seed, 3, {3: 0.0})
        run(long, "learner", seed, 6, {6: b})
    c = _cell(claims, [short, long], "learner", "higher")
    assert c.verdict == NOT_RUN
    assert c.note.startswith("at 300 steps (short; episodes run 3): confirmed (n = 3; mean - baseline 20.0 [")
    for seed in range(3):
        run(long, "baseline", seed, 6, {6: -100.0})
    c = _cell(claims, [short, long], "learner", "higher")
    assert (c.verdict, c.study.name) == ("confirmed", "long")
    assert c.counts.startswith("n = 3; mean - baseline 150.0 [")


def test_a_comparison_without_a_baseline_in_any_study_says_so(tmp_path, claims):
    s = tmp_path / "s"
    for seed in range(3):
        run(s, "learner", seed, 6, {6: 10.0})
    c = _cell(claims, [s], "learner", "higher")
    assert c.markdown() == "**not run to the horizon** · no study of the loop holds its baseline beside it"


def _cli(args, cwd: Path) -> subprocess.CompletedProcess:
    return td3lab("horizon", *args, cwd=cwd)


def test_td3lab_horizon_writes_the_table_and_the_figure_and_its_readme_block(tmp_path):
    short, long = tmp_path / "short", tmp_path / "long"
    run(short, "never", 0, 3, {2: 10.0})
    for seed in (0, 1):
        run(long, "never", seed, 6, LOW)
        run(long, "baseline", seed, 6, ROSE)
    (tmp_path / "claims.yaml").write_text(CLAIMS)
    page = tmp_path / "README.md"
    page.write_text("head\n<!-- results:horizon:start -->\nOLD-BLOCK\n<!-- results:horizon:end -->\ntail\n")
    r = _cli(["A=long,short", "B=long_b", "--out", "out", "--claims", "claims.yaml", "--readme", "README.md"],
             tmp_path)
    assert r.returncode == 2 and "long_b does not exist" in r.stderr, r.stderr
    assert not (tmp_path / "out").exists() and "OLD-BLOCK" in page.read_text()
    r = _cli(["A=long,short", "--out", "out", "--claims", "claims.yaml", "--readme", "README.md"], tmp_path)
    assert r.returncode == 0, r.stderr
    md = (tmp_path / "out" / "horizon.md").read_text()
    assert "| never | never rises above 0 | evaluations | **refuted** (1 of 1) · short, 300 steps · first at " \
           "episode 2 |" in md
    assert "| baseline | reaches 0 by episode 5 in every seed | by episode 5 | **confirmed** (2 of 2) · long, " \
           "600 steps |" in md
    assert "| learner | learns, higher than the baseline | learns | **no completed run** |" in md
    text = page.read_text()
    assert text.startswith("head\n<!-- results:horizon:start (td3lab horizon --readme) -->\n")
    assert text.endswith("<!-- results:horizon:end -->\ntail\n") and "OLD-BLOCK" not in text
    assert (tmp_path / "out" / "horizon.png").stat().st_size > 10_000


@pytest.mark.parametrize("args, words", [
    (["A", "--out", "o"], "'A': not LABEL=PATH[,PATH...]"),
    (["A=", "--out", "o"], "'A=': not LABEL=PATH[,PATH...]"),
    (["A=x", "A=y", "--out", "o"], "'A=y': loop 'A' given twice"),
    (["A=s", "B=s", "--out", "o"], "a study named s is given twice"),
])
def test_td3lab_horizon_refuses_bad_loops_naming_them(tmp_path, args, words):
    run(tmp_path / "s", "never", 0, 3, LOW)
    r = _cli(args, tmp_path)
    assert r.returncode == 2 and words in r.stderr, r.stderr
    assert not (tmp_path / "o").exists()
