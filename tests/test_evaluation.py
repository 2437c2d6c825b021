"""The evaluation (evaluation.py): episodes stepped together give one-after-another's numbers to the last bit."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from td3lab.config import AgentConfig
from td3lab.envs import EpisodeEnv, action_bounds, dims
from td3lab.evaluation import Evaluator
from td3lab.td3 import TD3
from td3lab.td3_fast import FastTD3


def _agent(impl, env_id: str, hidden_sizes=(64, 48)):
    env = EpisodeEnv(env_id)
    bounds, (obs_dim, act_dim) = action_bounds(env), dims(env)
    torch.manual_seed(3)
    agent = impl(obs_dim, act_dim, bounds.low, bounds.high, AgentConfig(hidden_sizes=list(hidden_sizes)))
    env.close()
    return agent


def _evaluate(agent, env_id: str, episodes: int, batched: bool):
    evaluator = Evaluator(EpisodeEnv(env_id), episodes, seed=7, gamma=0.99, batched=batched)
    try:
        return evaluator(agent), evaluator.batched
    finally:
        evaluator.close()
        evaluator.envs[0].close()


@pytest.mark.parametrize("impl", [FastTD3, TD3], ids=["fast", "readable"])
@pytest.mark.parametrize("env_id", ["Pendulum-v1", "BipedalWalker-v3"])
def test_episodes_stepped_together_equal_one_after_another_to_the_bit(impl, env_id):
    """Pendulum's episodes are all cut by the time limit (the tail estimate), BipedalWalker's untrained walker falls
    (terminated) at different steps, so episodes leave the batch one by one."""
    agent = _agent(impl, env_id)
    together, batched = _evaluate(agent, env_id, 4, batched=True)
    print(f"{env_id}: batched forward used: {batched}")
    alone, _ = _evaluate(agent, env_id, 4, batched=False)
    assert together == alone  # every list, float for float
    assert len(set(alone.returns)) == 4  # four different episodes
    if env_id == "Pendulum-v1":
        assert alone.lengths == [200] * 4 and all(t != 0.0 for t in alone.tails)


def test_the_study_networks_batched_forward_is_used_where_it_agrees():
    """BipedalWalker with the study's 400-300 networks: each row of the batched forward equals the single-row
    forward, so the evaluator steps its episodes with it (Pendulum's small layers, above, take torch's small-bmm
    kernel, whose sums run in another order: there it acts row by row)."""
    from td3lab.provenance import cpu_model

    agent = _agent(FastTD3, "BipedalWalker-v3", hidden_sizes=(400, 300))
    together, batched = _evaluate(agent, "BipedalWalker-v3", 3, batched=True)
    if not batched:
        pytest.skip(f"on this CPU ({cpu_model()}) the batched forward differs from the single-row one: "
                    "the evaluation acts row by row here")
    alone, _ = _evaluate(agent, "BipedalWalker-v3", 3, batched=False)
    assert together == alone


def test_a_batched_forward_that_differs_is_not_used():
    """An agent whose batched actions are off by a rounding step: the evaluator sees it on its first observations
    and acts row by row, so the numbers are still one-after-another's."""
    agent = _agent(FastTD3, "Pendulum-v1")
    exact = agent.act_each
    agent.act_each = lambda obs: np.nextafter(exact(obs), np.float32(np.inf))
    together, batched = _evaluate(agent, "Pendulum-v1", 3, batched=True)
    alone, _ = _evaluate(agent, "Pendulum-v1", 3, batched=False)
    assert batched is False and together == alone


def test_the_columns_are_the_episodes_statistics():
    from td3lab.evaluation import Evaluation

    e = Evaluation(returns=[1.0, 3.0], lengths=[10, 20], q_estimates=[0.5, 1.5], mc_returns=[0.9, 2.7],
                   tails=[0.0, 0.4], at_bounds=[3, 0], action_dim=2)
    # eval_at_bounds pools every component of every step: 3 of (10 + 20) x 2, not the mean of 3/20 and 0/40.
    assert e.columns() == {"eval_mean": 2.0, "eval_std": 1.0, "eval_min": 1.0, "eval_max": 3.0,
                           "eval_length_mean": 15.0, "q_estimate": 1.0, "mc_return": 1.8, "mc_return_tail": 0.2,
                           "eval_at_bounds": 0.05}


class ConstantPolicy:
    """A stand-in agent that sends the same action at every step (rows alike in the batched forward)."""

    def __init__(self, action) -> None:
        self.action = np.asarray(action, dtype=np.float32)
        self.sent = self.action.copy()

    def act(self, obs):
        return self.action

    def act_each(self, obs):
        return np.tile(self.action, (len(obs), 1))

    def q_value(self, obs, action) -> float:
        return 0.0


@pytest.mark.parametrize("batched", [True, False], ids=["together", "one_after_another"])
@pytest.mark.parametrize("action, fraction", [
    ([1.0, -1.0, 0.5, 1 - 1e-7], 0.75),  # both bounds, and within 1e-6 of one; 0.5 is not
    ([2.0, -3.0, 0.0, 0.999], 0.5),  # clipped to 1 and -1 as the env does: at the bounds; 0.999 is 1e-3 off
    ([0.3, -0.2, 0.0, 1 - 1e-5], 0.0),
], ids=["three_of_four", "clipped", "none"])
def test_eval_at_bounds_is_the_fraction_of_action_components_at_the_bounds(action, fraction, batched):
    """BipedalWalker's four torques in [-1, 1]; a constant action falls at different steps in each episode, and
    every step counts the same fraction of its components, so the evaluation's is that fraction exactly. The
    action the env is sent is left as the policy gave it (the count clips a copy)."""
    policy = ConstantPolicy(action)
    result, used_batched = _evaluate(policy, "BipedalWalker-v3", 3, batched=batched)
    assert used_batched is batched and len(set(result.lengths)) > 1
    assert result.columns()["eval_at_bounds"] == fraction
    assert result.at_bounds == [round(fraction * 4 * n) for n in result.lengths]
    assert np.array_equal(policy.action, policy.sent)


def test_a_real_runs_evals_record_eval_at_bounds_and_an_independent_rollout_agrees(tmp_path):
    """A short Pendulum run: every evaluation row has eval_at_bounds in [0, 1] (there is no switch that leaves it
    out). Its final actor, rolled out again by a plain loop written here (each episode from the run's eval seed,
    the torque clipped to [-2, 2] and compared with the bounds by hand), gives the last row's eval_mean and
    eval_at_bounds: the count read the actions the evaluation stepped and changed none of them. That training is
    untouched by the evaluation is test_loop's test_evaluation_is_fixed_and_does_not_touch_training."""
    import pandas as pd
    from helpers import TINY, compose_cfg, make_trainer

    from td3lab.envs import eval_reset_seed
    from td3lab.schema import EVAL_COLUMNS

    cfg = compose_cfg(["env=pendulum", *TINY, "train.total_steps=800", "train.eval_every=200",
                       "train.eval_episodes=2", "agent.actor_lr=0.05"])
    trainer = make_trainer(cfg, tmp_path)
    trainer.train()
    trainer.rd.close()
    evals = pd.read_csv(tmp_path / "evals.csv")
    assert tuple(evals.columns) == EVAL_COLUMNS and len(evals) == 4
    assert evals["eval_at_bounds"].notna().all() and evals["eval_at_bounds"].between(0.0, 1.0).all()

    env, returns, at_bound, steps = EpisodeEnv("Pendulum-v1"), [], 0, 0
    for i in range(cfg.train.eval_episodes):
        obs, _ = env.reset(seed=eval_reset_seed(cfg.seed, i))
        total, done = 0.0, False
        while not done:
            action = trainer.agent.act(obs)
            torque = min(max(float(action[0]), -2.0), 2.0)
            at_bound += abs(torque - 2.0) <= 1e-6 or abs(torque + 2.0) <= 1e-6
            steps += 1
            obs, reward, terminated, truncated, _ = env.step(action)
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    env.close()
    print(f"eval_at_bounds by evaluation: {evals['eval_at_bounds'].tolist()}")
    assert evals["eval_mean"].iloc[-1] == float(np.mean(returns))
    assert evals["eval_at_bounds"].iloc[-1] == at_bound / steps
