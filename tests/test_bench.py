"""`td3lab bench --quick` runs and writes every field (speed is reported, never asserted)."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

from conftest import TRAIN


def test_bench_quick_writes_json(tmp_path):
    out = tmp_path / "bench.json"
    result = subprocess.run([str(Path(TRAIN).with_name("td3lab")), "bench", "--quick", "--repeats", "1",
                             "--json", str(out)], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    data = json.loads(out.read_text())
    for key in ("roofline_updates_per_s", "update_per_s", "roofline_fraction", "td3lab_steps_per_s",
                "sb3_steps_per_s", "ratio_vs_sb3", "two_run_steps_per_s", "two_run_scaling", "matmul_gflops"):
        assert isinstance(data[key], float) and data[key] > 0, key
    s = data["samples"]
    assert data["two_run_scaling"] == s["two_run_aggregate"][0] / s["td3lab"][0]
    assert data["ratio_vs_sb3"] == s["td3lab"][0] / s["sb3"][0]
    assert data["roofline_fraction"] == data["update_per_s"] / data["roofline_updates_per_s"]
    assert {"cpu", "cores", "python", "torch", "stable_baselines3"} <= set(data["machine"])
    assert set(data["step_breakdown_us"]) == {"env step", "acting", "buffer add", "batch sampling", "critic update",
                                              "actor update", "target update", "loss logging"}
    assert "td3lab / SB3" in result.stdout and "where the time goes" in result.stdout


def test_update_flops_by_hand():
    from td3lab.bench import update_flops
    from td3lab.config import AgentConfig

    # One hidden layer of 2, batch 1, obs 1, act 1, one critic, delay 1:
    # actor layers 1x2, 2x1 -> fa = 2*(2 + 2) = 8; critic layers 2x2, 2x1 -> fc = 2*(4 + 2) = 12.
    # target fa + fc = 20; critic fc + 2 fc = 36; actor fa + fc + fc + 2 fa = 48.
    cfg = AgentConfig(hidden_sizes=[2], batch_size=1, twin_critics=False, policy_delay=1)
    assert update_flops(cfg, obs_dim=1, act_dim=1) == 20 + 36 + 48
    # The study's shapes: about 300 MFLOP (STUDY.md counts 316 with the critic weight gradients of the actor
    # step, which td3lab does not compute).
    assert 295e6 < update_flops(AgentConfig()) < 310e6
