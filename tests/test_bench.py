"""`td3lab bench`: a cheap smoke test of every field, and its pieces on numbers worked out by hand.

Speed is reported, never asserted.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
from helpers import TINY, TRAIN, compose_cfg

from td3lab import train
from td3lab.bench.end_to_end import episodes_steps_per_s
from td3lab.bench.phases import step_breakdown
from td3lab.bench.roofline import update_flops
from td3lab.config import AgentConfig


def test_bench_quick_writes_every_field(tmp_path):
    out = tmp_path / "bench.json"
    result = subprocess.run([str(Path(TRAIN).with_name("td3lab")), "bench", "--quick", "--repeats", "1",
                             "--prefill", "3000", "--json", str(out)], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    data = json.loads(out.read_text())
    for key in ("roofline_updates_per_s", "update_per_s", "readable_update_per_s", "roofline_fraction",
                "td3lab_steps_per_s", "sb3_steps_per_s", "ratio_vs_sb3", "two_run_steps_per_s", "two_run_scaling",
                "matmul_gflops", "episode_schedule_steps_per_s", "episode_vs_step"):
        assert isinstance(data[key], float), key
    assert data["prefill_rows"] == 3000 and data["matmul_gflops"] == max(data["matmul_gflops_by_kind"].values())
    parts = data["step_breakdown_us"]
    assert {"acting", "env step", "buffer add", "batch sampling", "update: critic only",
            "update: critic, actor, targets", "loss logging", "unaccounted"} <= set(parts)
    # The parts add up to the step the loop measured: the td3lab figure is that step's inverse.
    assert sum(parts.values()) == pytest.approx(1e6 / data["td3lab_steps_per_s"], rel=1e-6)
    assert set(data["targets"]) == {"ratio_vs_sb3", "roofline_fraction", "two_run_scaling"}
    assert data["episode_vs_step"] == pytest.approx(
        data["samples"]["episode_schedule"][0] / data["samples"]["td3lab"][0])
    assert "train.update_every=episode" in result.stdout
    assert "td3lab / SB3" in result.stdout and "where the time goes" in result.stdout and "targets:" in result.stdout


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
