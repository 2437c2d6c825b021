"""The plain TD3 update, kept as the oracle td3lab's updates (td3.TD3, td3_fast.FastTD3) are tested against.

Straight from the paper and sfujim/TD3: nn.Linear modules, one MLP a critic, PyTorch's default
Adam, a parameter loop for the Polyak update. Slow, and obviously right. It imports nothing from
td3lab: a bug in the code under test cannot leak into the oracle. Its networks are built in the
same order as td3lab's, so one seed gives both the same initial weights.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn


def mlp(in_dim: int, hidden_sizes: Sequence[int], out_dim: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    for width in hidden_sizes:
        layers += [nn.Linear(in_dim, width), nn.ReLU()]
        in_dim = width
    layers.append(nn.Linear(in_dim, out_dim))
    return nn.Sequential(*layers)


class Actor(nn.Module):
    """pi(s) = center + scale * tanh(MLP(s))."""

    def __init__(self, obs_dim: int, act_dim: int, hidden_sizes: Sequence[int],
                 center: torch.Tensor, scale: torch.Tensor) -> None:
        super().__init__()
        self.net = mlp(obs_dim, hidden_sizes, act_dim)
        self.register_buffer("center", center.clone())
        self.register_buffer("scale", scale.clone())

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.center + self.scale * torch.tanh(self.net(obs))


def smoothed_target_action(target_action, noise, noise_clip, low, high):
    """a' = clip(pi'(s') + clip(eps, -c, c), low, high), elementwise with torch.clamp."""
    return torch.clamp(target_action + torch.clamp(noise, -noise_clip, noise_clip), low, high)


def td_target(reward, not_done, next_qs, gamma):
    next_q = next_qs[0]
    for q in next_qs[1:]:
        next_q = torch.minimum(next_q, q)
    return reward + not_done * gamma * next_q


class ReferenceCritic(nn.Module):
    """``n`` independent Q networks, each taking (s, a) together at its first layer."""

    def __init__(self, obs_dim: int, act_dim: int, hidden_sizes: Sequence[int], n: int) -> None:
        super().__init__()
        self.qs = nn.ModuleList(mlp(obs_dim + act_dim, hidden_sizes, 1) for _ in range(n))

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> list[torch.Tensor]:
        sa = torch.cat([obs, action], dim=-1)
        return [q(sa) for q in self.qs]

    def q1(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.qs[0](torch.cat([obs, action], dim=-1))


@torch.no_grad()
def polyak_update(target: nn.Module, online: nn.Module, tau: float) -> None:
    """target <- tau * online + (1 - tau) * target, parameter by parameter."""
    for tp, p in zip(target.parameters(), online.parameters(), strict=False):
        tp.lerp_(p, tau)


class ReferenceTD3:
    polyak = staticmethod(polyak_update)  # an attribute, so benchmarks/speed_levers.py can swap in one lever
    """The agent: networks, optimizers and the update; acting is deterministic (noise is the caller's)."""

    def __init__(self, obs_dim: int, act_dim: int, low: np.ndarray, high: np.ndarray,
                 cfg, device: torch.device | str = "cpu") -> None:
        self.device = torch.device(device)
        self.gamma = float(cfg.gamma)
        self.tau = float(cfg.tau)

        def as_t(x: np.ndarray) -> torch.Tensor:
            return torch.as_tensor(np.asarray(x, dtype=np.float32), device=self.device)

        self.low, self.high = as_t(low), as_t(high)
        scale = (self.high - self.low) / 2
        center = (self.high + self.low) / 2
        # Noise scales are fractions of the action half-range (the paper's max_action).
        self.target_noise_std = scale * float(cfg.target_policy_noise)
        self.target_noise_clip = scale * float(cfg.target_noise_clip)
        self.smoothing = cfg.target_policy_noise > 0

        self.actor = Actor(obs_dim, act_dim, cfg.hidden_sizes, center, scale).to(self.device)
        n = 2 if cfg.twin_critics else 1
        self.critic = ReferenceCritic(obs_dim, act_dim, cfg.hidden_sizes, n=n).to(self.device)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.critic_lr)
        self.updates = 0

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        """pi(s) for one observation, without noise."""
        o = torch.as_tensor(obs, dtype=torch.float32, device=self.device).unsqueeze(0)
        return self.actor(o)[0].cpu().numpy()

    @torch.no_grad()
    def q_value(self, obs: np.ndarray, action: np.ndarray) -> float:
        """Q1(s, a) for one observation and action (the value estimate the bias columns use)."""
        o = torch.as_tensor(obs, dtype=torch.float32, device=self.device).unsqueeze(0)
        a = torch.as_tensor(action, dtype=torch.float32, device=self.device).unsqueeze(0)
        return float(self.critic.q1(o, a))

    def update(self, batch, policy_due: bool) -> dict[str, torch.Tensor]:
        """One critic step, and where the schedule says the policy is due one actor step and the target updates.

        Returns detached scalar tensors (no host sync): ``critic_loss``, ``q_mean``,
        and ``actor_loss`` on the calls that updated the actor.
        """
        self.updates += 1

        with torch.no_grad():
            # Select the target action according to the target policy and add clipped noise.
            next_action = self.actor_target(batch.next_obs)
            if self.smoothing:
                noise = torch.randn_like(next_action) * self.target_noise_std
                next_action = smoothed_target_action(next_action, noise, self.target_noise_clip,
                                                     self.low, self.high)
            # Compute the target Q value: the min over the twin target critics.
            target_q = td_target(batch.reward, batch.not_done,
                                 self.critic_target(batch.next_obs, next_action), self.gamma)

        # Regress every critic onto the shared target.
        current_qs = self.critic(batch.obs, batch.action)
        critic_loss = sum(F.mse_loss(q, target_q) for q in current_qs)
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()
        out = {"critic_loss": critic_loss.detach(), "q_mean": current_qs[0].detach().mean()}

        # Delayed policy updates: the actor and all target networks move once every d critic updates.
        if policy_due:
            actor_loss = -self.critic.q1(batch.obs, self.actor(batch.obs)).mean()
            self.actor_opt.zero_grad(set_to_none=True)
            actor_loss.backward()
            self.actor_opt.step()
            self.polyak(self.critic_target, self.critic, self.tau)
            self.polyak(self.actor_target, self.actor, self.tau)
            out["actor_loss"] = actor_loss.detach()
        return out

    def state_dict(self) -> dict:
        return {
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "actor_target": self.actor_target.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "updates": self.updates,
        }

    def load_state_dict(self, state: dict) -> None:
        for key in ("actor", "critic", "actor_target", "critic_target", "actor_opt", "critic_opt"):
            getattr(self, key).load_state_dict(state[key])
        self.updates = int(state["updates"])
