"""TD3's math against numbers worked out by hand on tiny networks."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from torch import nn

from td3lab.buffer import Batch
from td3lab.config import AgentConfig
from td3lab.schedule import PerStep
from td3lab.td3 import TD3, polyak_update, smoothed_target_action, td_target
from td3lab.td3_fast import FastTD3

# Every hand-computed update runs on both updates: the readable one and the fast one that trains.
IMPLS = pytest.mark.parametrize("impl", [TD3, FastTD3], ids=["readable", "fast"])


def test_td_target_takes_min_of_twins_and_stops_at_termination():
    reward = torch.tensor([[1.0], [2.0]])
    not_done = torch.tensor([[1.0], [0.0]])
    q1, q2 = torch.tensor([[10.0], [5.0]]), torch.tensor([[8.0], [7.0]])
    # min(10, 8) = 8: 1 + 0.5 * 8 = 5; the second transition terminated: y = r = 2.
    assert td_target(reward, not_done, torch.stack([q1, q2]), 0.5).tolist() == [[5.0], [2.0]]
    # One critic: its own value, 1 + 0.5 * 10 = 6.
    assert td_target(reward, not_done, q1[None], 0.5).tolist() == [[6.0], [2.0]]


def test_smoothing_noise_is_clipped_then_action_clipped_to_bounds():
    target_action = torch.tensor([[0.9, -0.2, 0.0]])
    noise = torch.tensor([[0.7, -0.1, -2.0]])
    c = torch.full((3,), 0.5)
    low, high = torch.full((3,), -1.0), torch.full((3,), 1.0)
    out = smoothed_target_action(target_action, noise, c, low, high)
    # 0.9 + clip(0.7) = 0.9 + 0.5 = 1.4 -> 1.0; -0.2 - 0.1 = -0.3; 0 + clip(-2) = -0.5
    assert torch.allclose(out, torch.tensor([[1.0, -0.3, -0.5]]))


def test_polyak_formula():
    online, target = nn.Linear(1, 1), nn.Linear(1, 1)
    with torch.no_grad():
        online.weight.fill_(3.0), online.bias.fill_(-1.0)
        target.weight.fill_(1.0), target.bias.fill_(1.0)
    polyak_update(target, online, 0.1)
    # 0.1 * 3 + 0.9 * 1 = 1.2; 0.1 * -1 + 0.9 * 1 = 0.8
    assert target.weight.item() == pytest.approx(1.2)
    assert target.bias.item() == pytest.approx(0.8)


# -- the real update on networks set by hand -----------------------------------------------

def _set_constant(mlp: nn.Sequential, value: float) -> None:
    """Make an MLP output ``value`` whatever its input: zero weights, the value in the last bias."""
    with torch.no_grad():
        for p in mlp.parameters():
            p.zero_()
        mlp[-1].bias.fill_(value)


def _set_critic_constant(critic, k: int, value: float) -> None:
    """Make critic member ``k`` output ``value`` whatever its input."""
    with torch.no_grad():
        for w, b in zip(critic.weights, critic.biases, strict=True):
            w[k].zero_(), b[k].zero_()
        critic.biases[-1][k].fill_(value)


def _set_critic_q_equals_action(critic, k: int, obs_dim: int) -> None:
    """A 1-unit critic member with Q(s, a) = relu(a + 10) - 10 = a for a in [-1, 1]."""
    _set_critic_constant(critic, k, 0.0)
    with torch.no_grad():
        critic.weights[0][k][obs_dim, 0] = 1.0
        critic.biases[0][k][0, 0] = 10.0
        critic.weights[1][k][0, 0] = 1.0
        critic.biases[1][k][0, 0] = -10.0


def _agent(impl=TD3, low=-1.0, high=1.0, **overrides) -> TD3:
    cfg = AgentConfig(hidden_sizes=[1], gamma=0.9, **overrides)
    return impl(obs_dim=1, act_dim=1, low=np.array([low]), high=np.array([high]), cfg=cfg)


BATCH = Batch(obs=torch.zeros(2, 1), action=torch.zeros(2, 1), reward=torch.tensor([[1.0], [-1.0]]),
              next_obs=torch.zeros(2, 1), not_done=torch.tensor([[1.0], [0.0]]))


@pytest.mark.parametrize("twin, expected", [
    # Twins: Q1' = 3, Q2' = 2 -> min 2; y = [1 + 0.9 * 2, -1] = [2.8, -1] (the second transition terminated).
    # Online Q1 = 0.5, Q2 = 1.0: loss = ((0.5-2.8)^2 + (0.5+1)^2)/2 + ((1-2.8)^2 + (1+1)^2)/2 = 3.77 + 3.62.
    (True, 7.39),
    # One critic: y = [1 + 0.9 * 3, -1] = [3.7, -1]; loss = ((0.5-3.7)^2 + (0.5+1)^2)/2 = 6.245.
    (False, 6.245),
])
@IMPLS
def test_update_critic_loss_uses_min_of_target_twins(impl, twin, expected):
    agent = _agent(impl, twin_critics=twin, target_policy_noise=0.0)
    for k, value in zip(range(agent.critic.n), (3.0, 2.0), strict=False):
        _set_critic_constant(agent.critic_target, k, value)
    for k, value in zip(range(agent.critic.n), (0.5, 1.0), strict=False):
        _set_critic_constant(agent.critic, k, value)
    out = agent.update(BATCH, policy_due=False)
    assert out["critic_loss"].item() == pytest.approx(expected, abs=1e-5)
    assert out["q_mean"].item() == pytest.approx(0.5)


@IMPLS
def test_update_target_uses_clipped_smoothing_noise(impl):
    # Noise std 1.0 (x max_action 1), clip 0.5; the target actor outputs 0.9; Q' = a' exactly.
    agent = _agent(impl, twin_critics=False, target_policy_noise=1.0, target_noise_clip=0.5)
    _set_constant(agent.actor_target.net, math.atanh(0.9))
    _set_critic_q_equals_action(agent.critic_target, 0, obs_dim=1)
    _set_critic_constant(agent.critic, 0, 0.0)
    batch = Batch(obs=torch.zeros(6, 1), action=torch.zeros(6, 1), reward=torch.arange(6.0).unsqueeze(1),
                  next_obs=torch.zeros(6, 1), not_done=torch.ones(6, 1))
    torch.manual_seed(3)
    noise = torch.randn(6, 1)
    a_next = (0.9 + noise.clamp(-0.5, 0.5)).clamp(-1.0, 1.0)
    assert (noise > 0.5).any() and (noise < -0.5).any() and (noise.abs() < 0.1).any(), "seed exercises both clips"
    y = batch.reward + 0.9 * a_next
    torch.manual_seed(3)
    out = agent.update(batch, policy_due=False)
    assert out["critic_loss"].item() == pytest.approx(float((y ** 2).mean()), abs=1e-5)
    # Without the clips the loss would differ: the test can tell them apart.
    y_unclipped = batch.reward + 0.9 * (0.9 + noise)
    assert abs(float((y_unclipped ** 2).mean()) - out["critic_loss"].item()) > 1e-2


@pytest.mark.parametrize("delay", [1, 2, 3])
@IMPLS
def test_actor_and_all_targets_move_only_every_policy_delay_updates(impl, delay):
    torch.manual_seed(0)
    cfg = AgentConfig(hidden_sizes=[8], policy_delay=delay)
    agent = impl(obs_dim=3, act_dim=2, low=-np.ones(2), high=np.ones(2), cfg=cfg)
    batch = Batch(torch.randn(16, 3), torch.rand(16, 2) * 2 - 1, torch.randn(16, 1), torch.randn(16, 3),
                  torch.ones(16, 1))

    def flat(m: nn.Module) -> torch.Tensor:
        return torch.cat([p.detach().flatten().clone() for p in m.parameters()])

    for k in range(1, 7):
        before = {n: flat(getattr(agent, n)) for n in ("actor", "critic", "actor_target", "critic_target")}
        delayed_step = k % delay == 0
        assert PerStep(0, delay).policy_due(k, 0) == delayed_step
        out = agent.update(batch, PerStep(0, delay).policy_due(agent.updates + 1, 0))
        moved = {n: not torch.equal(before[n], flat(getattr(agent, n))) for n in before}
        assert moved == {"actor": delayed_step, "critic": True, "actor_target": delayed_step,
                         "critic_target": delayed_step}, f"update {k}"
        assert ("actor_loss" in out) == delayed_step


@IMPLS
@pytest.mark.parametrize("target, online", [("critic_target", "critic"), ("actor_target", "actor")])
def test_targets_follow_polyak_after_a_delayed_step(impl, target, online):
    """tau 0.25, delay 1: after one update each target is 0.25 x its online net + 0.75 x what it was, and moved."""
    torch.manual_seed(0)
    agent = impl(obs_dim=3, act_dim=2, low=-np.ones(2), high=np.ones(2),
                 cfg=AgentConfig(hidden_sizes=[8], policy_delay=1, tau=0.25))
    batch = Batch(torch.randn(4, 3), torch.zeros(4, 2), torch.ones(4, 1), torch.randn(4, 3), torch.ones(4, 1))
    old_target = [p.detach().clone() for p in getattr(agent, target).parameters()]
    agent.update(batch, policy_due=True)
    pairs = zip(old_target, getattr(agent, target).parameters(), getattr(agent, online).parameters(), strict=True)
    for t_old, t_new, on in pairs:
        assert torch.allclose(t_new, 0.25 * on + 0.75 * t_old, atol=1e-7)
    assert not torch.equal(old_target[0], next(getattr(agent, target).parameters()))  # it did move


@IMPLS
def test_actor_output_stays_in_asymmetric_bounds(impl):
    cfg = AgentConfig(hidden_sizes=[4])
    agent = impl(obs_dim=2, act_dim=2, low=np.array([0.0, -3.0]), high=np.array([2.0, 1.0]), cfg=cfg)
    _set_constant(agent.actor.net, 100.0)
    assert np.allclose(agent.act(np.zeros(2)), [2.0, 1.0])
    _set_constant(agent.actor.net, 0.0)
    assert np.allclose(agent.act(np.zeros(2)), [1.0, -1.0])  # the centre of each range
    # Noise scales are fractions of the half-range: 0.2 x [1, 2].
    assert torch.allclose(agent.target_noise_std, torch.tensor([0.2, 0.4]))


@IMPLS
def test_target_noise_clip_is_scaled_by_the_half_range(impl):
    """Bounds [-2, 2] (Pendulum's): the clip is 0.5 x 2 = 1.0 and the std 1.0 x 2 = 2.0.

    The target actor outputs 0; Q' = a' (the critic is set up for actions of [-1, 1] only by relu(a+10)-10,
    which is exact on [-10, 10]), so y = r + 0.9 * clip(2 eps, -1, 1).
    """
    agent = _agent(impl, low=-2.0, high=2.0, twin_critics=False, target_policy_noise=1.0, target_noise_clip=0.5)
    assert float(agent.target_noise_clip) == 1.0 and float(agent.target_noise_std) == 2.0
    _set_constant(agent.actor_target.net, 0.0)
    _set_critic_q_equals_action(agent.critic_target, 0, obs_dim=1)
    _set_critic_constant(agent.critic, 0, 0.0)
    batch = Batch(obs=torch.zeros(8, 1), action=torch.zeros(8, 1), reward=torch.zeros(8, 1),
                  next_obs=torch.zeros(8, 1), not_done=torch.ones(8, 1))
    torch.manual_seed(5)
    eps = torch.randn(8, 1)
    assert (2 * eps).abs().max() > 1.0 and (2 * eps).abs().min() < 1.0, "the seed exercises the clip"
    y = 0.9 * (2 * eps).clamp(-1.0, 1.0)
    torch.manual_seed(5)
    out = agent.update(batch, policy_due=False)
    assert out["critic_loss"].item() == pytest.approx(float((y ** 2).mean()), abs=1e-6)
    # A clip left at 0.5 (unscaled) would give another loss.
    y_unscaled = 0.9 * (2 * eps).clamp(-0.5, 0.5)
    assert abs(float((y_unscaled ** 2).mean()) - out["critic_loss"].item()) > 1e-2
