"""The TD3 paper's MuJoCo tasks (the `mujoco` extra): each env config composes, trains a few hundred steps with an
evaluation and leaves a complete run dir, its sizes taken from the env; `td3lab enjoy` renders one offscreen."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pandas as pd
import pytest
import torch
from helpers import TRAIN, compose_cfg

from td3lab import schema, train

pytest.importorskip("mujoco", reason="the mujoco extra (make setup installs it)")

# env config -> (id, observation size, action size, gymnasium's reward_threshold: the default solve_threshold)
MUJOCO = {"half_cheetah": ("HalfCheetah-v5", 17, 6, 4800.0), "hopper": ("Hopper-v5", 11, 3, 3800.0),
          "walker2d": ("Walker2d-v5", 17, 6, None), "ant": ("Ant-v5", 105, 8, 6000.0)}


@pytest.mark.parametrize("env", MUJOCO)
def test_a_mujoco_env_trains_and_evaluates_into_a_complete_run_dir(env, tmp_path):
    env_id, obs_dim, act_dim, threshold = MUJOCO[env]
    cfg = compose_cfg([f"env={env}", "agent.hidden_sizes=[32,32]", "agent.start_steps=200", "agent.batch_size=32",
                       "train.total_steps=1200", "train.eval_every=1200", "train.eval_episodes=1",
                       "train.log_losses_every=500"])
    assert cfg.env.id == env_id and cfg.env.solve_threshold == threshold
    status, _ = train.run(cfg, tmp_path)
    assert status["state"] == schema.COMPLETED and status["global_step"] == 1200
    assert {schema.CONFIG, schema.STATUS, schema.PROVENANCE, schema.EPISODES, schema.EVALS, schema.LOSSES} <= \
        {p.name for p in tmp_path.iterdir()}
    episodes = pd.read_csv(tmp_path / schema.EPISODES)
    # Episodes end at the 1,000-step time limit at the latest (HalfCheetah's always do), or by a fall before it.
    assert len(episodes) >= 1 and episodes["length"].sum() <= 1200 and (episodes["length"] <= 1000).all()
    assert (episodes["terminated"].astype(bool) | (episodes["length"] == 1000)).all()
    evals = pd.read_csv(tmp_path / schema.EVALS)
    assert evals["global_step"].tolist() == [1200] and evals["eval_length_mean"].iloc[0] <= 1000
    assert pd.read_csv(tmp_path / schema.LOSSES)["updates"].tolist() == [500, 1000]
    state = torch.load(tmp_path / "checkpoints" / "latest.pt", weights_only=False)
    first = next(v for k, v in state["agent"]["actor"].items() if k.endswith("weight"))
    assert tuple(first.shape) == (32, obs_dim)  # the network's sizes come from the env, not from code
    last = [v for k, v in state["agent"]["actor"].items() if k.endswith("weight")][-1]
    assert last.shape[0] == act_dim
    assert json.loads((tmp_path / schema.STATUS).read_text())["solve_threshold"] == threshold


def test_enjoy_renders_a_mujoco_policy_offscreen_or_says_what_to_install(tmp_path):
    """With EGL (this machine's Mesa has it) the GIF is written; with a GL backend that is not there, one line
    names what to install, and nothing is written."""
    cfg = compose_cfg(["env=hopper", "agent.hidden_sizes=[16]", "agent.start_steps=100", "train.total_steps=200",
                       "train.eval_every=200", "train.eval_episodes=1"])
    run_dir = tmp_path / "run"
    train.run(cfg, run_dir)
    td3lab = str(Path(TRAIN).with_name("td3lab"))
    gif = tmp_path / "hopper.gif"
    ok = subprocess.run([td3lab, "enjoy", str(run_dir), "--episodes", "1", "--max-steps", "20", "--out", str(gif)],
                        capture_output=True, text=True, timeout=300, cwd=tmp_path, env={**os.environ,
                                                                          "MUJOCO_GL": "egl"})
    if ok.returncode != 0 and "needs an offscreen OpenGL" in ok.stderr:
        pytest.skip(f"no EGL on this machine: {ok.stderr.strip()}")
    assert ok.returncode == 0, ok.stderr
    from PIL import Image

    with Image.open(gif) as im:
        assert im.n_frames >= 2 and im.size == (480, 480)
    bad = tmp_path / "none.gif"
    r = subprocess.run([td3lab, "enjoy", str(run_dir),
                        "--episodes", "1", "--max-steps", "5", "--out", str(bad)], capture_output=True, text=True,
                       timeout=300, cwd=tmp_path, env={**os.environ, "MUJOCO_GL": "osmesa"})
    if r.returncode == 0:
        pytest.skip("this machine has OSMesa too: the missing-GL message cannot be provoked here")
    assert "needs an offscreen OpenGL" in r.stderr and "MUJOCO_GL=osmesa" in r.stderr and "libegl1" in r.stderr
    assert r.stderr.strip().count("\n") == 0 and not bad.exists()


# Measured (seed 0, 5 evaluation episodes): -432 at 5k steps, 407 at 10k and 1635 at 15k when this test was written;
# 408, 596 and 770 in a later fresh-clone CI run; -527, -326 and 936 on an AMD EPYC machine, twice, the same to the
# last digit; -373, 45 and 446 on the AMD EPYC once the twin critics were multiplied one after the other (9ed5222:
# the same update to float rounding, another draw; the code before it gave 936 there again). A run is
# bit-reproducible on one kind of CPU with one order of the update's products and another draw otherwise, so the
# bound leaves room for the draws (446-1,635 at 15k so far). The untrained policy evaluates at -300 to -600; a TD3
# that does not learn stays below 0.
HALF_CHEETAH_BOUND = 300.0


@pytest.mark.slow
def test_td3_learns_half_cheetah_in_15k_steps(tmp_path):
    """The cheapest of the four (the fastest simulation, no early termination): a clear rise in 15k steps."""
    cfg = compose_cfg(["env=half_cheetah", "seed=0", "train.total_steps=15000", "train.eval_every=5000",
                       "train.eval_episodes=5"])
    status, _ = train.run(cfg, tmp_path)
    evals = pd.read_csv(tmp_path / schema.EVALS)
    assert evals["global_step"].tolist() == [5000, 10000, 15000]
    assert status["last_eval"] >= HALF_CHEETAH_BOUND, evals[["global_step", "eval_mean"]].to_string()
    assert status["last_eval"] > evals["eval_mean"].iloc[0] + 250.0  # a rise, not a lucky start


def test_the_td3_papers_sweep_composes_on_a_mujoco_env():
    """`+sweep=td3_paper env=hopper`: the paper's five rows, each on Hopper-v5 at the paper's 1M steps."""
    from hydra import compose, initialize_config_dir

    from td3lab.config import register_configs
    from td3lab.paths import CONF_DIR, SWEEPS_DIR
    from td3lab.sweep import register_sweeps

    register_configs()
    register_sweeps(SWEEPS_DIR)
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=["+sweep=td3_paper", "env=hopper"], return_hydra_config=True)
    assert cfg.env.id == "Hopper-v5" and cfg.train.total_steps == 1_000_000
    ablations = cfg.hydra.sweeper.params.ablation.split(",")
    assert ablations == ["baseline", "single_critic", "no_target_noise", "policy_delay_1", "ddpg_like"]
    for ablation in ablations:
        assert compose_cfg(["+sweep=td3_paper", "env=hopper", f"ablation={ablation}"]).env.id == "Hopper-v5"
