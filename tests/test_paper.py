"""td3lab beside the TD3 paper's own learning curves (td3lab.analysis.paper, `td3lab paper`): the reference data
in the repository, its numbers at 100k and 300k worked out from the file, and the verdict rule on runs written by
hand, and the difference of the means beside it; the paper's loop as a protocol."""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd
import pytest
from helpers import REPO, TINY, compose_cfg, fake_run, td3lab

from td3lab import train
from td3lab.analysis import load_runs
from td3lab.analysis.paper import STEPS, by_loop, comparison, load_reference, markdown, values_at
from td3lab.config import ConfigError

REFERENCE = REPO / "results" / "td3_paper_reference" / "learning_curves.csv"


def test_the_reference_is_the_papers_ten_seeds_a_task_every_5000_steps():
    paper = load_reference(REFERENCE)
    assert sorted(set(paper.runs["env_id"])) == ["Ant-v1", "HalfCheetah-v1", "Hopper-v1", "Walker2d-v1"]
    assert paper.runs.groupby("env_id").size().tolist() == [10, 10, 10, 10]
    assert sorted(set(paper.evals["global_step"]))[:3] == [0, 5000, 10000]
    # The means (and population standard deviations) the paper's own curves give, as the issue quotes them.
    for env, step, mean, std in [("HalfCheetah-v1", 100_000, 5514, 554), ("HalfCheetah-v1", 300_000, 7697, 727),
                                 ("Hopper-v1", 100_000, 659, 752), ("Hopper-v1", 300_000, 2410, 900)]:
        x = values_at(paper.evals[paper.evals["env_id"] == env], step)
        assert len(x) == 10 and round(x.mean()) == mean and round(x.std(ddof=0)) == std


def _mine(tmp_path, values: dict[int, list[float]]) -> Path:
    root = tmp_path / "tasks"
    for seed in range(len(values[STEPS[0]])):  # one seed a value
        fake_run(root, "baseline", seed, env="HalfCheetah-v5", total=300_000, episodes=300,
                 evals=[(step, values[step][seed]) for step in STEPS])
    return root


def _reference(tmp_path, values: list[float]) -> Path:
    """A reference file of HalfCheetah-v1 with one seed a value, that value at every step compared."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    csv = tmp_path / "reference.csv"
    pd.DataFrame([{"env": "HalfCheetah-v1", "seed": seed, "step": step, "eval_return": v}
                  for seed, v in enumerate(values) for step in STEPS]).to_csv(csv, index=False)
    return csv


def test_the_difference_of_the_means_and_its_interval_worked_by_hand(tmp_path):
    """td3lab's [1, 2, 3] against ten paper seeds at 10: the difference is 2 - 10 = -8; each resample's is a mean
    of three draws from {1, 2, 3} (1 to 3) minus 10, so the interval lies in [-9, -7]; and an all-1 resample has
    probability 1/27 (3.7% > 2.5%), an all-3 one too: its ends are -9 and -7 themselves.
    The same three seeds on both sides: difference 0, an interval holding 0. One seed: none."""
    mine = load_runs(_mine(tmp_path / "mine", {s: [1.0, 2.0, 3.0] for s in STEPS}))
    tens = comparison(mine, load_reference(_reference(tmp_path / "tens", [10.0] * 10)))
    assert len(tens) == 3 and set(tens["diff"]) == {-8.0} and set(tens["verdict"]) == {"below"}
    assert (tens["diff_lo"] >= -9).all() and (tens["diff_hi"] <= -7).all()
    assert set(tens["diff_lo"]) == {-9.0} and set(tens["diff_hi"]) == {-7.0}
    same = comparison(mine, load_reference(_reference(tmp_path / "same", [1.0, 2.0, 3.0])))
    assert set(same["diff"]) == {0.0} and (same["diff_lo"] < 0).all() and (same["diff_hi"] > 0).all()
    assert set(same["verdict"]) == {"consistent"}
    assert "| **consistent**; difference 0 [" in markdown(same) and "excludes 0" not in markdown(same)
    one = comparison(load_runs(_mine(tmp_path / "one", {s: [1.0] for s in STEPS})),
                     load_reference(_reference(tmp_path / "ref1", [10.0] * 10)))
    assert one[["diff", "diff_lo", "diff_hi"]].isna().all().all() and set(one["verdict"]) == {"too few seeds"}
    assert markdown(one).count("| **too few seeds** |") == 3 and "difference -" not in markdown(one)


def test_a_consistent_verdict_whose_difference_excludes_0_says_so(tmp_path):
    """td3lab's [1000, 2000, 3400] (its interval [1000, 3400], [min, max] at n = 3) against ten paper seeds from
    3000 to 4000 (mean 3500, interval about [3280, 3720]): the intervals overlap, so consistent, as the rule says;
    but the difference, 2133 - 3500 = -1367, has an interval wholly below 0: its top end falls among the
    resamples of td3lab's three at 3400 alone (1 in 27, more than the 2.5% above it), about 3400 - 3500 = -100
    with the paper's resampled mean's spread (about 110) around it; the cell shows it and says 'excludes 0'."""
    mine = load_runs(_mine(tmp_path / "mine", {s: [1000.0, 2000.0, 3400.0] for s in STEPS}))
    paper = load_reference(_reference(tmp_path, [3000.0, 3000.0, 3250.0, 3250.0, 3500.0, 3500.0, 3750.0, 3750.0,
                                                 4000.0, 4000.0]))
    table = comparison(mine, paper)
    assert set(table["verdict"]) == {"consistent"} and (table["diff_hi"] < 0).all()
    assert table["diff"].round().tolist() == [-1367.0] * 3 and (table["diff_lo"] >= 1000 - 4000).all()
    cells = re.findall(r"\| (\*\*consistent\*\*; difference -1367 \[-\d+, -\d+\] \(excludes 0\)) \|$",
                       markdown(table), re.M)
    assert len(cells) == 3


def test_the_verdict_is_the_overlap_of_the_two_intervals(tmp_path):
    """At 100k td3lab's 5,000-6,000 around the paper's 5,514: consistent; at 300k its 3,000-3,200 lie wholly below
    the paper's interval around 7,697: below. The range column counts td3lab's seeds within the paper's ten."""
    root = _mine(tmp_path, {100_000: [5000.0, 5500.0, 6000.0], 200_000: [6500.0, 6600.0, 6700.0],
                            300_000: [3000.0, 3100.0, 3200.0]})
    paper = load_reference(REFERENCE)
    table = comparison(load_runs(root), paper, n_boot=200).set_index("step")
    assert table.loc[100_000, "verdict"] == "consistent" and table.loc[300_000, "verdict"] == "below"
    assert table.loc[100_000, "mean"] == 5500.0 and table.loc[100_000, "n"] == 3
    assert round(table.loc[300_000, "paper_mean"]) == 7697 and table.loc[300_000, "paper_n"] == 10
    assert round(table.loc[300_000, "paper_std"]) == 727  # over the paper's ten seeds themselves (ddof 0)
    assert table.loc[300_000, "paper_lo"] < table.loc[300_000, "paper_mean"] < table.loc[300_000, "paper_hi"]
    # The paper's ten HalfCheetah-v1 seeds at 100k run from 4,542.467 to 6,355.302: all three of td3lab's lie inside.
    assert table.loc[100_000, "in_range"] == 3 and table.loc[300_000, "in_range"] == 0
    high = comparison(load_runs(_mine(tmp_path / "high", {s: [20_000.0, 20_100.0, 20_200.0] for s in STEPS})),
                      paper, n_boot=200)
    assert set(high["verdict"]) == {"above"}
    one = comparison(load_runs(_mine(tmp_path / "one", {s: [3000.0] for s in STEPS})), paper, n_boot=200)
    assert set(one["verdict"]) == {"too few seeds"} and set(one["n"]) == {1}  # wholly below, but one seed


def test_td3lab_paper_writes_the_table_the_figure_and_the_block(tmp_path):
    """``td3lab paper`` (in this process): the table, the figure and the page's block, its writer named."""
    root = _mine(tmp_path, {s: [5000.0, 5500.0, 6000.0] for s in STEPS})
    page = tmp_path / "results.md"
    page.write_text("a\n<!-- results:td3_paper_curves:start (x) -->\nold\n<!-- results:td3_paper_curves:end -->\n")
    assert td3lab("paper", root, "--reference", REFERENCE, "--out", tmp_path / "out", "--readme", page).returncode == 0
    md = (tmp_path / "out" / "paper.md").read_text()
    assert md.count("| HalfCheetah (HalfCheetah-v5 / HalfCheetah-v1) | baseline |") == 3
    assert "5500 [" in md and "(10) |" in md and "Verdict rule: consistent where" in md
    assert md.count("| verdict; difference of means, td3lab - paper [95% CI] |") == 1  # the last column's head
    assert md.count(" | **consistent**; difference -14 [") == 1  # 100k: 5500 against the paper's 5514
    assert "- Difference: beside each verdict, the difference of the means (td3lab minus the paper)" in md
    assert (tmp_path / "out" / "paper_curves.png").stat().st_size > 10_000
    block = page.read_text().split("<!-- results:td3_paper_curves:start (td3lab paper --readme) -->\n", 1)
    assert block[0] == "a\n" and block[1].endswith("<!-- results:td3_paper_curves:end -->\n")  # its writer named
    assert "\nold\n" not in block[1] and md.split("\n\n", 1)[1].strip() in block[1]  # the table, the title dropped
    from td3lab.analysis.paper import write_comparison

    assert write_comparison(root, REFERENCE, tmp_path / "tables", figures=False)[1] == md  # the same bytes undrawn


def test_the_comparisons_table_and_block_are_written_without_drawing_the_figure(tmp_path):
    """write_comparison(figures=False), what td3lab paper writes less the figure (the CLI's test checks the bytes
    alike): paper.md and paper.csv into an out whose parents it makes (and again over them), the page's block
    replaced and its writer named, the rest of the page kept; only completed runs counted."""
    from td3lab.analysis.paper import write_comparison

    root = _mine(tmp_path / "mine", {s: [5000.0, 5500.0, 6000.0] for s in STEPS})
    running = fake_run(root, "baseline", 9, evals=[(100_000, 9999.0)], env="HalfCheetah-v5", state="running",
                       total=300_000)
    made = (REPO / "results" / "ablation" / "baseline" / "seed_0" / "provenance.json").read_text()  # an Intel Xeon's
    for run in root.glob("*/seed_*"):
        (run / "provenance.json").write_text(made.replace("Intel(R) Xeon(R) Processor", "Other CPU")
                                             if run == running else made)
    page = tmp_path / "page.md"
    page.write_text("a\n<!-- results:td3_paper_curves:start (x) -->\nold\n<!-- results:td3_paper_curves:end -->\nz\n")
    out, md = write_comparison(root, REFERENCE, tmp_path / "a" / "b", readme=page, n_boot=1, figures=False)
    assert out == tmp_path / "a" / "b" and sorted(p.name for p in out.iterdir()) == ["paper.csv", "paper.md"]
    assert (out / "paper.md").read_text() == md
    assert md.startswith("# td3lab beside the TD3 paper's learning curves\n\n| task | configuration | step |")
    assert "(1 resamples)" in md and "(3) |" in md and "9999" not in md  # the running seed is not counted
    assert "|\n\n- Verdict rule: consistent where" in md and "\n- td3lab: Made by td3lab commits " in md
    assert "on Intel(R) Xeon(R) Processor (2 cores), torch" in md and "Other CPU" not in md  # completed runs only
    table = pd.read_csv(out / "paper.csv")  # one resample: each interval is that resample's value
    assert len(table) == 3 and (table["lo"] == table["hi"]).all() and (table["diff_lo"] == table["diff_hi"]).all()
    assert write_comparison(root, REFERENCE, out, n_boot=1, figures=False)[1] == md  # again, over itself
    head, block = page.read_text().split("<!-- results:td3_paper_curves:start (td3lab paper --readme) -->\n")
    assert head == "a\n" and block == md.split("\n\n", 1)[1] + "<!-- results:td3_paper_curves:end -->\nz\n"


def test_td3lab_paper_refuses_a_study_without_the_papers_tasks_or_a_missing_page_and_writes_nothing(tmp_path):
    """A path with no run of the reference's tasks, or a page that does not exist, exits 2 naming what is allowed,
    before anything is written."""
    none = td3lab("paper", REPO / "results" / "ablation", "--reference", REFERENCE, "--out", tmp_path / "none")
    assert none.returncode == 2
    assert (f"no completed td3lab run under {REPO / 'results' / 'ablation'} of a task the reference curves hold "
            "(Ant-v1, HalfCheetah-v1, Hopper-v1, Walker2d-v1) at 100,000, 200,000, 300,000 steps"
            in none.stderr)
    assert not (tmp_path / "none").exists()
    root = _mine(tmp_path, {s: [5000.0, 5500.0, 6000.0] for s in STEPS})
    nowhere = tmp_path / "nowhere.md"
    bad = td3lab("paper", root, "--reference", REFERENCE, "--out", tmp_path / "bad", "--readme", nowhere)
    assert bad.returncode == 2
    assert "nowhere.md: no such file" in bad.stderr
    assert not (tmp_path / "bad").exists()  # checked before anything is written


def test_the_papers_loop_is_a_protocol_with_the_papers_start_steps():
    for env, start in [("half_cheetah", 10_000), ("ant", 10_000), ("hopper", 1_000), ("walker2d", 1_000)]:
        cfg = compose_cfg([f"env={env}", "protocol=td3_paper"])
        assert cfg.agent.start_steps == start
        assert (cfg.train.update_every, cfg.train.warmup_updates, cfg.train.truncation_as_terminal,
                cfg.train.warmup) == ("episode", True, False, "uniform")


def test_warmup_updates_makes_each_block_as_long_as_its_episode_from_the_first(tmp_path):
    """Pendulum's 200-step episodes, a 200-step warm-up, 600 steps: blocks of 200, 200 and 200 updates with the
    warm-up's steps counted (600), 0, 200 and 200 without (400)."""
    base = ["env=pendulum", *TINY, "train.total_steps=600", "train.update_every=episode"]
    train.run(compose_cfg([*base, "train.warmup_updates=true"]), tmp_path / "paper")
    train.run(compose_cfg(base), tmp_path / "seed")
    assert pd.read_csv(tmp_path / "paper" / "losses.csv")["updates"].max() == 600
    assert pd.read_csv(tmp_path / "seed" / "losses.csv")["updates"].max() == 400
    with pytest.raises(ConfigError, match="train.warmup_updates=True is not allowed: false under "
                                          "train.update_every=step"):
        train.run(compose_cfg(["env=pendulum", *TINY, "train.total_steps=600", "train.warmup_updates=true"]),
                  tmp_path / "refused")
    assert not (tmp_path / "refused").exists()


def test_the_loops_are_named_alike_in_every_task(tmp_path):
    """A study of both loops on two tasks (the paper's on HalfCheetah and Hopper, per-step on HalfCheetah only):
    each configuration is the name and its protocol, the same label on both tasks, where the keys that differ
    within a task (start steps by task) would name the paper's loop one way on HalfCheetah and not at all on Hopper."""
    root = tmp_path / "tasks"
    for sub, env, loop in (("hc_paper", "HalfCheetah-v5", ("episode", "true", 10000)),
                           ("hc_step", "HalfCheetah-v5", ("step", "false", 1000)),
                           ("hop_paper", "Hopper-v5", ("episode", "true", 1000))):
        for seed in range(2):
            d = fake_run(root, "baseline", seed, env=env, total=300_000, episodes=300, sub=sub,
                         evals=[(step, 5000.0 + seed) for step in STEPS])
            text = (d / "config.yaml").read_text().replace("agent:\n", f"agent:\n  start_steps: {loop[2]}\n")
            (d / "config.yaml").write_text(text + f"  update_every: {loop[0]}\n  warmup_updates: {loop[1]}\n")
    mine = by_loop(load_runs(root))
    labels = mine.runs.groupby("env_id")["configuration"].agg(lambda c: sorted(set(c))).to_dict()
    assert labels == {"HalfCheetah-v5": ["baseline · protocol=per_step", "baseline · protocol=td3_paper"],
                      "Hopper-v5": ["baseline · protocol=td3_paper"]}
    assert set(mine.evals["configuration"]) == set(mine.runs["configuration"])
    table = comparison(mine, load_reference(REFERENCE), n_boot=50)
    assert sorted(set(zip(table["env_id"], table["configuration"], strict=True))) == [
        ("HalfCheetah-v5", "baseline · protocol=per_step"), ("HalfCheetah-v5", "baseline · protocol=td3_paper"),
        ("Hopper-v5", "baseline · protocol=td3_paper")]
    one_loop = load_runs(root / "baseline" / "hc_paper")  # a single loop: the labels load_runs gives
    assert by_loop(one_loop) is one_loop


def test_td3lab_paper_writes_each_cell_as_worked_by_hand(tmp_path):
    """td3lab's seeds at 1, 2 and 3 against ten paper seeds at 10, at every step: td3lab's mean 2 with the interval
    [1, 3] (a resample of all 1s or all 3s has probability 1/27 > 2.5%, so the ends are the values themselves),
    its range 1 to 3; the paper's 10 [10, 10] over 10 seeds, std 0, range 10 to 10; none of td3lab's three within
    it; td3lab's interval lies wholly below, so below, with the difference 2 - 10 = -8 and its interval
    [1 - 10, 3 - 10]. The table's header and each row, whole."""
    root = _mine(tmp_path / "mine", {s: [1.0, 2.0, 3.0] for s in STEPS})
    csv = _reference(tmp_path / "ref", [10.0] * 10)
    assert td3lab("paper", root, "--reference", csv, "--out", tmp_path / "out").returncode == 0
    md = (tmp_path / "out" / "paper.md").read_text().splitlines()
    head = ["task", "configuration", "step", "td3lab: mean [95% CI] (n)", "td3lab: range", "paper: mean [95% CI] (n)",
            "paper: std", "paper: range", "td3lab seeds in the paper's range",
            "verdict; difference of means, td3lab - paper [95% CI]"]
    at = md.index("| " + " | ".join(head) + " |")
    assert md[at + 1] == "|" + "---|" * 10
    row = ("| HalfCheetah (HalfCheetah-v5 / HalfCheetah-v1) | baseline | {}k | 2 [1, 3] (3) | 1 to 3 | 10 [10, 10] "
           "(10) | 0 | 10 to 10 | 0 of 3 | **below**; difference -8 [-9, -7] |")
    assert md[at + 2:at + 5] == [row.format(k) for k in (100, 200, 300)]
    assert md[:at] == ["# td3lab beside the TD3 paper's learning curves", ""]
    assert "- The paper: its authors' published curves (sfujim/TD3, learning_curves/), gym v1 tasks, 10 seeds, each " \
           "an evaluation of 10 deterministic episodes every 5,000 steps; results/td3_paper_reference/." in md
    assert md[-1] == "- td3lab: no provenance recorded"  # hand-written runs have no provenance.json
    csv_rows = pd.read_csv(tmp_path / "out" / "paper.csv")
    assert csv_rows.columns.tolist()[:5] == ["env_id", "configuration", "step", "n", "mean"]
    assert csv_rows["step"].tolist() == list(STEPS) and set(csv_rows["verdict"]) == {"below"}
    assert set(csv_rows["diff"]) == {-8.0} and set(csv_rows["paper_std"]) == {0.0}
    assert (tmp_path / "out" / "paper_curves.png").stat().st_size > 10_000


def test_intervals_that_touch_are_consistent_and_a_difference_ending_at_0_does_not_exclude_it(tmp_path):
    """The rule's boundaries. td3lab's three seeds at 5 (interval [5, 5]) against ten paper seeds at 5: the
    intervals meet at one point, which is an overlap: consistent, not below and not above; the difference is 0
    [0, 0], which holds 0. td3lab's 4, 5 and 5.5 against ten at 5.5: the intervals meet at 5.5 (consistent) and
    the difference's interval, [4 - 5.5, 5.5 - 5.5] = [-1.5, 0], ends at 0: it does not exclude 0. Every seed at 5
    lies within the paper's range [5, 5], and two seeds, the fewest the rule reads, get a verdict."""
    touch = comparison(load_runs(_mine(tmp_path / "five", {s: [5.0, 5.0, 5.0] for s in STEPS})),
                       load_reference(_reference(tmp_path / "ref5", [5.0] * 10)))
    assert set(touch["verdict"]) == {"consistent"} and set(touch["diff_lo"]) == set(touch["diff_hi"]) == {0.0}
    assert "excludes 0" not in markdown(touch)
    assert set(touch["in_range"]) == {3}  # a seed at the paper's lowest and highest value lies within its range
    two = comparison(load_runs(_mine(tmp_path / "two", {s: [5.0, 5.0] for s in STEPS})),
                     load_reference(_reference(tmp_path / "ref5b", [5.0] * 10)))
    assert set(two["verdict"]) == {"consistent"} and set(two["diff"]) == {0.0}  # two seeds are enough (MIN_SEEDS)
    edge = comparison(load_runs(_mine(tmp_path / "edge", {s: [4.0, 5.0, 5.5] for s in STEPS})),
                      load_reference(_reference(tmp_path / "ref55", [5.5] * 10)))
    assert set(edge["verdict"]) == {"consistent"}
    assert set(edge["diff_lo"]) == {-1.5} and set(edge["diff_hi"]) == {0.0}
    assert "excludes 0" not in markdown(edge)


def test_the_reference_is_a_study_of_completed_runs_in_the_files_order(tmp_path):
    """load_reference: one run a task and seed, in the order the file first names them (seed 3 before seed 1),
    each completed at its last step and named as the paper; no episodes and no losses (the paper published
    evaluations only), one configuration. A file without a column names the first missing one and the columns
    allowed; a file that cannot be read says so."""
    from td3lab.analysis.load import AnalysisError
    from td3lab.analysis.paper import PAPER

    csv = tmp_path / "ref.csv"
    pd.DataFrame([{"env": "Hopper-v1", "seed": s, "step": step, "eval_return": 1.0}
                  for s in (3, 1) for step in (0, 5000)]).to_csv(csv, index=False)
    paper = load_reference(csv)
    runs = paper.runs
    assert runs["run_dir"].tolist() == [f"{PAPER}/Hopper-v1/seed_3", f"{PAPER}/Hopper-v1/seed_1"]
    assert runs["seed"].tolist() == [3, 1] and set(runs["env_id"]) == {"Hopper-v1"}
    assert set(runs["configuration"]) == set(runs["name"]) == {PAPER} and set(runs["state"]) == {"completed"}
    assert runs["global_step"].tolist() == runs["total_steps"].tolist() == [5000, 5000]
    for empty in (paper.episodes, paper.losses):
        assert empty.empty and empty.columns.tolist() == ["run_dir", "env_id", "configuration", "seed"]
    assert paper.varying == [] and paper.order == [PAPER]
    assert set(paper.evals["configuration"]) == {PAPER}
    pd.DataFrame({"env": ["Hopper-v1"], "seed": [0]}).to_csv(tmp_path / "short.csv", index=False)
    with pytest.raises(AnalysisError, match=re.escape(f"{tmp_path / 'short.csv'}: no column eval_return (columns: "
                                                      "env, seed, step, eval_return)")):
        load_reference(tmp_path / "short.csv")
    with pytest.raises(AnalysisError, match=re.escape(f"cannot read the reference curves {tmp_path / 'none.csv'}: ")):
        load_reference(tmp_path / "none.csv")


def test_a_loop_without_the_warmup_key_is_the_seed_studys_and_each_loop_keeps_its_own_name(tmp_path):
    """by_loop's three names. Runs written before train.warmup_updates existed (no such key in their config):
    update_every=step is the per-step loop, update_every=episode the seed study's (its blocks skip the warm-up's
    steps). Beside a run that sets warmup_updates=true (the paper's loop), the older runs stay what they were: a
    missing key is not true. Every log's rows take their run's new label; the order follows the labels."""
    root = tmp_path / "tasks"

    def runs(sub: str, extra: str) -> None:
        for seed in range(2):
            d = fake_run(root, "baseline", seed, env="HalfCheetah-v5", total=300_000, episodes=300, sub=sub,
                         evals=[(step, 5000.0 + seed) for step in STEPS])
            (d / "config.yaml").write_text((d / "config.yaml").read_text() + extra)
            (d / "losses.csv").write_text("global_step,updates,critic_loss,actor_loss,q_mean\n2000,1000,1.0,0.1,-0.3\n")

    runs("step", "  update_every: step\n")
    runs("episode", "  update_every: episode\n")
    old = by_loop(load_runs(root))
    assert dict(zip(old.runs["run_dir"].map(lambda d: Path(d).parent.name), old.runs["configuration"],
                    strict=True)) == {"step": "baseline · protocol=per_step",
                                      "episode": "baseline · protocol=seed_study"}
    assert old.order == ["baseline · protocol=seed_study", "baseline · protocol=per_step"]  # load_runs's order
    for log in (old.evals, old.episodes, old.losses):
        assert set(log["configuration"]) == set(old.runs["configuration"])
        assert (log["configuration"] == log["run_dir"].map(dict(zip(old.runs["run_dir"], old.runs["configuration"],
                                                                    strict=True)))).all()
    runs("paper", "  update_every: episode\n  warmup_updates: true\n")
    three = by_loop(load_runs(root))
    assert sorted(set(three.runs["configuration"])) == ["baseline · protocol=per_step",
                                                        "baseline · protocol=seed_study",
                                                        "baseline · protocol=td3_paper"]
    assert set(three.runs.loc[three.runs["run_dir"].str.contains("/episode/"), "configuration"]) == {
        "baseline · protocol=seed_study"}


def test_a_task_without_reference_and_a_step_without_evaluation_are_passed_over_not_the_end(tmp_path):
    """A study whose first task (BipedalWalker) the paper did not train, then HalfCheetah: the rows are
    HalfCheetah's. Runs that did not evaluate at 100k (their evaluations at 200k and 300k only): rows at 200k and
    300k. A reference of one seed a task: its one value is the paper's mean, range and interval, over n = 1."""
    root = tmp_path / "tasks"
    for seed in range(2):
        fake_run(root, "baseline", seed, env="BipedalWalker-v3", total=300_000, episodes=300, sub="a_walker",
                 evals=[(step, 100.0) for step in STEPS])
        fake_run(root, "baseline", seed, env="HalfCheetah-v5", total=300_000, episodes=300, sub="b_cheetah",
                 evals=[(200_000, 1.0 + seed), (300_000, 3.0 + seed)])
    mine = load_runs(root)
    assert mine.envs[0] == "BipedalWalker-v3"  # the task without reference comes first
    table = comparison(mine, load_reference(_reference(tmp_path / "ref", [10.0])))
    assert table["env_id"].tolist() == ["HalfCheetah-v5"] * 2 and table["step"].tolist() == [200_000, 300_000]
    assert table["mean"].tolist() == [1.5, 3.5] and set(table["paper_n"]) == {1}
    assert set(table["paper_env"]) == {"HalfCheetah-v1"} and set(table["paper_mean"]) == {10.0}
    assert set(table["paper_lo"]) == set(table["paper_hi"]) == set(table["paper_min"]) == {10.0}
    assert set(table["verdict"]) == {"below"} and table["diff"].tolist() == [-8.5, -6.5]


def test_a_difference_whose_interval_starts_between_0_and_1_excludes_0(tmp_path):
    """The flag reads 'excludes 0' for any interval wholly above 0, however close: the mirror of the test above,
    divided by 250. td3lab's -4, -8 and -13.6 (interval [-13.6, -4]) against ten paper seeds from -16 to -12 (mean
    -14, interval about [-14.9, -13.1]): the intervals overlap, consistent. The difference, -8.53 + 14 = 5.47, has
    its interval's lower end at 175 / 250 = 0.7 (the resamples of td3lab's three at -13.6 alone, against the
    paper's resampled mean): above 0, below 1; the cell rounds it to 1 and says so."""
    mine = load_runs(_mine(tmp_path / "mine", {s: [-4.0, -8.0, -13.6] for s in STEPS}))
    paper = load_reference(_reference(tmp_path, [-12.0, -12.0, -13.0, -13.0, -14.0, -14.0, -15.0, -15.0, -16.0,
                                                 -16.0]))
    table = comparison(mine, paper)
    assert set(table["verdict"]) == {"consistent"} and table["diff_lo"].round(6).tolist() == [0.7] * 3
    assert markdown(table).count("| **consistent**; difference 5 [1, 10] (excludes 0) |") == 3


def test_comparison_draws_each_interval_from_the_resamples_asked_for(tmp_path):
    """comparison's n_boot reaches td3lab's, the paper's and the difference's intervals: one resample makes each a
    single value; the default's 2,000 give td3lab's [1, 2, 3] the interval [1, 3] and the paper's a wider one."""
    paper = load_reference(_reference(tmp_path / "ref", [9.0, 10.0, 11.0] * 3 + [10.0]))
    mine = by_loop(load_runs(_mine(tmp_path / "mine", {s: [1.0, 2.0, 3.0] for s in STEPS})))
    one = comparison(mine, paper, n_boot=1)
    for lo, hi in (("lo", "hi"), ("paper_lo", "paper_hi"), ("diff_lo", "diff_hi")):
        assert len(one) == 3 and (one[lo] == one[hi]).all(), lo
    many = comparison(mine, paper)
    assert set(many["lo"]) == {1.0} and set(many["hi"]) == {3.0} and (many["paper_lo"] < many["paper_hi"]).all()
    assert (many["diff_lo"] < many["diff_hi"]).all()


def test_every_interval_is_a_bootstrap_of_the_resamples_asked_for(tmp_path):
    """write_comparison's n_boot reaches every interval: one resample makes each interval a single value (its
    resample's mean, or difference of means), td3lab's, the paper's and the difference's alike, where the default
    resamples give td3lab's [1, 2, 3] the interval [1, 3]; the page names the count."""
    from td3lab.analysis.paper import write_comparison

    root = _mine(tmp_path / "mine", {s: [1.0, 2.0, 3.0] for s in STEPS})
    csv = _reference(tmp_path / "ref", [9.0, 10.0, 11.0] * 3 + [10.0])
    _, md = write_comparison(root, csv, tmp_path / "one", n_boot=1)
    one = pd.read_csv(tmp_path / "one" / "paper.csv")
    for lo, hi in (("lo", "hi"), ("paper_lo", "paper_hi"), ("diff_lo", "diff_hi")):
        assert (one[lo] == one[hi]).all(), lo
    assert "(1 resamples)" in md
    _, md = write_comparison(root, csv, tmp_path / "many")
    many = pd.read_csv(tmp_path / "many" / "paper.csv")
    assert set(many["lo"]) == {1.0} and set(many["hi"]) == {3.0} and (many["paper_lo"] < many["paper_hi"]).all()
    assert (many["diff_lo"] < many["diff_hi"]).all()
