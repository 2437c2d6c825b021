"""Every ablation composes to the values it names, and trains a few hundred steps of BipedalWalker-v3."""

from __future__ import annotations

import pandas as pd
import pytest
from helpers import ABLATIONS, compose_cfg, run_cli

from td3lab import train

# What each ablation must resolve to (every other agent value stays the paper's).
EXPECTED = {
    "baseline": {},
    "no_target_noise": {"target_policy_noise": 0.0},
    "no_exploration_noise": {"exploration_noise": 0.0},
    "small_tau": {"tau": 0.0005},
    "policy_delay_1": {"policy_delay": 1},
    "policy_delay_3": {"policy_delay": 3},
    "single_critic": {"twin_critics": False},
    "ddpg_like": {"twin_critics": False, "policy_delay": 1, "target_policy_noise": 0.0},
}
PAPER = {"tau": 0.005, "policy_delay": 2, "target_policy_noise": 0.2, "target_noise_clip": 0.5,
         "exploration_noise": 0.1, "twin_critics": True, "start_steps": 1000, "gamma": 0.99, "batch_size": 100}


def test_every_ablation_file_is_known():
    assert set(ABLATIONS) == set(EXPECTED)


@pytest.mark.parametrize("ablation", ABLATIONS)
def test_ablation_resolves_to_its_values(ablation):
    cfg = compose_cfg([f"ablation={ablation}"])
    assert cfg.name == ablation
    assert cfg.description and "\n" not in cfg.description
    agent = vars(cfg.agent)
    for key, paper_value in PAPER.items():
        assert agent[key] == EXPECTED[ablation].get(key, paper_value), key


@pytest.mark.parametrize("ablation", ABLATIONS)
def test_ablation_trains_on_bipedal_walker(ablation, tmp_path):
    cfg = compose_cfg([f"ablation={ablation}", "agent.start_steps=100", "train.total_steps=300",
                       "train.eval_every=300", "train.eval_episodes=1", "train.log_losses_every=50"])
    status, _ = train.run(cfg, tmp_path)
    assert status["state"] == "completed" and status["global_step"] == 300
    losses = pd.read_csv(tmp_path / "losses.csv")
    assert losses["updates"].tolist() == [50, 100, 150, 200]
    assert losses["critic_loss"].notna().all()
    assert len(pd.read_csv(tmp_path / "evals.csv")) == 1


def test_cli_examples_of_the_issue(tmp_cwd):
    """`--cfg job` prints the composed config; a run's directory follows runs/<study>/<name>/seed_<k>."""
    out = run_cli(["--cfg", "job", "ablation=policy_delay_3"], cwd=tmp_cwd)
    assert out.returncode == 0 and "policy_delay: 3" in out.stdout and "name: policy_delay_3" in out.stdout
    res = run_cli(["ablation=no_target_noise", "seed=3", "agent.hidden_sizes=[16]", "agent.start_steps=100",
                   "train.total_steps=200", "train.eval_episodes=1"], cwd=tmp_cwd)
    assert res.returncode == 0, res.stderr
    run_dir = tmp_cwd / "runs" / "BipedalWalker-v3" / "no_target_noise" / "seed_3"
    assert (run_dir / "status.json").exists() and (run_dir / ".hydra" / "overrides.yaml").exists()
    assert "target_policy_noise: 0.0" in (run_dir / "config.yaml").read_text()
    help_text = run_cli(["--help"], cwd=tmp_cwd).stdout
    assert "agent.policy_delay = 2" in help_text and "critic updates" in help_text
