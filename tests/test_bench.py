"""`td3lab bench`: a cheap smoke test of every field, and its pieces on numbers worked out by hand.

Speed is reported, never asserted.
"""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import pytest
import yaml
from helpers import REPO, TINY, TRAIN, compose_cfg

from td3lab import train
from td3lab.bench.cli import end_to_end_figures
from td3lab.bench.common import cpu_slug
from td3lab.bench.end_to_end import episodes_steps_per_s
from td3lab.bench.phases import GROUPS, PHASE_GROUPS, UnknownPhase, group_phases, step_breakdown
from td3lab.bench.references import SB3_REFERENCES
from td3lab.bench.report import TARGETS, format_results, format_study, targets
from td3lab.bench.roofline import update_flops
from td3lab.bench.study import PROTOCOLS, STUDY_CHECKPOINT_EVERY, StudySizeError, StudySizes
from td3lab.config import AgentConfig, TrainConfig
from td3lab.tools import build_parser


def test_bench_quick_writes_every_field(tmp_path):
    out = tmp_path / "bench.json"
    result = subprocess.run([str(Path(TRAIN).with_name("td3lab")), "bench", "--quick", "--repeats", "1",
                             "--prefill", "3000", "--json", str(out)], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    data = json.loads(out.read_text())
    for key in ("roofline_updates_per_s", "update_per_s", "readable_update_per_s", "roofline_fraction",
                "td3lab_steps_per_s", "sb3_steps_per_s", "ratio_vs_sb3", "sb3_flushed_steps_per_s",
                "ratio_vs_sb3_flushed", "two_run_steps_per_s", "two_run_scaling",
                "matmul_gflops", "episode_schedule_steps_per_s", "episode_vs_step"):
        assert isinstance(data[key], float), key
    assert data["prefill_rows"] == 3000 and data["matmul_gflops"] == max(data["matmul_gflops_by_kind"].values())
    parts = data["step_breakdown_us"]
    assert {"acting", "env step", "buffer add", "batch sampling", "update: critic only",
            "update: critic, actor, targets", "loss logging", "unaccounted"} <= set(parts)
    # The parts add up to the step the loop measured: the td3lab figure is that step's inverse.
    assert sum(parts.values()) == pytest.approx(1e6 / data["td3lab_steps_per_s"], rel=1e-6)
    assert set(data["targets"]) == {"ratio_vs_sb3", "ratio_vs_sb3_flushed", "roofline_fraction", "two_run_scaling"}
    assert len(data["samples"]["sb3"]) == len(data["samples"]["sb3_flushed"]) == 1
    assert data["sb3_references"] == {"sb3": {"flush_denormal": False}, "sb3_flushed": {"flush_denormal": True}}
    assert data["episode_vs_step"] == pytest.approx(
        data["samples"]["episode_schedule"][0] / data["samples"]["td3lab"][0])
    assert "train.update_every=episode" in result.stdout
    assert "vs SB3 default" in result.stdout and "vs SB3 flushed" in result.stdout
    assert "td3lab / SB3" in result.stdout and "where the time goes" in result.stdout and "targets:" in result.stdout


def _timed_run(steps_per_s: float) -> dict:
    """A timed run's phases as td3lab_end_to_end returns them, at a chosen speed (a tenth of the step acting, a
    tenth the env, the rest the updates; nothing unaccounted)."""
    step_us = 1e6 / steps_per_s
    return {"steps": 600, "wall_s": 600 / steps_per_s, "steps_per_s": steps_per_s,
            "episodes_csv_steps_per_s": steps_per_s,
            "us_per_step": {"acting": 0.1 * step_us, "env step": 0.1 * step_us, "update: critic only": 0.3 * step_us,
                            "update: critic, actor, targets": 0.5 * step_us}}


def _fake_results(sb3: dict[str, list[float]]) -> dict:
    """A whole results dict from fake timings: three repeats of td3lab at 200, 160 and 250 steps/s."""
    r = {"machine": {"cpu": "Fake CPU", "cores": 2, "torch": "0.0"}, "threads": 1, "train_steps_timed": 600,
         "quick": True, "prefill_rows": 3000, "date": "2026-01-01 00:00 UTC", "flops_per_update": 3e8,
         "matmul_gflops_by_kind": {"allocating": 100.0, "out=": 120.0}, "matmul_gflops": 120.0,
         "roofline_updates_per_s": 400.0, "update_per_s": 200.0, "readable_update_per_s": 160.0,
         "roofline_fraction": 0.5, "real_runs": {}}
    singles = [_timed_run(v) for v in (200.0, 160.0, 250.0)]
    episodes = [_timed_run(v) for v in (210.0, 160.0, 240.0)]
    pairs = [[_timed_run(v), _timed_run(v)] for v in (190.0, 150.0, 230.0)]
    r.update(end_to_end_figures(singles, episodes, sb3, pairs))
    r["targets"] = targets(r)
    return r


def _row(text: str, label: str) -> str:
    """The value of the text table's row ``label`` (the labels are padded to one column)."""
    (line,) = [line for line in text.splitlines() if line.startswith(label + "  ")]
    return line[len(label):].strip()


def test_both_sb3_references_side_by_side_on_fake_timings():
    """td3lab against SB3 at torch's defaults and with denormals flushed: each ratio the median of the repeats'
    pairs, each with its target, both in the text."""
    assert SB3_REFERENCES == {"sb3": False, "sb3_flushed": True}
    assert TARGETS["ratio_vs_sb3"] == 2.0 and TARGETS["ratio_vs_sb3_flushed"] == 1.6
    r = _fake_results({"sb3": [100.0, 100.0, 100.0], "sb3_flushed": [125.0, 128.0, 125.0]})
    # Pairs: 200/100, 160/100, 250/100 -> median 2.0; 200/125, 160/128, 250/125 -> 1.6, 1.25, 2.0 -> median 1.6.
    assert r["sb3_steps_per_s"] == 100.0 and r["sb3_flushed_steps_per_s"] == 125.0
    assert r["ratio_vs_sb3"] == pytest.approx(2.0) and r["ratio_vs_sb3_flushed"] == pytest.approx(1.6)
    assert r["samples"]["sb3"] == [100.0] * 3 and r["samples"]["sb3_flushed"] == [125.0, 128.0, 125.0]
    assert list(r["targets"]) == ["ratio_vs_sb3", "ratio_vs_sb3_flushed", "roofline_fraction", "two_run_scaling"]
    assert r["targets"]["ratio_vs_sb3"]["met"] and r["targets"]["ratio_vs_sb3_flushed"]["met"]
    text = format_results(r)
    assert _row(text, "td3lab / SB3 (median of pairs)") == "2.00x vs SB3 default, 1.60x vs SB3 flushed"
    assert _row(text, "SB3 TD3 end to end, same state") == "100.0 env steps/s (100.0, 100.0, 100.0)"
    assert _row(text, "SB3 TD3, denormals flushed") == "125.0 env steps/s (125.0, 128.0, 125.0)"
    assert "  ratio_vs_sb3_flushed 1.60 (target 1.6): met" in text
    assert "  ratio_vs_sb3         2.00 (target 2.0): met" in text


def test_an_unmet_sb3_target_says_what_a_step_would_take():
    r = _fake_results({"sb3": [100.0, 100.0, 100.0], "sb3_flushed": [160.0, 160.0, 160.0]})
    # Ratios to the flushed reference: 1.25, 1.0, 1.5625 -> median 1.25, short of 1.6; a step would need
    # 1e6 / (1.6 * 160) = 3906 us, and is 1e6 / 200 = 5000 us, of which the updates are 80%: 4000 us.
    t = r["targets"]["ratio_vs_sb3_flushed"]
    assert t["value"] == pytest.approx(1.25) and not t["met"]
    assert t["step_us_needed"] == pytest.approx(3906.25) and t["step_us_now"] == pytest.approx(5000.0)
    assert t["update_us_now"] == pytest.approx(4000.0) and t["rest_of_step_us_now"] == pytest.approx(1000.0)
    assert t["update_us_at_roofline"] == pytest.approx(2500.0)
    assert r["targets"]["ratio_vs_sb3"]["met"]
    assert ("ratio_vs_sb3_flushed 1.25 (target 1.6): not met; needs 3906 us a step, is 5000: the update 4000 us "
            "(its GEMMs alone at the measured rate 2500), the rest 1000 us") in format_results(r)


def test_without_sb3_both_references_are_absent_and_their_targets_unmet():
    r = _fake_results({"sb3": [], "sb3_flushed": []})
    for key in ("sb3_steps_per_s", "sb3_flushed_steps_per_s", "ratio_vs_sb3", "ratio_vs_sb3_flushed"):
        assert r[key] is None, key
    assert not r["targets"]["ratio_vs_sb3"]["met"] and not r["targets"]["ratio_vs_sb3_flushed"]["met"]
    text = format_results(r)
    assert text.count("not installed (pip install -e '.[bench]')") == 2
    assert _row(text, "td3lab / SB3 (median of pairs)") == "-"
    assert "ratio_vs_sb3_flushed - (target 1.6): not met" in text
    json.dumps(r)  # what --json writes


def test_phase_times_cover_the_whole_loop(tmp_path):
    """train.time_phases: every step timed, and the phases add up to the loop's wall time."""
    cfg = compose_cfg(["env=pendulum", *TINY, "train.total_steps=1000", "train.time_phases=true"])
    train.run(cfg, tmp_path)
    phases = json.loads((tmp_path / "phase_times.json").read_text())
    assert phases["steps"] == 1000
    assert sum(phases["seconds"].values()) == pytest.approx(phases["wall_s"], rel=1e-9)
    # Updates start after the 200 warm-up steps: 800 updates, every second one with the actor (delay 2).
    assert {"acting", "env step", "evaluation", "update: critic only", "update: critic, actor, targets"} <= set(
        phases["seconds"])
    assert step_breakdown(phases)["unaccounted"] == pytest.approx(0.0, abs=1e-3)


def test_real_run_speed_leaves_out_evaluations(tmp_path):
    (tmp_path / "episodes.csv").write_text(
        "episode,global_step,return,length,terminated,wall_s\n"
        "1,100,0,100,1,1.0\n2,300,0,200,1,3.0\n3,500,0,200,1,4.0\n4,900,0,400,1,10.0\n5,1000,0,100,1,11.0\n")
    (tmp_path / "evals.csv").write_text("global_step,episode,eval_mean,wall_s\n800,3,0,9.0\n")
    # Pairs past step 100: 300->500 (200 steps in 1 s), 500->900 holds the eval at 800 (left out),
    # 900->1000 (100 steps in 1 s); 100->300 starts at 100, not past it. Median of [200, 100] = 150.
    assert episodes_steps_per_s(tmp_path, after_step=100) == 150.0
    assert episodes_steps_per_s(tmp_path, after_step=2000) is None


def test_update_flops_by_hand():
    # One hidden layer of 2, batch 1, obs 1, act 1, one critic, delay 1:
    # actor layers 1x2, 2x1 -> fa = 2*(2 + 2) = 8; critic layers 2x2, 2x1 -> fc = 2*(4 + 2) = 12.
    # target fa + fc = 20; critic fc + 2 fc = 36; actor fa + fc + fc + 2 fa = 48.
    cfg = AgentConfig(hidden_sizes=[2], batch_size=1, twin_critics=False, policy_delay=1)
    assert update_flops(cfg, obs_dim=1, act_dim=1) == 20 + 36 + 48
    # The study's shapes: about 300 MFLOP (316 counted with the critic weight gradients of the actor
    # step, which td3lab does not compute).
    assert 295e6 < update_flops(AgentConfig()) < 310e6


def test_bench_envs_times_each_env_beside_the_reference_measured_first_and_last(tmp_path):
    out = tmp_path / "envs.json"
    result = subprocess.run([str(Path(TRAIN).with_name("td3lab")), "bench", "--envs", "pendulum,bipedal_walker",
                             "--env-steps", "600", "--json", str(out)], capture_output=True, text=True, timeout=600,
                            cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    data = json.loads(out.read_text())
    assert data["reference"] == "pendulum" and list(data["envs"]) == ["pendulum", "bipedal_walker"]
    ref = data["envs"]["pendulum"]
    assert len(ref["measurements"]) == 2 and ref["ratio_to_reference"] == pytest.approx(1.0)  # first and last
    walker = data["envs"]["bipedal_walker"]
    assert len(walker["measurements"]) == 1 and walker["steps_per_s"] > 0
    assert walker["ratio_to_reference"] == pytest.approx(walker["steps_per_s"] / ref["steps_per_s"])
    assert "x1.00" in result.stdout and "bipedal_walker" in result.stdout


# Every phase name the loop times (loop.py's clock.lap calls), as the study mode's grouping must know them.
LOOP_PHASES = ("acting", "env step", "buffer add", "batch sampling", "update: critic, actor, targets",
               "update: critic only", "loss logging", "evaluation", "episode end and reset", "checkpoint")


def _phases(us: dict[str, float], wall_us_per_step: float, steps: int = 1000) -> dict:
    """A phase_times.json as the loop writes it, from microseconds a step."""
    return {"steps": steps, "wall_s": wall_us_per_step * steps / 1e6,
            "seconds": {k: v * steps / 1e6 for k, v in us.items()}, "us_per_step": dict(us)}


def test_an_earlier_tdlabs_episode_block_is_grouped_as_the_update():
    """A --train-cmd of a checkout from before the schedule was data times an episode's block as one phase."""
    from td3lab.bench.phases import group_phases

    groups = group_phases(_phases({"env step": 100.0, "update block": 600.0, "episode end and reset": 20.0}, 750.0),
                          gemm_us_per_step=400.0)
    assert groups["update: GEMM (estimate)"] == 400.0 and groups["update: rest"] == pytest.approx(200.0)
    assert groups["logging"] == 20.0 and groups["unaccounted"] == pytest.approx(30.0)


def test_every_phase_the_loop_times_is_in_a_group():
    assert set(PHASE_GROUPS) == set(LOOP_PHASES)
    clock_laps = set(re.findall(r'clock\.lap\("([^"]+)"\)', (REPO / "src/td3lab/loop.py").read_text()))
    clock_laps |= set(re.findall(r'"(update: [^"]+)"', (REPO / "src/td3lab/loop.py").read_text()))
    assert clock_laps == set(LOOP_PHASES)


def test_phase_groups_on_a_hand_made_phase_dict():
    us = {"acting": 300.0, "env step": 250.0, "buffer add": 12.0, "batch sampling": 100.0,
          "update: critic, actor, targets": 3000.0, "update: critic only": 1800.0, "loss logging": 20.0,
          "evaluation": 900.0, "episode end and reset": 70.0, "checkpoint": 40.0}
    groups = group_phases(_phases(us, wall_us_per_step=6500.0), gemm_us_per_step=2600.0)
    assert list(groups) == list(GROUPS)
    assert groups == pytest.approx({"env": 250.0, "acting": 300.0, "update: GEMM (estimate)": 2600.0,
                                    "update: rest": 4800.0 - 2600.0, "evaluation": 900.0, "buffer": 112.0,
                                    "logging": 90.0, "checkpoints": 40.0, "unaccounted": 6500.0 - 6492.0})
    assert sum(groups.values()) == pytest.approx(6500.0)


def test_a_phase_in_no_group_fails_with_its_name():
    with pytest.raises(UnknownPhase, match="'tensorboard mirror'"):
        group_phases(_phases({"acting": 10.0, "tensorboard mirror": 5.0}, wall_us_per_step=15.0), 0.0)


def test_the_study_modes_defaults_are_the_studies_values():
    args = build_parser().parse_args(["bench", "--study"])
    assert args.study and args.protocol is None and PROTOCOLS == ("per_step", "seed_study")  # both, in turn
    assert (args.prefill, args.study_steps, args.eval_every, args.eval_episodes, args.checkpoint_every) == (
        300_000, 25_000, TrainConfig.eval_every, TrainConfig.eval_episodes, 25_000)
    assert args.train_cmd is None  # the td3lab-train beside this Python
    for sweep in ("ablation_300k", "ablation_seed_budget", "ablation_stage2"):
        study = yaml.safe_load((REPO / "sweeps" / f"{sweep}.yaml").read_text())
        assert study["train"]["checkpoint_every"] == STUDY_CHECKPOINT_EVERY, sweep
        assert "eval_every" not in study["train"] and "eval_episodes" not in study["train"], sweep
    assert AgentConfig().buffer_size == 1_000_000
    StudySizes().check()
    args = build_parser().parse_args(["bench", "--study", "--protocol", "seed_study", "--train-cmd", "/x/td3lab-train"])
    assert args.protocol == ["seed_study"] and args.train_cmd == "/x/td3lab-train"


@pytest.mark.parametrize("sizes", [StudySizes(steps=24_000), StudySizes(steps=20_000), StudySizes(prefill=1)])
def test_a_window_out_of_the_studies_proportions_is_refused(sizes):
    """Not a whole number of evaluation periods (24k of 5k), no checkpoint boundary spanned (20k of 25k)."""
    with pytest.raises(StudySizeError):
        sizes.check()


def _fake_study_run(seed: int, steps_per_s: float) -> dict:
    return {"seed": seed, "steps_per_s": steps_per_s, "evaluations": 5, "eval_length_mean": 1200.0,
            "code": {"commit": "0123456789abcdef", "dirty": False}}


def test_the_study_table_on_fake_numbers():
    split = {"env": 250.0, "acting": 300.0, "update: GEMM (estimate)": 2500.0, "update: rest": 2000.0,
             "evaluation": 1500.0, "buffer": 100.0, "logging": 100.0, "checkpoints": 250.0, "unaccounted": 0.0}
    step_us = sum(split.values())  # 7000 us
    protocol = {"runs": [_fake_study_run(0, 140.0), _fake_study_run(1, 146.0)], "steps_per_s": [140.0, 146.0],
                "steps_per_s_mean": 143.0, "split_us": split, "step_us": step_us,
                "split_pct": {g: 100 * v / step_us for g, v in split.items()},
                "config": {"env.id": "BipedalWalker-v3", "agent.buffer_size": 1_000_000}}
    r = {"machine": {"cpu": "Fake CPU", "cores": 2, "torch": "0.0", "commit": "fedcba9876543210", "dirty": True},
         "date": "2026-01-01 00:00 UTC", "threads": 1, "train_cmd": "/venv/bin/td3lab-train", "seeds": [0, 1],
         "sizes": {"prefill": 300_000, "steps": 25_000, "eval_every": 5000, "eval_episodes": 10,
                   "checkpoint_every": 25_000},
         "matmul_gflops": 120.0, "flops_per_update": 3e8, "gemm_us_per_step": 2500.0,
         "protocols": {"per_step": protocol, "seed_study": protocol}}
    text = format_study(r)
    assert "Fake CPU, 2 cores" in text and "the bench's fedcba9876 (dirty); the runs' 0123456789" in text
    assert "buffer of 1,000,000 rows holding 300,000" in text and "every 5,000 steps, a checkpoint every 25,000" in text
    assert "is their ratio, 2500 us a step" in text and "estimate" in text
    rows = {line.split("  ")[1]: line for line in text.splitlines() if line.startswith("  ") and line[2] != " "}
    assert rows["update: GEMM (estimate)"].count("2500 us  35.7%") == 2  # a column a protocol
    assert "1500 us  21.4%" in rows["evaluation"] and "7000 us 100.0%" in rows["step (the loop's wall)"]
    assert rows["steps/s a run"].count("140.0, 146.0 (mean 143.0)") == 2
    assert "5, 1200-step episodes" in rows["evaluations a run"]
    header = [line for line in text.splitlines() if line.strip().startswith("per_step")]
    assert header and header[0].split() == ["per_step", "seed_study"]


def test_bench_study_tiny_real_run(tmp_path):
    """The study mode end to end at tiny sizes: two real BipedalWalker runs at once from a 300-step state, 200 steps
    timed with an evaluation every 100 and a checkpoint boundary every 100. One loop, the seed study's (its state
    and its blocks are the ones the bench's runs do not have), to keep it near a minute on a loaded machine; the
    default of both loops is the parser's (test_the_study_modes_defaults_are_the_studies_values)."""
    out = tmp_path / "study.json"
    result = subprocess.run([str(Path(TRAIN).with_name("td3lab")), "bench", "--study", "--quick",
                             "--protocol", "seed_study", "--prefill", "300", "--study-steps", "200",
                             "--eval-every", "100", "--eval-episodes", "1", "--checkpoint-every", "100",
                             "--json", str(out)],
                            capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    data = json.loads(out.read_text())
    assert data["mode"] == "study" and data["protocols_timed"] == ["seed_study"] == list(data["protocols"])
    assert data["sizes"] == {"prefill": 300, "steps": 200, "eval_every": 100, "eval_episodes": 1,
                             "checkpoint_every": 100}
    assert data["gemm_us_per_step"] == pytest.approx(data["flops_per_update"] / data["matmul_gflops"] / 1e3)
    assert "estimate" in data["gemm_note"] and set(data["phase_groups"]) == set(LOOP_PHASES)
    assert {"cpu", "cores", "commit"} <= set(data["machine"])
    for p in data["protocols"].values():
        assert list(p["split_us"]) == list(GROUPS) and len(p["runs"]) == 2
        assert p["steps_per_s_mean"] == pytest.approx(sum(p["steps_per_s"]) / 2)
        assert sum(p["split_pct"].values()) == pytest.approx(100.0)
        for run in p["runs"]:
            assert run["steps"] == 200 and run["evaluations"] == 2  # at steps 400 and 500, inside the window
            # The groups add up to the loop's wall a step; steps/s is its inverse.
            assert sum(run["split_us"].values()) == pytest.approx(run["wall_s"] / 200 * 1e6, rel=1e-6)
            assert run["steps_per_s"] == pytest.approx(1e6 / sum(run["split_us"].values()), rel=1e-6)
            assert abs(run["split_us"]["unaccounted"]) < 1e-3 * sum(run["split_us"].values())
            assert run["config"]["env.id"] == "BipedalWalker-v3" and run["config"]["agent.buffer_size"] == 1_000_000
            assert run["config"]["train.eval_every"] == 100 and run["config"]["train.checkpoint_every"] == 100
            assert run["config"]["train.update_every"] == "episode" and run["config"]["train.warmup"] == "policy"
            assert run["config"]["threads"] == 1 and run["code"]["commit"] == data["machine"]["commit"]
    assert "step (the loop's wall)" in result.stdout and "steps/s a run" in result.stdout


def test_the_cpu_in_results_bench_file_names():
    assert cpu_slug("Intel(R) Xeon(R) Processor", 2) == "intel-xeon-2core"  # as results/bench/ names it
    assert cpu_slug("AMD EPYC 7B13 64-Core Processor", 2) == "amd-epyc-7b13-64-core-2core"
    assert cpu_slug("Intel(R) Core(TM) i7-8700 CPU @ 3.20GHz", 12) == "intel-core-i7-8700-12core"


def test_speed_refuses_a_json_of_the_wrong_kind_and_leaves_the_readme_as_it_was(tmp_path, capsys):
    from td3lab.tools import main

    study = sorted((REPO / "results" / "bench").glob("*_study_*.json"))[-1]
    readme = tmp_path / "README.md"
    readme.write_text("a\n<!-- results:speed:start -->\nold\n<!-- results:speed:end -->\n")
    with pytest.raises(SystemExit) as e:
        main(["speed", str(study), str(study), "--readme", str(readme)])
    assert e.value.code == 2
    assert "has no 'td3lab_steps_per_s': not the JSON of td3lab bench --json" in capsys.readouterr().err
    assert readme.read_text() == "a\n<!-- results:speed:start -->\nold\n<!-- results:speed:end -->\n"
    bench = REPO / "results" / "bench" / "2026-12-18_amd-epyc-2core.json"
    with pytest.raises(SystemExit) as e:
        main(["speed", str(bench), str(study), "--readme", str(readme)])
    assert e.value.code == 0
    text = readme.read_text()
    assert text.startswith("a\n<!-- results:speed:start (td3lab speed ") and "| end to end, one run |" in text
    assert text.endswith("<!-- results:speed:end -->\n")


def test_speed_compare_puts_a_pairs_figures_in_its_block_and_refuses_bad_input(tmp_path, capsys):
    """Study-mode benches two by two: a row a loop with each side's runs' code, steps/s and the ratio of the means,
    computed here from a synthetic pair; an odd count or a JSON of the wrong kind exits 2 and leaves the page."""
    import json

    from td3lab.tools import main

    def study(commit, steps_per_s, gflops):
        run = {"code": {"commit": commit, "dirty": False}}
        split = {"env": 300.0, "update: GEMM (estimate)": 4000.0, "update: rest": 1000.0, "evaluation": 500.0}
        return {"date": "2026-12-18 10:00 UTC", "machine": {"cpu": "AMD EPYC"}, "sizes": {"steps": 25000},
                "matmul_gflops": gflops, "protocols": {"per_step": {
                    "runs": [run, run], "steps_per_s": steps_per_s,
                    "steps_per_s_mean": sum(steps_per_s) / 2, "split_us": split}}}
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps(study("a" * 40, [130.0, 150.0], 70.0)))
    b.write_text(json.dumps(study("b" * 40, [100.0, 100.0], 65.0)))
    page = tmp_path / "speed.md"
    before = "x\n<!-- results:cmp:start -->\nold\n<!-- results:cmp:end -->\ny\n"
    page.write_text(before)
    for args, err in (([str(a)], "jsons: 1 paths given; allowed: pairs"),
                      ([str(a), str(page)], "cannot be read as JSON"),
                      ([str(a), str(tmp_path / "none.json")], "cannot be read as JSON")):
        with pytest.raises(SystemExit) as e:
            main(["speed-compare", *args, "--readme", str(page), "--name", "cmp"])
        assert e.value.code == 2 and err in capsys.readouterr().err
        assert page.read_text() == before
    (tmp_path / "bench.json").write_text(json.dumps({"td3lab_steps_per_s": 1.0}))
    with pytest.raises(SystemExit) as e:
        main(["speed-compare", str(a), str(tmp_path / "bench.json"), "--readme", str(page), "--name", "cmp"])
    assert e.value.code == 2 and "has no 'protocols'" in capsys.readouterr().err and page.read_text() == before
    with pytest.raises(SystemExit) as e:  # a page that does not exist: named, exit 2, no traceback
        main(["speed-compare", str(a), str(b), "--readme", str(tmp_path / "nowhere.md"), "--name", "cmp"])
    assert e.value.code == 2 and "nowhere.md: no such file; allowed: an existing markdown page" in \
        capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        main(["speed-compare", str(a), str(b), "--readme", str(page), "--name", "cmp"])
    assert e.value.code == 0
    text = page.read_text()
    assert text.startswith(f"x\n<!-- results:cmp:start (td3lab speed-compare {a} {b} --readme {page} --name cmp) -->")
    assert text.endswith("<!-- results:cmp:end -->\ny\n")
    row = ("| 2026-12-18 10:00 UTC, AMD EPYC, 25k-step window | `per_step` | aaaaaaa: 130.0, 150.0 (**140.0**) "
           "| bbbbbbb: 100.0, 100.0 (**100.0**) | 1.40 | 70.0, 65.0 | 5000, 5000 | 500, 500 |")
    assert row in text and "n = 2 runs a side" in text and "one CPU kind" in text


def test_bench_text_writes_a_benchs_text_back_from_its_json_and_refuses_bad_input(tmp_path, capsys):
    """A bench JSON of each kind prints the text its bench printed, fenced, between the page's markers (checked
    on an --envs JSON made here); not JSON, a JSON of no bench's kind, or one missing a field its kind needs exits
    2 naming the file and what is allowed, and leaves the page as it was."""
    import json

    from td3lab.tools import main

    envs = {"train_steps": 5000, "threads": 1, "cpu": "AMD EPYC", "reference": "bipedal_walker",
            "envs": {"bipedal_walker": {"steps_per_s": 150.0, "ratio_to_reference": 1.0},
                     "hopper": {"steps_per_s": 180.0, "ratio_to_reference": 1.2}}}
    good, page = tmp_path / "envs.json", tmp_path / "speed.md"
    good.write_text(json.dumps(envs))
    before = "x\n<!-- results:b:start -->\nold\n<!-- results:b:end -->\ny\n"
    page.write_text(before)
    (tmp_path / "other.json").write_text(json.dumps({"date": "2026-12-18"}))
    (tmp_path / "short.json").write_text(json.dumps({"envs": {}}))
    for path, err in ((page, "cannot be read as JSON"),
                      (tmp_path / "other.json", "is not a bench's JSON; allowed: the JSON of td3lab bench --study"),
                      (tmp_path / "short.json", "incomplete as the JSON of td3lab bench --envs --json (KeyError")):
        with pytest.raises(SystemExit) as e:
            main(["bench-text", str(path), "--readme", str(page), "--name", "b"])
        assert e.value.code == 2 and f"td3lab bench-text: {path}" in (out := capsys.readouterr().err) and err in out
        assert page.read_text() == before
    with pytest.raises(SystemExit) as e:
        main(["bench-text", str(good), "--readme", str(page), "--name", "b"])
    assert e.value.code == 0
    assert page.read_text() == (
        f"x\n<!-- results:b:start (td3lab bench-text {good} --readme {page} --name b) -->\n```text\n"
        "env steps/s of a baseline run past its warm-up (5000 steps, 1 thread, one run at a time; AMD EPYC); ratio to "
        "bipedal_walker, measured first and last\n"
        "  bipedal_walker      150.0 steps/s   x1.00\n"
        "  hopper              180.0 steps/s   x1.20\n```\n<!-- results:b:end -->\ny\n")


def test_format_results_leaves_out_the_rows_a_json_predates():
    """A bench JSON written before the episode schedule and SB3 flushed were measured prints no row for either
    (not 'not installed', which says SB3 was missing); one that measured SB3 as missing (None) says so."""
    import json

    from td3lab.bench.report import format_results

    old = json.loads((REPO / "results" / "bench" / "2026-12-15_intel-xeon-2core.json").read_text())
    text = format_results(old)
    assert "train.update_every=episode" not in text and "SB3 TD3, denormals flushed" not in text
    assert "SB3 TD3 end to end, same state             105.8 env steps/s (109.9, 105.8, 96.3)" in text
    assert "td3lab / SB3 (median of pairs)             1.96x vs SB3 default" in text
    text = format_results({**old, "sb3_flushed_steps_per_s": None})
    assert "SB3 TD3, denormals flushed                 not installed" in text
