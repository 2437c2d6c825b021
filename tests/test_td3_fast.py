"""The fast update's parameter layout: checkpoints of the per-parameter layout load, and the other way round."""

from __future__ import annotations

import io

import numpy as np
import pytest
import torch
from helpers import agent_tensors, update_per_step

from td3lab.buffer import Batch
from td3lab.config import AgentConfig
from td3lab.networks import Actor
from td3lab.td3 import TD3
from td3lab.td3_fast import FastTD3, flatten_parameters

OBS, ACT, B = 5, 3, 16
CFG = AgentConfig(hidden_sizes=[16, 12], tau=0.05, actor_lr=3e-3, critic_lr=3e-3)
LOW, HIGH = np.array([-1.0, -2.0, 0.0]), np.array([1.0, 2.0, 1.0])


def _batches(n: int) -> list[Batch]:
    g = torch.Generator().manual_seed(3)
    return [Batch(torch.randn(B, OBS, generator=g), torch.rand(B, ACT, generator=g) * 2 - 1,
                  torch.randn(B, 1, generator=g), torch.randn(B, OBS, generator=g),
                  (torch.rand(B, 1, generator=g) > 0.2).float()) for _ in range(n)]


def _through_bytes(state: dict) -> dict:
    buf = io.BytesIO()
    torch.save(state, buf)
    buf.seek(0)
    return torch.load(buf, weights_only=False)


def _all_tensors(agent: TD3) -> dict[str, torch.Tensor]:
    return agent_tensors(agent.state_dict())


@pytest.mark.parametrize("src, dst", [(TD3, FastTD3), (FastTD3, TD3), (FastTD3, FastTD3)],
                         ids=["per-parameter->flat", "flat->per-parameter", "flat->flat"])
def test_state_dict_round_trip_continues_identically(src, dst):
    """A checkpoint taken after 5 updates, loaded into a fresh agent, continues as the original does."""
    batches = _batches(10)
    torch.manual_seed(0)
    a = src(OBS, ACT, LOW, HIGH, CFG)
    for b in batches[:5]:
        update_per_step(a, b)
    b_agent = dst(OBS, ACT, LOW, HIGH, CFG)  # other initial weights: the load must overwrite them all
    b_agent.load_state_dict(_through_bytes(a.state_dict()))
    before_a, before_b = _all_tensors(a), _all_tensors(b_agent)
    assert before_a.keys() == before_b.keys()
    for k in before_a:
        torch.testing.assert_close(before_b[k], before_a[k], rtol=0, atol=0, msg=k)
    assert b_agent.updates == a.updates == 5
    for i, b in enumerate(batches[5:]):
        torch.manual_seed(50 + i)
        out_a = update_per_step(a, b)
        torch.manual_seed(50 + i)
        out_b = update_per_step(b_agent, b)
        for k in out_a:
            torch.testing.assert_close(out_b[k], out_a[k], rtol=1e-5, atol=1e-6)
    after_a, after_b = _all_tensors(a), _all_tensors(b_agent)
    for k in after_a:
        torch.testing.assert_close(after_b[k], after_a[k], rtol=1e-5, atol=1e-6, msg=k)


def test_fast_checkpoint_keeps_the_per_parameter_format():
    """What FastTD3 saves has the keys, shapes and optimizer layout td3lab has always written."""
    torch.manual_seed(0)
    fast, plain = FastTD3(OBS, ACT, LOW, HIGH, CFG), TD3(OBS, ACT, LOW, HIGH, CFG)
    for b in _batches(2):
        update_per_step(fast, b)
        update_per_step(plain, b)
    fs, ps = fast.state_dict(), plain.state_dict()
    for net in ("actor", "critic", "actor_target", "critic_target"):
        assert {k: v.shape for k, v in fs[net].items()} == {k: v.shape for k, v in ps[net].items()}
    for opt in ("actor_opt", "critic_opt"):
        assert fs[opt]["param_groups"][0]["params"] == ps[opt]["param_groups"][0]["params"]
        assert fs[opt]["state"].keys() == ps[opt]["state"].keys()
        assert float(fs[opt]["state"][0]["step"]) == float(ps[opt]["state"][0]["step"])


def test_actor_snapshot_loads_into_a_plain_actor():
    """Snapshots (td3lab enjoy) are an Actor state dict whatever layout trained it."""
    torch.manual_seed(0)
    fast = FastTD3(OBS, ACT, LOW, HIGH, CFG)
    update_per_step(fast, _batches(1)[0])
    plain = Actor(OBS, ACT, CFG.hidden_sizes, fast.center, fast.scale)
    plain.load_state_dict(_through_bytes(fast.actor.state_dict()))
    obs = torch.randn(4, OBS)
    torch.testing.assert_close(plain(obs), fast.actor(obs))
    torch.testing.assert_close(torch.as_tensor(fast.act(obs[0].numpy())), plain(obs[:1])[0])


def test_flatten_parameters_makes_views_of_one_tensor():
    net = torch.nn.Sequential(torch.nn.Linear(3, 4), torch.nn.Linear(4, 2))
    before = [p.detach().clone() for p in net.parameters()]
    flat = flatten_parameters(net)
    assert flat.numel() == 3 * 4 + 4 + 4 * 2 + 2
    for p, b in zip(net.parameters(), before, strict=True):
        assert torch.equal(p, b) and p.untyped_storage().data_ptr() == flat.untyped_storage().data_ptr()
    flat.zero_()
    assert all(float(p.detach().abs().sum()) == 0 for p in net.parameters())


def test_an_optimizer_state_that_does_not_cover_the_network_is_refused():
    """FlatAdam.load_state_dict takes torch.optim.Adam's per-parameter format whole: a state of another network
    (another count of parameters) or one that covers only some of them is refused saying which, and the moments
    stay as they were; a state with no moments yet (Adam before its first step) zeroes them."""
    import copy

    torch.manual_seed(0)
    fast = FastTD3(OBS, ACT, LOW, HIGH, CFG)
    update_per_step(fast, _batches(1)[0])
    opt, state = fast.critic_opt, fast.state_dict()["critic_opt"]  # the critic steps every update
    n = len(state["param_groups"][0]["params"])
    before = (opt.exp_avg.clone(), opt.exp_avg_sq.clone(), opt.steps.clone())
    fewer = copy.deepcopy(state)
    fewer["param_groups"][0]["params"] = fewer["param_groups"][0]["params"][:-1]
    with pytest.raises(ValueError, match=f"^optimizer state has {n - 1} parameters, the network {n}$"):
        opt.load_state_dict(fewer)
    some = copy.deepcopy(state)
    del some["state"][sorted(some["state"])[-1]]
    with pytest.raises(ValueError, match="^optimizer state covers only some of the network's parameters$"):
        opt.load_state_dict(some)
    for now, was in zip((opt.exp_avg, opt.exp_avg_sq, opt.steps), before, strict=True):
        assert torch.equal(now, was)
    assert float(opt.steps.max()) == 1.0 and opt.exp_avg.abs().sum() > 0
    opt.load_state_dict({**copy.deepcopy(state), "state": {}})
    assert float(opt.steps.abs().max()) == 0.0 and float(opt.exp_avg.abs().max()) == float(opt.exp_avg_sq.max()) == 0
