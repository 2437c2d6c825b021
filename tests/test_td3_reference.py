"""Both of td3lab's updates give the plain oracle's numbers on fixed batches, for every ablation's switches:
the readable one (td3.TD3: batched twin critics, fused Adam, foreach Polyak, autograd) and the fast one
(td3_fast.FastTD3: flat parameters, hand-written backward passes)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch
from reference_td3 import ReferenceTD3

from td3lab.buffer import Batch
from td3lab.config import AgentConfig
from td3lab.td3 import TD3
from td3lab.td3_fast import FastTD3

OBS, ACT, B = 5, 3, 32
SWITCHES = list(itertools.product([True, False], [0.2, 0.0], [1, 2, 3]))


def _critic_params_as_reference(agent: TD3, k: int) -> list[torch.Tensor]:
    out = []
    for w, b in zip(agent.critic.weights, agent.critic.biases, strict=True):
        out += [w[k].T, b[k, 0]]
    return out


# An update's index in its episode's block (train.update_every=episode): two blocks, of 4 and 5 updates.
BLOCKS = [0, 1, 2, 3, 0, 1, 2, 3, 4]


@pytest.mark.parametrize("schedule", ["per_step", "blocks"])
@pytest.mark.parametrize("impl", [TD3, FastTD3], ids=["readable", "fast"])
@pytest.mark.parametrize("twin, smoothing, delay", SWITCHES,
                         ids=[f"twin={t}-noise={s}-d={d}" for t, s, d in SWITCHES])
def test_update_matches_reference(impl, twin, smoothing, delay, schedule):
    cfg = AgentConfig(hidden_sizes=[16, 12], twin_critics=twin, target_policy_noise=smoothing, policy_delay=delay,
                      tau=0.05, actor_lr=3e-3, critic_lr=3e-3)
    low, high = np.array([-1.0, -2.0, 0.0]), np.array([1.0, 2.0, 1.0])
    torch.manual_seed(0)
    ref = ReferenceTD3(OBS, ACT, low, high, cfg)
    torch.manual_seed(0)
    opt = impl(OBS, ACT, low, high, cfg)
    # Same seed, same networks: the batched critic initialises its members as separate MLPs would.
    for k in range(opt.critic.n):
        for a, b in zip(_critic_params_as_reference(opt, k), ref.critic.qs[k].parameters(), strict=True):
            assert torch.equal(a, b)

    g = torch.Generator().manual_seed(1)
    for step in range(9):
        batch = Batch(torch.randn(B, OBS, generator=g), torch.rand(B, ACT, generator=g) * 2 - 1,
                      torch.randn(B, 1, generator=g), torch.randn(B, OBS, generator=g),
                      (torch.rand(B, 1, generator=g) > 0.2).float())
        # The schedule's answer, the same for both updates: by the block index, or by the run's update count.
        due = (BLOCKS[step] if schedule == "blocks" else step + 1) % delay == 0
        torch.manual_seed(100 + step)
        out_ref = ref.update(batch, due)
        torch.manual_seed(100 + step)
        out_opt = opt.update(batch, due)
        assert out_opt.keys() == out_ref.keys(), step
        for key in out_ref:
            torch.testing.assert_close(out_opt[key], out_ref[key], rtol=1e-5, atol=1e-6, msg=f"{key} step {step}")

    for name in ("actor", "actor_target"):
        for a, b in zip(getattr(opt, name).parameters(), getattr(ref, name).parameters(), strict=True):
            torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)
    ref_targets = ref.critic_target.qs
    for k in range(opt.critic.n):
        for a, b in zip(_critic_params_as_reference(opt, k), ref.critic.qs[k].parameters(), strict=True):
            torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)
        targets = [t for w, bb in zip(opt.critic_target.weights, opt.critic_target.biases, strict=True)
                   for t in (w[k].T, bb[k, 0])]
        for a, b in zip(targets, ref_targets[k].parameters(), strict=True):
            torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)
