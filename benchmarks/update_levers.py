"""The fast update's candidate levers, each against the update it would replace, side by side (not a test).

    .venv/bin/python benchmarks/update_levers.py [seconds]

td3lab's fast update (``td3_fast.FastTD3``) beside two variants of it: the twin critics as one batched product a
layer (``baddbmm``, what it did before it ran one member after the other), and Adam with the Polyak step per layer,
right after each layer's gradient is used, instead of one fused kernel over the flat parameters. Each variant first
runs six updates on the same batches and target noise as td3lab's and prints the largest parameter difference (zero
or float rounding), then all three are timed alternated over rounds on batches from a 300k-row buffer; the table
gives updates/s and the median ratio to td3lab's (with its range over rounds). docs/speed.md has the measurement.
"""

from __future__ import annotations

import sys

import numpy as np
import torch
from interleaved import interleaved_rates  # this folder's, first on sys.path when run as a script

from td3lab.bench.roofline import filled_buffer
from td3lab.config import AgentConfig
from td3lab.schedule import PerStep
from td3lab.td3_fast import FastTD3, _relu_backward, views_like

OBS, ACT = 24, 4
CFG = AgentConfig()
PER_STEP = PerStep(0, CFG.policy_delay)


class BatchedCritics(FastTD3):
    """The twin critics as one batched product a layer (``baddbmm``/``bmm`` over the members)."""

    def _critic_forward(self, net, sa, keep=None):
        p, h = self.p[net], sa.unsqueeze(0).expand(self.critic.n, -1, -1)
        for i in range(self.n_layers):
            if keep is not None:
                keep.append(h)
            h = torch.baddbmm(p[f"biases.{i}"], h, p[f"weights.{i}"])
            if i < self.n_layers - 1:
                h = h.relu_()
        return h

    def _critic_backward(self, dq, inputs):
        p, g, grad = self.p["critic"], self.g["critic"], dq
        for i in reversed(range(self.n_layers)):
            torch.bmm(inputs[i].transpose(1, 2), grad, out=g[f"weights.{i}"])
            torch.sum(grad, dim=1, keepdim=True, out=g[f"biases.{i}"])
            if i > 0:
                grad = _relu_backward(torch.bmm(grad, p[f"weights.{i}"].transpose(1, 2)), inputs[i], 0)


class _NoFlatStep:
    def lerp_(self, *args, **kwargs) -> None:
        pass


class PerLayerAdam(FastTD3):
    """Adam per layer right after its gradient has been used, the Polyak step per layer after the actor's Adam."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.layers = {}
        for net, opt, module, fmt in (("critic", self.critic_opt, self.critic, ("weights.{}", "biases.{}")),
                                      ("actor", self.actor_opt, self.actor, ("net.{}.weight", "net.{}.bias"))):
            m, v = views_like(opt.exp_avg, module), views_like(opt.exp_avg_sq, module)
            step = 1 if net == "critic" else 2
            names = [[f.format(step * i) for f in fmt] for i in range(self.n_layers)]
            self.layers[net] = [([self.p[net][n] for n in ns], [self.g[net][n] for n in ns], [m[n] for n in ns],
                                 [v[n] for n in ns], [self.p[f"{net}_target"][n] for n in ns]) for ns in names]
        self.critic_opt.step = self.actor_opt.step = lambda: None  # the steps run per layer, below

    def _adam(self, net, i, opt):
        params, grads, m, v, _ = self.layers[net][i]
        torch._fused_adam_(params, grads, m, v, [], [opt.steps] * len(params), lr=opt.lr, beta1=opt.betas[0],
                           beta2=opt.betas[1], weight_decay=0.0, eps=opt.eps, amsgrad=False, maximize=False)

    def _critic_backward(self, dq, inputs):
        p, g = self.p["critic"], self.g["critic"]
        self.critic_opt.steps += 1
        grads = [dq[k] for k in range(self.critic.n)]
        for i in reversed(range(self.n_layers)):
            for k in range(self.critic.n):
                torch.mm(inputs[k][i].t(), grads[k], out=g[f"weights.{i}"][k])
                torch.sum(grads[k], dim=0, keepdim=True, out=g[f"biases.{i}"][k])
                if i > 0:
                    grads[k] = _relu_backward(torch.mm(grads[k], p[f"weights.{i}"][k].t()), inputs[k][i], 0)
            self._adam("critic", i, self.critic_opt)

    def _actor_backward(self, du, inputs):
        p, g, grad = self.p["actor"], self.g["actor"], du
        self.actor_opt.steps += 1
        for i in reversed(range(self.n_layers)):
            torch.mm(grad.t(), inputs[i], out=g[f"net.{2 * i}.weight"])
            torch.sum(grad, dim=0, out=g[f"net.{2 * i}.bias"])
            if i > 0:
                grad = _relu_backward(torch.mm(grad, p[f"net.{2 * i}.weight"]), inputs[i], 0)
            self._adam("actor", i, self.actor_opt)
            params, *_, targets = self.layers["actor"][i]
            torch._foreach_lerp_(targets, params, self.tau)
        for params, *_, targets in self.layers["critic"]:  # the critic has not moved since its step
            torch._foreach_lerp_(targets, params, self.tau)

    def update(self, batch, policy_due):
        flat = dict(self.flat)
        self.flat["critic_target"] = self.flat["actor_target"] = _NoFlatStep()  # done per layer instead
        try:
            return super().update(batch, policy_due)
        finally:
            self.flat.update(flat)


def main(seconds: float = 60.0) -> None:
    torch.set_num_threads(1)
    torch.set_flush_denormal(True)
    buf = filled_buffer(300_000)
    variants = {"td3lab (members one after the other)": FastTD3, "twin critics batched (baddbmm)": BatchedCritics,
                "Adam and Polyak per layer": PerLayerAdam}
    agents = {}
    for name, cls in variants.items():
        torch.manual_seed(0)
        agents[name] = cls(OBS, ACT, -np.ones(ACT), np.ones(ACT), CFG)
    for j in range(6):
        batch = buf.sample(CFG.batch_size)
        for agent in agents.values():
            torch.manual_seed(j)
            agent.update(batch, PER_STEP.policy_due(agent.updates + 1, 0))
    ref, *others = agents.values()
    for name, agent in list(agents.items())[1:]:
        diff = max((ref.flat[k] - agent.flat[k]).abs().max().item() for k in ref.flat)
        print(f"{name}: largest parameter difference to td3lab's after 6 updates {diff:.3g}")
    rounds = 10

    def ten_updates(agent) -> int:
        for _ in range(10):
            agent.update(buf.sample(CFG.batch_size), PER_STEP.policy_due(agent.updates + 1, 0))
        return 10

    rates = interleaved_rates(agents, ten_updates, rounds, slot_s=seconds / rounds / len(agents))
    base = np.array(rates[next(iter(rates))])
    width = max(len(k) for k in rates)
    print(f"{'variant'.ljust(width)}  updates/s  / td3lab's (median, range over {rounds} rounds)")
    for name, r in rates.items():
        q = np.array(r) / base
        print(f"{name.ljust(width)}  {np.median(r):9.1f}  {np.median(q):.3f} ({q.min():.3f}-{q.max():.3f})")


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 60.0)
