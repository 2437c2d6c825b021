"""The update against this machine's roofline: FLOPs of one TD3 update, the matrix-multiply rate on its own
GEMM shapes, and the update alone (fast and readable) timed on batches from a filled buffer."""

from __future__ import annotations

import time

import numpy as np
import torch

from td3lab.bench.common import ACT, OBS
from td3lab.buffer import ReplayBuffer
from td3lab.config import AgentConfig
from td3lab.schedule import PerStep
from td3lab.td3 import TD3
from td3lab.td3_fast import FastTD3


def layers(in_dim: int, hidden: list[int], out_dim: int) -> list[tuple[int, int]]:
    sizes = [in_dim, *hidden, out_dim]
    return list(zip(sizes[:-1], sizes[1:], strict=True))


def update_flops(cfg: AgentConfig, obs_dim: int = OBS, act_dim: int = ACT) -> float:
    """Multiply-add FLOPs of one TD3 update (forward 2·B·in·out a layer; a backward pass twice that, or
    once where only the input gradient is needed). The actor step's share is divided by policy_delay."""
    b, n = cfg.batch_size, 2 if cfg.twin_critics else 1
    fa = sum(2 * b * i * o for i, o in layers(obs_dim, cfg.hidden_sizes, act_dim))
    fc = sum(2 * b * i * o for i, o in layers(obs_dim + act_dim, cfg.hidden_sizes, 1))
    target = fa + n * fc  # target actor and target critics, forward
    critic = n * fc + n * 2 * fc  # forward, backward (weight and input gradients)
    actor = fa + fc + fc + 2 * fa  # pi forward, Q1 forward, Q1 backward (input only), pi backward
    return float(target + critic + actor / cfg.policy_delay)


def matmul_gflops(cfg: AgentConfig, seconds: float, obs_dim: int = OBS, act_dim: int = ACT) -> dict[str, float]:
    """GFLOP/s of this machine on the update's own GEMMs (every layer's forward and both backward shapes),
    allocating a result each product and writing into a preallocated one (``out=``); the roofline uses the best."""
    b = cfg.batch_size
    shapes = layers(obs_dim, cfg.hidden_sizes, act_dim) + layers(obs_dim + act_dim, cfg.hidden_sizes, 1)
    flops = sum(3 * 2 * b * i * o for i, o in shapes)
    alloc, prealloc = [], []
    for i, o in shapes:
        x, w, g = torch.randn(b, i), torch.randn(i, o), torch.randn(b, o)
        y, dx, dw = torch.empty(b, o), torch.empty(b, i), torch.empty(i, o)
        alloc += [(lambda x=x, w=w: x @ w), (lambda g=g, w=w: g @ w.T), (lambda x=x, g=g: x.T @ g)]
        prealloc += [(lambda x=x, w=w, y=y: torch.mm(x, w, out=y)), (lambda g=g, w=w, dx=dx: torch.mm(g, w.T, out=dx)),
                     (lambda x=x, g=g, dw=dw: torch.mm(x.T, g, out=dw))]

    def rate(gemms) -> float:
        for f in gemms:
            f()
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds / 4:
            for f in gemms:
                f()
            n += 1
        return n * flops / (time.perf_counter() - t0) / 1e9

    rates = {"allocating": [], "out=": []}
    for _ in range(2):  # interleaved
        rates["allocating"].append(rate(alloc))
        rates["out="].append(rate(prealloc))
    return {k: max(v) for k, v in rates.items()}


def filled_buffer(rows: int, seed: int = 0) -> ReplayBuffer:
    """A replay buffer holding ``rows`` synthetic transitions (what a run holds at that step, in size)."""
    buf = ReplayBuffer(OBS, ACT, max(rows, 1))
    g = torch.Generator().manual_seed(seed)
    data = torch.cat([torch.randn(rows, OBS, generator=g), torch.rand(rows, ACT, generator=g) * 2 - 1,
                      torch.randn(rows, 1, generator=g), torch.randn(rows, OBS, generator=g), torch.ones(rows, 1)], 1)
    buf.load_state_dict({"ptr": rows % buf.capacity, "size": rows, "data": data})
    return buf


def update_rates(cfg: AgentConfig, seconds: float, prefill: int) -> dict[str, float]:
    """Updates/s of the fast (training) and the readable update, each sampling from a filled buffer, interleaved."""
    buf = filled_buffer(prefill)
    per_step = PerStep(0, cfg.policy_delay)  # the updates as td3lab's per-step loop runs them
    agents = {}
    for name, cls in (("fast", FastTD3), ("readable", TD3)):
        torch.manual_seed(0)
        agents[name] = cls(OBS, ACT, -np.ones(ACT), np.ones(ACT), cfg)
        for _ in range(20):
            agents[name].update(buf.sample(cfg.batch_size), per_step.policy_due(agents[name].updates + 1, 0))
    rates: dict[str, list[float]] = {name: [] for name in agents}
    for _ in range(4):
        for name, agent in agents.items():
            n, t0 = 0, time.perf_counter()
            while time.perf_counter() - t0 < seconds / 8:
                for _ in range(10):
                    agent.update(buf.sample(cfg.batch_size), per_step.policy_due(agent.updates + 1, 0))
                n += 10
            rates[name].append(n / (time.perf_counter() - t0))
    return {name: float(np.median(r)) for name, r in rates.items()}
