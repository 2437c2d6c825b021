"""`td3lab compare`: the seed study's claims under two training loops, on the shipped Stage 1 runs (the verdicts'
rules are checked by hand in test_claims.py)."""

from __future__ import annotations

import pytest
from helpers import REPO, td3lab


def test_compare_writes_the_table_the_figure_and_the_readme_block(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("intro\n<!-- results:loops:start (x) -->\nold\n<!-- results:loops:end -->\nafter\n")
    out = tmp_path / "loops"
    result = td3lab("compare", f"per_step={REPO / 'results' / 'ablation'}", f"again={REPO / 'results' / 'ablation'}",
                    "--out", str(out), "--readme", str(readme))
    assert result.returncode == 0, result.stderr
    md = (out / "loops.md").read_text()
    rows = {line.split(" | ")[0].strip("| "): line for line in md.splitlines() if line.startswith("| ")}
    # Stage 1's counts: no_target_noise 3 of 3 above 0, small_tau 0 of 3; both loops columns alike here.
    assert rows["no_target_noise"].count("**evaluations: refuted, training average: refuted** (3 of 3 evaluated "
                                         ">= 0; 3 of 3 reached a 100-episode training average >= 0") == 2
    # small_tau: no seed rose, the loop's own baseline did within the horizon, but one seed stopped at episode 774.
    assert rows["small_tau"].count("**evaluations: not refuted at this budget, training average: not refuted at "
                                   "this budget** (0 of 3 evaluated >= 0; episodes run 774-923 of the horizon's 850; "
                                   "control baseline: 2 of 3 evaluated >= 0 by episode 850;") == 2
    assert rows["baseline"].count("**average test score: inconclusive at this budget, every test episode: "
                                  "inconclusive at this budget, training average: inconclusive at this budget** (1 "
                                  "of 3 evaluated >= 300 by episode 850") == 2
    text = readme.read_text()
    assert "\nold\n" not in text and "| small_tau |" in text and text.endswith("after\n")
    import matplotlib.image as mpimg

    for stem in ("loops_eval", "loops_training"):  # two columns (the loops) of 2.9 in, 2.3 in of legend, 200 dpi
        assert mpimg.imread(out / f"{stem}.png").shape[1] == 1620

    bad = td3lab("compare", "no_equals_sign", "--out", str(tmp_path / "x"))
    assert bad.returncode == 2 and "is not LABEL=PATH" in bad.stderr and not (tmp_path / "x").exists()


def test_compare_keeps_the_configurations_every_loop_ran_and_names_the_others(tmp_path):
    """An attribution study runs only the configurations whose verdict flipped: the comparison is of those, and the
    caption names the claims left out. No configuration in common is an error, with nothing written."""
    import shutil

    part = tmp_path / "part"
    for name in ("small_tau", "no_exploration_noise"):
        shutil.copytree(REPO / "results" / "ablation" / name, part / name)
    # A loop whose sweep lists small_tau (its multirun.yaml) before small_tau's run has completed.
    pending = tmp_path / "pending"
    shutil.copytree(part / "no_exploration_noise", pending / "no_exploration_noise")
    (pending / "multirun.yaml").write_text("hydra:\n  sweeper:\n    params:\n      ablation: "
                                           "no_exploration_noise,small_tau\n")
    out = tmp_path / "cmp"
    # Five loops, as `make report-attribution` compares: td3lab's, three switches and the seed study's.
    loops = [f"per_step={REPO / 'results' / 'ablation'}", f"warmup={part}", f"update_every={part}",
             f"truncation_as_terminal={pending}", f"seed_study={REPO / 'results' / 'ablation'}"]
    result = td3lab("compare", *loops, "--out", str(out))
    assert result.returncode == 0, result.stderr
    md = (out / "loops.md").read_text()
    rows = [line.split(" | ")[0].strip("| ") for line in md.splitlines() if line.startswith("| ")][1:]
    assert rows == ["no_exploration_noise", "small_tau"]  # the claims file's order
    assert ("- Not compared (not run or swept under every loop): baseline, no_target_noise, policy_delay_1, "
            "policy_delay_3.\n") in md
    small_tau = md.split("| small_tau |")[1].split("\n")[0].split(" | ")[1:]  # the five loops' cells
    assert [c.startswith("**evaluations: not refuted at this budget") for c in small_tau] == \
        [True, True, True, False, True]
    assert small_tau[3] == "not run yet (swept, no completed run)"
    # Each loop is judged against its own control: the loops with a baseline name it, the others have none.
    assert ["control baseline: 2 of 3 evaluated >= 0 by episode 850" in c for c in small_tau] == \
        [True, False, False, False, True]
    assert ["no control (baseline) run here" in c for c in small_tau] == [False, True, True, False, False]
    import matplotlib.image as mpimg

    for stem in ("loops_eval", "loops_training"):  # five columns of 2.9 in, 2.3 in of legend, 200 dpi; two rows
        shape = mpimg.imread(out / f"{stem}.png").shape
        assert shape[1] == 3360 and shape[0] < mpimg.imread(REPO / "results" / "loops" / f"{stem}.png").shape[0]
    many = td3lab("compare", *(f"l{i}={part}" for i in range(9)), "--out", str(tmp_path / "z"))
    assert many.returncode == 2 and "9 loops compared; at most 8" in many.stderr and not (tmp_path / "z").exists()

    other = tmp_path / "other"
    shutil.copytree(REPO / "results" / "ablation" / "baseline", other / "baseline")
    bad = td3lab("compare", f"part={part}", f"other={other}", "--out", str(tmp_path / "y"))
    assert bad.returncode == 2 and "no configuration of seed_study.yaml has completed runs under every loop" in \
        bad.stderr and not (tmp_path / "y").exists()


def test_each_loops_panel_is_drawn_and_titled_even_where_a_loop_has_no_run_yet(tmp_path):
    """One row a configuration, one column a loop, each panel titled '<configuration>\\n<loop>': a loop whose
    sweep has not completed a configuration still gets its (empty) panel, so the columns stay aligned; each loop in
    its own colour and label."""
    import shutil

    from td3lab.analysis import plots
    from td3lab.analysis.claims import read_claims
    from td3lab.analysis.loops import LOOP_COLORS, compared, load_loops, loop_figures

    part, pending = tmp_path / "part", tmp_path / "pending"
    for name in ("small_tau", "no_exploration_noise"):
        shutil.copytree(REPO / "results" / "ablation" / name, part / name)
    shutil.copytree(part / "no_exploration_noise", pending / "no_exploration_noise")
    (pending / "multirun.yaml").write_text("hydra:\n  sweeper:\n    params:\n      ablation: "
                                           "no_exploration_noise,small_tau\n")
    study = read_claims(REPO / "sweeps" / "claims" / "seed_study.yaml")
    loops = load_loops({"per_step": REPO / "results" / "ablation", "part": part, "pending": pending}, [study])
    names = compared(loops, study)
    assert names == ["no_exploration_noise", "small_tau"]
    figs = loop_figures(loops, names, study.env)
    for stem, fig in figs.items():
        titles = [ax.get_title() for ax in fig.axes if ax.get_title()]
        # Each title names the configuration, the loop and its runs: three each, none yet in the pending loop.
        n = dict.fromkeys(loops, "(n=3)")
        assert titles == [f"{c}\n{label} " + (n[label] if (c, label) != ("small_tau", "pending") else "(no run)")
                          for c in names for label in loops], stem
        # Each loop's mean is drawn in its own colour (LOOP_COLORS, in the loops' order) under its own label.
        for colour, label in zip(LOOP_COLORS, loops, strict=False):
            drawn = {line.get_color() for ax in fig.axes for line in ax.get_lines()
                     if line.get_label() == f"{label} (n=3)"}
            assert drawn == {colour}, (stem, label)
        # A loop's baseline is drawn under each of its other configurations' panels: its mean alone, first, in the
        # baseline's colour; a loop without a baseline run (part, pending) draws none.
        panels = {ax.get_title(): ax.get_lines() for ax in fig.axes if ax.get_title()}
        for title, lines in panels.items():
            base = [i for i, line in enumerate(lines) if line.get_label() == "baseline of the same loop: mean (n=3)"]
            own = len(panels[title.replace("per_step", "part")]) if "\nper_step" in title else len(lines)
            assert base == ([0] if "\nper_step" in title else []) and len(lines) == own + len(base), (stem, title)
            assert all(lines[i].get_color() == plots.BASELINE_COLOR for i in base)
        # The first column names the return, the bottom row its axis (env steps, shared; episodes, each panel to
        # its own runs' last episode, 4% of margin: no_exploration_noise's runs end at 480, small_tau's at 923).
        for ax in (ax for ax in fig.axes if ax.get_title()):
            config, loop = ax.get_title().split(" (")[0].split("\n")
            assert ax.get_ylabel() == ("return per episode" if loop == "per_step" else ""), (stem, loop)
            if stem == "loops_training" and loop != "pending":
                assert ax.get_xlabel() == "episode"
                assert ax.get_xlim()[1] == pytest.approx(1.04 * {"no_exploration_noise": 480, "small_tau": 923}[config])
            elif stem == "loops_eval":
                assert ax.get_xlabel() == ("env steps" if config == "small_tau" else "")
                assert ax.xaxis.get_major_formatter()(300_000, 0) == "300k"  # steps in thousands
        assert fig.get_size_inches()[1] == 2 * 2.0 + 1.0  # two rows of 2 in, 1 in of titles
        legend = [t.get_text() for t in fig.legends[0].get_texts()]
        assert sum(t.startswith("seed's last training episodes mostly: ") for t in legend) == 4  # the outcomes' marks
        footer = fig.texts[-1].get_text().replace("\n", " ")  # each loop's provenance, in the loops' order
        assert footer.startswith("per_step: runs made by td3lab ") and footer.count(": runs made by td3lab ") == 3
        assert footer.index("; part: ") < footer.index("; pending: ")
    # The training figure smooths over the study's 100-episode window (write_loops gives none), and says so.
    assert "training return, 100-episode moving average" in figs["loops_training"]._suptitle.get_text()


def test_the_baseline_panel_draws_its_own_runs_alone_and_outcome_marks_need_a_walk_return(tmp_path):
    """Two rules of the loops' figures, on two small loops written by hand (made_up_study's, and one of a baseline
    and a quick run). (1) The baseline's own panel draws that loop's baseline seeds and mean once, under the loop's
    own label; every other panel draws the baseline's mean first, under "baseline of the same loop". (2) The
    outcomes' four marks join the legend only where the claims file gives a walk return: without one, a run's walks
    and falls are not told apart, and nothing is marked. (3) The footer names each loop's provenance, or its lack."""
    from helpers import MADE_UP, fake_run, made_up_study

    from td3lab.analysis.claims import read_claims
    from td3lab.analysis.loops import load_loops, loop_figures

    one, claims = made_up_study(tmp_path)
    two = tmp_path / "two"
    fake_run(two, "baseline", 0, evals=[(600, -300.0), (1200, -150.0)])
    fake_run(two, "quick", 0, evals=[(600, -210.0), (1200, -201.0)])
    plain = tmp_path / "plain.yaml"
    plain.write_text(MADE_UP.replace("outcomes: {walk_return: -150}\n", ""))
    for path, marked in ((claims, 4), (plain, 0)):
        study = read_claims(path)
        loops = load_loops({"one": one, "two": two}, [study])
        for stem, fig in loop_figures(loops, ["baseline", "quick"], study.env).items():
            named = {ax.get_title().split(" (")[0]: [lab for lab in (line.get_label() for line in ax.get_lines())
                                                     if not lab.startswith("_")]  # a seed's line and marks: unnamed
                     for ax in fig.axes if ax.get_title()}
            assert named == {"baseline\none": ["one (n=1)"], "baseline\ntwo": ["two (n=1)"],
                             "quick\none": ["baseline of the same loop: mean (n=1)", "one (n=2)"],
                             "quick\ntwo": ["baseline of the same loop: mean (n=1)", "two (n=1)"]}, stem
            legend = [t.get_text() for t in fig.legends[0].get_texts()]
            assert sum(t.startswith("seed's last training episodes mostly: ") for t in legend) == marked, stem
            # Runs written by hand record no provenance, and the footer says so of each loop, in the loops' order.
            assert fig.texts[-1].get_text() == "one: no provenance recorded; two: no provenance recorded", stem


def test_a_loop_with_no_completed_run_keeps_its_cell_and_the_others_theirs(tmp_path):
    """Four loops, the first with only a run still going (a swept configuration, no completed run): its cell says
    so, and each loop after it still gets its own cell. quick under "two": -201, -180 and -100 at the end (the
    first never reached -200: 2 of 3, refuted; mean -160.3, at n = 3 the interval is [min, max]). The runs a
    configuration has across the loops, 2, 3 and 1, read "n = 1-3"."""
    from helpers import fake_run, made_up_study

    from td3lab.analysis.loops import write_loops

    one, claims = made_up_study(tmp_path)
    two, lone, going = tmp_path / "two", tmp_path / "lone", tmp_path / "going"
    fake_run(two, "baseline", 0, evals=[(600, -300.0), (1200, -150.0)])
    for seed, (first, last) in enumerate([(-210.0, -201.0), (-199.0, -180.0), (-150.0, -100.0)]):
        fake_run(two, "quick", seed, evals=[(600, first), (1200, last)])
    fake_run(lone, "quick", 0, evals=[(600, -199.0), (1200, -190.0)])
    fake_run(going, "quick", 0, evals=[(600, -250.0)], state="running")
    (going / "multirun.yaml").write_text("hydra:\n  sweeper:\n    params:\n      ablation: baseline,quick,slow\n")
    out, md = write_loops({"going": going, "one": one, "two": two, "lone": lone}, tmp_path / "cmp", claims,
                          figures=False)
    rows = [line for line in md.splitlines() if line.startswith("| ")]
    assert rows[1:] == [
        "| quick | reaches -200 in every seed | not run yet (swept, no completed run) "
        "| **confirmed** (2 of 2 evaluated >= -200; mean -197.5 [-205.0, -190.0]) "
        "| **refuted** (2 of 3 evaluated >= -200; mean -160.3 [-201.0, -100.0]) "
        "| **confirmed** (1 of 1 evaluated >= -200; mean -190.0 [-190.0, -190.0]) |"]
    assert "- going (" in md and "): completed runs a configuration: none; no provenance recorded.\n" in md
    assert "- Not compared (not run or swept under every loop): slow, absent.\n" in md
    assert md.endswith("about [min, max] at n = 1-3.\n")
    assert (out / "headline.md").read_text().endswith("about [min, max] at n = 1-3. Runs on CPUs not recorded.\n")


def test_the_headline_scores_one_configuration_and_judges_a_comparison_on_its_summary_row(tmp_path):
    """headline.md on two loops written by hand, with a claims file whose one claim compares final scores:
    "higher" against the baseline. Under "even" three quick runs end at -100 and three baseline runs at -300: the
    difference, 200, is 200 in every resample, so higher is confirmed (a comparison needs 3 runs a side). Under
    "split" the quick runs differ in an override (tau 0.01, 0.02, 0.03): no one configuration, so no one score,
    and the comparison, which reads the configuration's summary row, is inconclusive. A loop's runs of a
    configuration that has not run yet come after it in the row as in the header."""
    from helpers import fake_run

    from td3lab.analysis.loops import write_loops

    claims = tmp_path / "higher.yaml"
    claims.write_text("studies: [s]\nenv: Pendulum-v1\nclaims:\n  - configuration: quick\n"
                      "    words: ends higher\n    checks:\n      - {measure: final_vs_baseline, direction: higher}\n")
    even, split, going = tmp_path / "even", tmp_path / "split", tmp_path / "going"
    for seed in range(3):
        for root in (even, split):
            fake_run(root, "baseline", seed, evals=[(600, -350.0), (1200, -300.0)])
        fake_run(even, "quick", seed, evals=[(600, -150.0), (1200, -100.0)])
        fake_run(split, "quick", seed, evals=[(600, -150.0), (1200, -100.0)], tau=0.01 * (seed + 1))
    fake_run(going, "quick", 0, evals=[(600, -250.0)], state="running")
    (going / "multirun.yaml").write_text("hydra:\n  sweeper:\n    params:\n      ablation: baseline,quick\n")
    out, _ = write_loops({"going": going, "even": even, "split": split}, tmp_path / "cmp", claims, figures=False)
    rows = [line for line in (out / "headline.md").read_text().splitlines() if line.startswith("| quick")]
    assert rows == ["| quick | ends higher | not run yet | mean -100.0 [-100.0, -100.0] (3) "
                    "| no one score (its 3 runs differ in their overrides) | - | confirmed | inconclusive |"]


def test_write_loops_names_each_loops_cpu_kinds_and_refuses_what_it_cannot_compare(tmp_path):
    """write_loops, called as `td3lab compare` calls it. (1) The caption names the CPU kinds of each loop's runs
    (provenance.json's launches), "not recorded" for a loop without any: A and B under "ab", B under "b", none
    under "bare": 2 kinds. (2) It draws the figures unless told not to. (3) It refuses, naming what is missing and
    writing nothing: runs of two studies that no one claims file lists both of (without --claims), loops with no
    configuration in common, more loops than colours (8 is the most: 9 refused, 8 compared), and a loop with no
    evaluation yet."""
    import json
    import shutil

    from helpers import fake_run, made_up_study

    from td3lab.analysis.load import AnalysisError
    from td3lab.analysis.loops import write_loops

    bare, claims = made_up_study(tmp_path)
    ab, b = tmp_path / "ab", tmp_path / "b"
    for root in (ab, b):
        shutil.copytree(bare, root)
    for run, cpu in ((ab / "baseline" / "seed_0", "A"), (ab / "quick" / "seed_0", "B"), (b / "quick" / "seed_1", "B")):
        (run / "provenance.json").write_text(json.dumps({"launches": [{"cpu": cpu, "cores": 2}]}))
    for _ in range(2):  # into a folder whose parent is new, then again over what it wrote
        out, md = write_loops({"ab": ab, "b": b, "bare": bare}, tmp_path / "new" / "cmp", claims)
    assert ("- The loops' runs come from 2 CPU kinds (ab: A (2 cores), B (2 cores); b: B (2 cores); bare: not "
            "recorded): a run is bit-identical only on one CPU kind") in md
    assert (out / "headline.md").read_text().endswith(" Runs on A (2 cores); B (2 cores).\n")
    assert sorted(p.name for p in out.iterdir()) == sorted(["headline.md", "loops.md", *(
        f"loops_{f}.{ext}" for f in ("eval", "training") for ext in ("pdf", "png"))])

    other = tmp_path / "other"  # a run of another study, and of a configuration no claim names
    fake_run(other, "zzz", 0, evals=[(600, -300.0)])
    config = other / "zzz" / "seed_0" / "config.yaml"
    config.write_text(config.read_text().replace("study: s\n", "study: ablation\n"))
    fresh = tmp_path / "fresh"  # a run not yet evaluated
    fake_run(fresh, "quick", 0, evals=[], state="running")
    refusals = [
        ({"bare": bare, "other": other}, None, "no claims file lists every study compared (ablation, s); give one "
                                               "with --claims"),
        ({"bare": bare, "other": other}, claims, "no configuration of made_up.yaml has completed runs under every "
                                                 "loop compared (bare, other), or under two of them and swept under "
                                                 "the others"),
        ({f"l{i}": bare for i in range(9)}, claims, "9 loops compared; at most 8 (one colour each)"),
        ({"bare": bare, "fresh": fresh}, claims, f"no run under {fresh} has an evaluation yet")]
    for paths, file, message in refusals:
        with pytest.raises(AnalysisError) as error:
            write_loops(paths, tmp_path / "none", file, figures=False)
        assert str(error.value) == message
        assert not (tmp_path / "none").exists()
    out, md = write_loops({f"l{i}": bare for i in range(8)}, tmp_path / "eight", claims, figures=False)
    assert md.splitlines()[2] == "| configuration | the study's claim | " + " | ".join(f"l{i}" for i in range(8)) + " |"


def test_the_loops_tables_judge_each_loop_on_its_own_runs_worked_out_by_hand(tmp_path):
    """write_loops' tables (figures=False, the bytes `td3lab compare` writes) on three small loops written by hand,
    with the made-up claims file (quick: reaches -200 in every seed; slow: never reaches -200; horizon 5 episodes,
    control baseline). Each fake run has 6 episodes of 200 steps, so step 1000 is episode 5; a final score is the
    mean of a run's evaluations in its last 20% of steps (here: its evaluation past step 960)."""
    import shutil

    from helpers import fake_run, made_up_study

    from td3lab.analysis.loops import write_loops

    one, claims = made_up_study(tmp_path)  # quick: -190 and -199 reach -200; slow's -200 at 1200 reaches it
    two = tmp_path / "two"
    fake_run(two, "baseline", 0, evals=[(600, -300.0), (1000, -150.0)])  # the control rose by episode 5
    fake_run(two, "quick", 0, evals=[(600, -210.0), (1200, -201.0)])  # never reached -200
    fake_run(two, "quick", 1, evals=[(600, -199.0), (1200, -180.0)])
    fake_run(two, "slow", 0, evals=[(600, -400.0), (1200, -300.0)])  # never reached it, past the horizon
    three = tmp_path / "three"  # its sweep lists slow, whose run has not completed
    for name in ("baseline", "quick"):
        shutil.copytree(one / name, three / name)
    (three / "multirun.yaml").write_text("hydra:\n  sweeper:\n    params:\n      ablation: baseline,quick,slow\n")
    out, md = write_loops({"one": one, "two": two, "three": three}, tmp_path / "cmp", claims, figures=False)
    assert sorted(p.name for p in out.iterdir()) == ["headline.md", "loops.md"]
    assert (out / "loops.md").read_text() == md
    rows = [line for line in md.splitlines() if line.startswith("| ")]
    assert rows[0] == "| configuration | the study's claim | one | two | three |"
    assert rows[1:] == [
        "| quick | reaches -200 in every seed | **confirmed** (2 of 2 evaluated >= -200; mean -197.5 [-205.0, -190.0]) "
        "| **refuted** (1 of 2 evaluated >= -200; mean -190.5 [-201.0, -180.0]) "
        "| **confirmed** (2 of 2 evaluated >= -200; mean -197.5 [-205.0, -190.0]) |",
        "| slow | never reaches -200 | **refuted** (1 of 1 evaluated >= -200; mean -200.0 [-200.0, -200.0]) "
        "| **confirmed** (0 of 1 evaluated >= -200; episodes run 6 of the horizon's 5; control baseline: 1 of 1 "
        "evaluated >= -200 by episode 5; mean -300.0 [-300.0, -300.0]) | not run yet (swept, no completed run) |"]
    assert f"- one ({one}): completed runs a configuration: baseline 1, quick 2, slow 1; no provenance recorded.\n" \
        in md
    assert f"- three ({three}): completed runs a configuration: baseline 1, quick 2; no provenance recorded.\n" in md
    assert "- Not compared (not run or swept under every loop): absent.\n" in md
    assert "about [min, max] at n = 1-2.\n" in md
    headline = (out / "headline.md").read_text().splitlines()
    assert headline[2] == ("| configuration | the study's claim | one: final score (n) | two: final score (n) | "
                           "three: final score (n) | one: verdict | two: verdict | three: verdict |")
    assert headline[4:6] == [
        "| quick | reaches -200 in every seed | mean -197.5 [-205.0, -190.0] (2) | mean -190.5 [-201.0, -180.0] (2) "
        "| mean -197.5 [-205.0, -190.0] (2) | confirmed | refuted | confirmed |",
        "| slow | never reaches -200 | mean -200.0 [-200.0, -200.0] (1) | mean -300.0 [-300.0, -300.0] (1) "
        "| not run yet | refuted | confirmed | - |"]
    assert headline[-1].endswith("about [min, max] at n = 1-2. Runs on CPUs not recorded.")
