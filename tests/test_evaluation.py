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
                   tails=[0.0, 0.4])
    assert e.columns() == {"eval_mean": 2.0, "eval_std": 1.0, "eval_min": 1.0, "eval_max": 3.0,
                           "eval_length_mean": 15.0, "q_estimate": 1.0, "mc_return": 1.8, "mc_return_tail": 0.2}
