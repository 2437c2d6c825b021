"""Adding a switch: the README's worked example, end to end. A made-up switch (the actor trained on min(Q1, Q2)
instead of Q1, CleanRL's one-line variant) is honoured by the readable update it was written into, and the fast
update, which does not implement it, refuses it in one line naming the field: it is never silently dropped."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import pytest
import torch
from helpers import TINY, compose_cfg, logs_of, update_per_step

from td3lab import train
from td3lab.buffer import Batch
from td3lab.config import AgentConfig, ConfigError
from td3lab.loop import Trainer
from td3lab.td3 import TD3
from td3lab.td3_fast import FastTD3


@dataclass
class MinQAgentConfig(AgentConfig):
    actor_min_q: bool = False
    """Train the actor on min(Q1, Q2) instead of Q1 (a made-up switch, for this test)."""


class MinQTD3(TD3):
    """The switch, written into the readable update's actor_objective (in td3.py it is one line there)."""

    def actor_objective(self, obs: torch.Tensor) -> torch.Tensor:
        if self.cfg.actor_min_q:
            return self.critic(obs, self.actor(obs), detach_weights=True).amin(dim=0)
        return super().actor_objective(obs)


def _batch() -> Batch:
    g = torch.Generator().manual_seed(0)
    return Batch(torch.randn(32, 3, generator=g), torch.rand(32, 1, generator=g) * 4 - 2,
                 torch.randn(32, 1, generator=g), torch.randn(32, 3, generator=g), torch.ones(32, 1))


def _actor_after_updates(agent: TD3) -> torch.Tensor:
    for _ in range(4):
        update_per_step(agent, _batch())
    return torch.cat([p.detach().flatten() for p in agent.actor.parameters()])


def test_the_readable_update_honours_the_new_switch():
    actors = {}
    for on in (False, True):
        torch.manual_seed(0)
        agent = MinQTD3(3, 1, np.array([-2.0]), np.array([2.0]), MinQAgentConfig(hidden_sizes=[16], actor_min_q=on))
        actors[on] = _actor_after_updates(agent)
    assert not torch.allclose(actors[False], actors[True])  # the switch changes what the actor learns
    torch.manual_seed(0)
    plain = _actor_after_updates(TD3(3, 1, np.array([-2.0]), np.array([2.0]), AgentConfig(hidden_sizes=[16])))
    torch.testing.assert_close(actors[False], plain)  # off, it is TD3


def test_the_fast_update_refuses_a_switch_it_does_not_implement():
    with pytest.raises(ConfigError) as info:
        FastTD3(3, 1, np.array([-2.0]), np.array([2.0]), MinQAgentConfig(hidden_sizes=[16], actor_min_q=True))
    assert info.value.field == "agent.actor_min_q"
    assert "use agent.impl=autograd, or implement it in td3_fast.py" in str(info.value)
    # At its default the switch changes nothing, and the fast update builds.
    FastTD3(3, 1, np.array([-2.0]), np.array([2.0]), MinQAgentConfig(hidden_sizes=[16]))


@dataclass
class ListAgentConfig(AgentConfig):
    actor_extra_layers: list[int] = field(default_factory=list)
    """Widths of extra actor layers (a made-up switch whose default is a factory's, as hidden_sizes' is)."""


def test_a_switch_with_a_factory_default_is_compared_with_what_the_factory_makes():
    """A switch whose default comes from a factory (a list) is at its default when it equals what the factory
    makes ([]), and the fast update builds; away from it ([64]) it is refused, naming the field."""
    FastTD3(3, 1, np.array([-2.0]), np.array([2.0]), ListAgentConfig(hidden_sizes=[16]))
    with pytest.raises(ConfigError) as info:
        FastTD3(3, 1, np.array([-2.0]), np.array([2.0]), ListAgentConfig(hidden_sizes=[16], actor_extra_layers=[64]))
    assert info.value.field == "agent.actor_extra_layers" and "[] under agent.impl=fast" in str(info.value)


def test_a_run_with_the_switch_under_the_fast_update_is_refused_before_anything_is_written(tmp_path):
    cfg = compose_cfg(["env=pendulum", *TINY, "train.total_steps=400"])
    cfg = replace(cfg, agent=MinQAgentConfig(**vars(cfg.agent), actor_min_q=True))
    with pytest.raises(ConfigError, match="agent.actor_min_q=True is not allowed"):
        train.run(cfg, tmp_path / "run")
    assert not (tmp_path / "run").exists()


def test_agent_impl_autograd_trains_with_the_readable_update(tmp_path, monkeypatch):
    """agent.impl=autograd builds td3.TD3 and trains; its numbers are the fast update's to float rounding."""
    built = []
    real = Trainer.__init__

    def spy(self, *args, **kwargs):
        real(self, *args, **kwargs)
        built.append(type(self.agent))

    monkeypatch.setattr(Trainer, "__init__", spy)
    base = ["env=pendulum", *TINY, "train.total_steps=600", "train.eval_every=600"]
    train.run(compose_cfg([*base, "agent.impl=autograd"]), tmp_path / "autograd")
    train.run(compose_cfg(base), tmp_path / "fast")
    assert built == [TD3, FastTD3]
    a, f = logs_of(tmp_path / "autograd")["evals"][-1], logs_of(tmp_path / "fast")["evals"][-1]
    assert float(a["eval_mean"]) == pytest.approx(float(f["eval_mean"]), rel=1e-3)
    assert float(a["q_estimate"]) == pytest.approx(float(f["q_estimate"]), rel=1e-3)
