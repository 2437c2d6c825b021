"""Each speed lever of td3lab's update, measured alone, side by side in one process (not a test).

    .venv/bin/python benchmarks/speed_levers.py [seconds]

Starts from the plain reference update (tests/reference_td3.py) and adds one lever at a time, in the
order td3lab applies them; every variant runs on the same batch, interleaved over several rounds, and
the table gives updates/s and the ratio to the reference (medians over rounds).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # the plain oracle is the tests'
from interleaved import interleaved_rates  # noqa: E402  (this folder's, first on sys.path when run as a script)
from reference_td3 import ReferenceTD3  # noqa: E402

from td3lab.buffer import Batch  # noqa: E402
from td3lab.config import AgentConfig  # noqa: E402
from td3lab.schedule import PerStep  # noqa: E402
from td3lab.td3 import TD3, make_adam, polyak_update  # noqa: E402
from td3lab.td3_fast import FastTD3  # noqa: E402

OBS, ACT = 24, 4
PER_STEP = PerStep(0, AgentConfig().policy_delay)  # the updates as td3lab's per-step loop runs them


def reference(fused: bool = False, foreach_polyak: bool = False, no_critic_grads: bool = False) -> ReferenceTD3:
    torch.manual_seed(0)
    agent = ReferenceTD3(OBS, ACT, -np.ones(ACT), np.ones(ACT), AgentConfig())
    if fused:
        agent.actor_opt = make_adam(agent.actor.parameters(), 1e-3)
        agent.critic_opt = make_adam(agent.critic.parameters(), 1e-3)
    if foreach_polyak:
        agent.polyak = polyak_update
    if no_critic_grads:
        q1 = agent.critic.q1

        def q1_without_weight_grads(obs, action):
            agent.critic.requires_grad_(False)
            try:
                return q1(obs, action)
            finally:
                agent.critic.requires_grad_(True)

        agent.critic.q1 = q1_without_weight_grads
    return agent


def main(seconds: float = 3.0) -> None:
    torch.set_num_threads(1)
    b = AgentConfig().batch_size
    batch = Batch(torch.randn(b, OBS), torch.rand(b, ACT) * 2 - 1, torch.randn(b, 1), torch.randn(b, OBS),
                  torch.ones(b, 1))
    variants = {
        "reference (nn.Linear, default Adam, Polyak loop)": lambda: reference(),
        "+ fused Adam": lambda: reference(fused=True),
        "+ foreach lerp Polyak": lambda: reference(fused=True, foreach_polyak=True),
        "+ no critic weight grads in the actor step": lambda: reference(True, True, True),
        "+ twin critics as one batched network (td3.TD3, readable)": lambda: TD3(OBS, ACT, -np.ones(ACT),
                                                                                 np.ones(ACT), AgentConfig()),
        "+ flat parameters, hand-written backward (td3_fast, trains)": lambda: FastTD3(
            OBS, ACT, -np.ones(ACT), np.ones(ACT), AgentConfig()),
    }
    agents = {name: make() for name, make in variants.items()}

    def one_update(agent) -> int:
        agent.update(batch, PER_STEP.policy_due(agent.updates + 1, 0))
        return 1

    rates = interleaved_rates(agents, one_update, rounds=5, slot_s=seconds / 5, warmup=5)
    base = np.array(rates[next(iter(rates))])
    width = max(len(k) for k in rates)
    print(f"{'variant'.ljust(width)}  updates/s  vs reference")
    for name, r in rates.items():
        print(f"{name.ljust(width)}  {np.median(r):9.1f}  {np.median(np.array(r) / base):6.2f}x")


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 3.0)
