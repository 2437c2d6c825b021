"""The same TD3 update as ``td3.TD3``, with the forward and backward passes written out by hand.

``td3.TD3.update`` reads like the paper and lets autograd do the backward pass; this subclass computes
the same numbers (to float rounding, tested over every switch combination) with far fewer kernels,
which is what one CPU core is short of at these small shapes:

- every network's parameters live in one flat tensor (the modules' parameters are views of it), so
  Adam is one fused kernel over one tensor and each Polyak step one ``lerp_``;
- gradients are written straight into one flat gradient tensor with ``out=`` products; the ReLU
  masks come from the activations kept in the forward pass; no autograd graph is built;
- the twin critics are one product a layer each, one member after the other (on one core this measured
  faster than one batched product over both), and the actor step takes dQ1/da only.

The modules stay ordinary ``nn.Module`` objects over the same memory, so state dicts, snapshots,
``td3lab enjoy`` and the readable update all see the fast path's parameters, and checkpoints keep the
per-parameter format every td3lab version has written.
"""

from __future__ import annotations

from dataclasses import MISSING, fields

import numpy as np
import torch
from torch import nn

from td3lab.buffer import Batch
from td3lab.config import AgentConfig, ConfigError
from td3lab.td3 import TD3

_relu_backward = torch.ops.aten.threshold_backward


def flatten_parameters(module: nn.Module) -> torch.Tensor:
    """Move ``module``'s parameters into one new flat tensor and make each parameter a view of it."""
    params = list(module.parameters())
    ref = params[0]
    flat = torch.empty(sum(p.numel() for p in params), dtype=ref.dtype, device=ref.device)
    offset = 0
    for p in params:
        n = p.numel()
        view = flat[offset:offset + n].view_as(p)
        view.copy_(p.detach())
        p.data = view
        offset += n
    return flat


def views_like(flat: torch.Tensor, module: nn.Module) -> dict[str, torch.Tensor]:
    """Views of ``flat`` laid out like ``module``'s parameters (by name): grads, or aliases without autograd."""
    out, offset = {}, 0
    for name, p in module.named_parameters():
        out[name] = flat[offset:offset + p.numel()].view_as(p)
        offset += p.numel()
    return out


class FlatAdam:
    """Adam (Kingma and Ba 2015, PyTorch's defaults) over one flat tensor: one fused kernel a step.

    Its state dict is in ``torch.optim.Adam``'s per-parameter format, the format every td3lab
    checkpoint holds: checkpoints written before the flat layout load here, and checkpoints written
    here load into a plain per-parameter Adam.
    """

    betas, eps = (0.9, 0.999), 1e-8

    def __init__(self, flat: torch.Tensor, grad: torch.Tensor, module: nn.Module, lr: float) -> None:
        self.flat, self.grad, self.module, self.lr = flat, grad, module, float(lr)
        self.exp_avg, self.exp_avg_sq = torch.zeros_like(flat), torch.zeros_like(flat)
        self.steps = torch.zeros((), dtype=torch.float32, device=flat.device)

    def step(self) -> None:
        self.steps += 1
        torch._fused_adam_([self.flat], [self.grad], [self.exp_avg], [self.exp_avg_sq], [], [self.steps],
                           lr=self.lr, beta1=self.betas[0], beta2=self.betas[1], weight_decay=0.0,
                           eps=self.eps, amsgrad=False, maximize=False)

    def state_dict(self) -> dict:
        params = list(self.module.parameters())
        group = {"lr": self.lr, "betas": self.betas, "eps": self.eps, "weight_decay": 0, "amsgrad": False,
                 "maximize": False, "foreach": None, "capturable": False, "differentiable": False,
                 "fused": True, "decoupled_weight_decay": False, "params": list(range(len(params)))}
        state = {}
        if self.steps.item() > 0:
            sizes = [p.numel() for p in params]
            m, v = self.exp_avg.split(sizes), self.exp_avg_sq.split(sizes)
            for i, p in enumerate(params):
                state[i] = {"step": self.steps.clone(), "exp_avg": m[i].reshape(p.shape).clone(),
                            "exp_avg_sq": v[i].reshape(p.shape).clone()}
        return {"state": state, "param_groups": [group]}

    def load_state_dict(self, state: dict) -> None:
        (group,) = state["param_groups"]
        params = list(self.module.parameters())
        if len(group["params"]) != len(params):
            raise ValueError(f"optimizer state has {len(group['params'])} parameters, the network {len(params)}")
        per_param = [state["state"].get(i) for i in group["params"]]
        self.lr = float(group["lr"])
        if all(s is None for s in per_param):
            self.exp_avg.zero_()
            self.exp_avg_sq.zero_()
            self.steps.zero_()
            return
        if any(s is None for s in per_param):
            raise ValueError("optimizer state covers only some of the network's parameters")
        self.exp_avg.copy_(torch.cat([s["exp_avg"].reshape(-1) for s in per_param]))
        self.exp_avg_sq.copy_(torch.cat([s["exp_avg_sq"].reshape(-1) for s in per_param]))
        self.steps.fill_(float(per_param[0]["step"]))


# The agent settings the hand-written passes below implement. A switch added to AgentConfig (and to td3.TD3) is
# not in this list until its fast pass is written and tested against the oracle: away from its default it is
# refused (check_implements), never trained without.
IMPLEMENTS = frozenset({"hidden_sizes", "actor_lr", "critic_lr", "batch_size", "buffer_size", "gamma", "tau",
                        "policy_delay", "target_policy_noise", "target_noise_clip", "exploration_noise",
                        "start_steps", "twin_critics", "impl"})


def _default(f):
    return f.default_factory() if f.default_factory is not MISSING else f.default


def check_implements(cfg: AgentConfig) -> None:
    """ConfigError naming the first agent setting away from its default that the fast update does not implement."""
    for f in fields(cfg):
        value = getattr(cfg, f.name)
        if f.name not in IMPLEMENTS and value != _default(f):
            raise ConfigError(f"agent.{f.name}", value,
                              f"{_default(f)!r} under agent.impl=fast: the fast update (td3_fast.py) does not "
                              "implement it; use agent.impl=autograd, or implement it in td3_fast.py (and add it to "
                              "IMPLEMENTS, with its case in tests/test_td3_reference.py)")


class FastTD3(TD3):
    """TD3 with hand-written passes; the networks, the state dict and the results are ``TD3``'s."""

    def __init__(self, obs_dim: int, act_dim: int, low: np.ndarray, high: np.ndarray,
                 cfg: AgentConfig, device: torch.device | str = "cpu") -> None:
        check_implements(cfg)
        super().__init__(obs_dim, act_dim, low, high, cfg, device)
        self.obs_dim = obs_dim
        self.n_layers = len(cfg.hidden_sizes) + 1
        nets = {"actor": self.actor, "critic": self.critic,
                "actor_target": self.actor_target, "critic_target": self.critic_target}
        self.flat = {name: flatten_parameters(net) for name, net in nets.items()}
        # Aliases of the parameters that autograd does not track, and the flat gradients with their views.
        self.p = {name: views_like(self.flat[name], net) for name, net in nets.items()}
        self.grad = {name: torch.zeros_like(self.flat[name]) for name in ("actor", "critic")}
        self.g = {name: views_like(self.grad[name], nets[name]) for name in ("actor", "critic")}
        self.actor_opt = FlatAdam(self.flat["actor"], self.grad["actor"], self.actor, cfg.actor_lr)
        self.critic_opt = FlatAdam(self.flat["critic"], self.grad["critic"], self.critic, cfg.critic_lr)
        self.center, self.scale = self.actor.center, self.actor.scale

    # -- the passes ------------------------------------------------------------------------------
    def _actor_forward(self, net: str, obs: torch.Tensor, keep: list | None = None) -> tuple[torch.Tensor, ...]:
        """pi(s) = center + scale * tanh(MLP(s)); returns (action, tanh output); ``keep`` gets each layer's input."""
        p, h = self.p[net], obs
        for i in range(self.n_layers - 1):
            if keep is not None:
                keep.append(h)
            h = torch.addmm(p[f"net.{2 * i}.bias"], h, p[f"net.{2 * i}.weight"].t()).relu_()
        if keep is not None:
            keep.append(h)
        last = 2 * (self.n_layers - 1)
        t = torch.addmm(p[f"net.{last}.bias"], h, p[f"net.{last}.weight"].t()).tanh_()
        return torch.addcmul(self.center, self.scale, t), t

    def _q_forward(self, net: str, k: int, sa: torch.Tensor, keep: list | None = None,
                   out: torch.Tensor | None = None) -> torch.Tensor:
        """Critic member k's Q(s, a), (B, 1), from the (B, obs+act) input; ``keep`` gets each layer's input."""
        p, h = self.p[net], sa
        for i in range(self.n_layers - 1):
            if keep is not None:
                keep.append(h)
            h = torch.addmm(p[f"biases.{i}"][k], h, p[f"weights.{i}"][k]).relu_()
        if keep is not None:
            keep.append(h)
        last = self.n_layers - 1
        if out is None:
            return torch.addmm(p[f"biases.{last}"][k], h, p[f"weights.{last}"][k])
        return torch.addmm(p[f"biases.{last}"][k], h, p[f"weights.{last}"][k], out=out)

    def _critic_forward(self, net: str, sa: torch.Tensor, keep: list | None = None) -> torch.Tensor:
        """Every member's Q(s, a), (n, B, 1), one member after the other (one product a layer each: on one
        core, faster than a batched product over the members); ``keep`` gets member k's layer inputs at
        ``keep[k]``."""
        qs = sa.new_empty(self.critic.n, sa.shape[0], 1)
        for k in range(self.critic.n):
            inputs: list[torch.Tensor] | None = None if keep is None else []
            self._q_forward(net, k, sa, inputs, out=qs[k])
            if keep is not None:
                keep.append(inputs)
        return qs

    def _critic_backward(self, dq: torch.Tensor, inputs: list[list[torch.Tensor]]) -> None:
        """Weight and bias gradients of every critic member from dL/dQ (n, B, 1), into the flat gradient."""
        p, g = self.p["critic"], self.g["critic"]
        for k in range(self.critic.n):
            grad = dq[k]
            for i in reversed(range(self.n_layers)):
                torch.mm(inputs[k][i].t(), grad, out=g[f"weights.{i}"][k])
                torch.sum(grad, dim=0, keepdim=True, out=g[f"biases.{i}"][k])
                if i > 0:
                    grad = _relu_backward(torch.mm(grad, p[f"weights.{i}"][k].t()), inputs[k][i], 0)

    def _q1_action_grad(self, dq1: torch.Tensor, inputs: list[torch.Tensor]) -> torch.Tensor:
        """dL/da through the first critic, its weights held constant (no weight gradients computed)."""
        p, grad = self.p["critic"], dq1
        for i in reversed(range(1, self.n_layers)):
            grad = _relu_backward(torch.mm(grad, p[f"weights.{i}"][0].t()), inputs[i], 0)
        return torch.mm(grad, p["weights.0"][0, self.obs_dim:].t())

    def _actor_backward(self, du: torch.Tensor, inputs: list[torch.Tensor]) -> None:
        """Actor weight and bias gradients from dL/d(pre-tanh output), into the flat gradient."""
        p, g, grad = self.p["actor"], self.g["actor"], du
        for i in reversed(range(self.n_layers)):
            torch.mm(grad.t(), inputs[i], out=g[f"net.{2 * i}.weight"])
            torch.sum(grad, dim=0, out=g[f"net.{2 * i}.bias"])
            if i > 0:
                grad = _relu_backward(torch.mm(grad, p[f"net.{2 * i}.weight"]), inputs[i], 0)

    # -- the algorithm ---------------------------------------------------------------------------
    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        o = torch.as_tensor(obs, dtype=torch.float32, device=self.device).unsqueeze(0)
        return self._actor_forward("actor", o)[0][0].cpu().numpy()

    def _head(self, u: torch.Tensor) -> torch.Tensor:
        return torch.addcmul(self.center, self.scale, u.tanh())

    @torch.no_grad()
    def update(self, batch: Batch, policy_due: bool) -> dict[str, torch.Tensor]:
        self.updates += 1
        b = batch.obs.shape[0]

        # Select the target action according to the target policy and add clipped noise.
        next_action = self._actor_forward("actor_target", batch.next_obs)[0]
        if self.smoothing:
            noise = torch.randn_like(next_action).mul_(self.target_noise_std)
            next_action = noise.clamp_(min=-self.target_noise_clip, max=self.target_noise_clip).add_(next_action)
            next_action = next_action.clamp_(min=self.low, max=self.high)
        # Compute the target Q value: y = r + gamma * (1 - terminated) * min over the target critics.
        next_qs = self._critic_forward("critic_target", torch.cat([batch.next_obs, next_action], dim=-1))
        target_q = torch.addcmul(batch.reward, batch.not_done, next_qs.amin(dim=0), value=self.gamma)

        # Critic step: the sum of the critics' mean squared errors; dL/dQ_k = 2 (Q_k - y) / B.
        inputs: list[list[torch.Tensor]] = []
        current_qs = self._critic_forward("critic", torch.cat([batch.obs, batch.action], dim=-1), inputs)
        err = current_qs - target_q
        critic_loss = err.square().mean(dim=(1, 2)).sum()
        self._critic_backward(err.mul_(2.0 / b), inputs)
        self.critic_opt.step()
        out = {"critic_loss": critic_loss, "q_mean": current_qs[0].mean()}

        # Delayed policy updates: the actor and all target networks move once every d critic updates.
        if policy_due:
            # Maximise Q1(s, pi(s)): dL/dQ1 = -1/B, back through the critic to the action, then the actor.
            actor_inputs: list[torch.Tensor] = []
            action, t = self._actor_forward("actor", batch.obs, actor_inputs)
            q_inputs: list[torch.Tensor] = []
            q1 = self._q_forward("critic", 0, torch.cat([batch.obs, action], dim=-1), q_inputs)
            actor_loss = -q1.mean()
            da = self._q1_action_grad(torch.full_like(q1, -1.0 / b), q_inputs)
            # Through a = center + scale * tanh(u): du = da * scale * (1 - t^2).
            du = da.mul_(self.scale).mul_(1.0 - t.square())
            self._actor_backward(du, actor_inputs)
            self.actor_opt.step()
            self.flat["critic_target"].lerp_(self.flat["critic"], self.tau)
            self.flat["actor_target"].lerp_(self.flat["actor"], self.tau)
            out["actor_loss"] = actor_loss
        return out
