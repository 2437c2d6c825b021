"""TD3 (Fujimoto, van Hoof, Meger 2018): the algorithm in one file, tensors in, tensors out.

The three changes to DDPG are each behind the switch an ablation flips:
clipped double Q (``twin_critics``), delayed policy and target updates
(``policy_delay``: the update schedule, schedule.py, says which updates move the
policy), and target policy smoothing (``target_policy_noise``).
No files, no logging, no env, no schedule here.
"""

from __future__ import annotations

import copy

import numpy as np
import torch
from torch import nn

from td3lab.buffer import Batch
from td3lab.config import AgentConfig
from td3lab.networks import Actor, Critic


def smoothed_target_action(target_action: torch.Tensor, noise: torch.Tensor, noise_clip: torch.Tensor,
                           low: torch.Tensor, high: torch.Tensor) -> torch.Tensor:
    """Target policy smoothing: a' = clip(pi'(s') + clip(eps, -c, c), low, high)."""
    eps = torch.maximum(torch.minimum(noise, noise_clip), -noise_clip)
    return torch.maximum(torch.minimum(target_action + eps, high), low)


def td_target(reward: torch.Tensor, not_done: torch.Tensor, next_qs: torch.Tensor, gamma: float) -> torch.Tensor:
    """y = r + gamma * (1 - terminated) * min_k Q_k'(s', a'): clipped double Q over the (n, B, 1) critics."""
    return reward + not_done * gamma * next_qs.amin(dim=0)


@torch.no_grad()
def polyak_update(target: nn.Module, online: nn.Module, tau: float) -> None:
    """target <- tau * online + (1 - tau) * target, all parameters in one fused call."""
    torch._foreach_lerp_(list(target.parameters()), list(online.parameters()), tau)


def make_adam(params, lr: float) -> torch.optim.Adam:
    """Adam with PyTorch's fused kernel (one pass over all parameters); foreach where fusing is not built."""
    params = list(params)
    try:
        return torch.optim.Adam(params, lr=lr, fused=True)
    except (RuntimeError, ValueError):
        return torch.optim.Adam(params, lr=lr, foreach=True)


class TD3:
    """The agent: networks, optimizers and the update; acting is deterministic (noise is the caller's)."""

    def __init__(self, obs_dim: int, act_dim: int, low: np.ndarray, high: np.ndarray,
                 cfg: AgentConfig, device: torch.device | str = "cpu") -> None:
        self.device = torch.device(device)
        self.cfg = cfg  # a switch added to AgentConfig is read here as self.cfg.<name>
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
        self.critic = Critic(obs_dim, act_dim, cfg.hidden_sizes, n=2 if cfg.twin_critics else 1).to(self.device)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_opt = make_adam(self.actor.parameters(), cfg.actor_lr)
        self.critic_opt = make_adam(self.critic.parameters(), cfg.critic_lr)
        self.updates = 0

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        """pi(s) for one observation, without noise."""
        o = torch.as_tensor(obs, dtype=torch.float32, device=self.device).unsqueeze(0)
        return self.actor(o)[0].cpu().numpy()

    @torch.no_grad()
    def act_each(self, obs: np.ndarray) -> np.ndarray:
        """pi(s) for each row of ``obs`` (K, obs_dim) in one batched product a layer, where each row is a product of
        its own ((K, 1, n) by (K, n, m)) and the output head runs row by row, as ``act`` runs it: each action is
        meant to equal ``act(row)`` to the bit (the evaluation checks it on its first observations)."""
        h = torch.as_tensor(obs, dtype=torch.float32, device=self.device).unsqueeze(1)
        for layer in self.actor.net:
            if isinstance(layer, nn.Linear):
                h = torch.baddbmm(layer.bias, h, layer.weight.t().expand(h.shape[0], -1, -1))
            else:
                h = layer(h)
        return np.stack([self._head(h[k]).cpu().numpy()[0] for k in range(h.shape[0])])

    def _head(self, u: torch.Tensor) -> torch.Tensor:
        """The action from the actor's last layer output, computed as ``act`` computes it."""
        return self.actor.head(u)

    @torch.no_grad()
    def q_value(self, obs: np.ndarray, action: np.ndarray) -> float:
        """Q1(s, a) for one observation and action (the value estimate the bias columns use)."""
        o = torch.as_tensor(obs, dtype=torch.float32, device=self.device).unsqueeze(0)
        a = torch.as_tensor(action, dtype=torch.float32, device=self.device).unsqueeze(0)
        return float(self.critic.q1(o, a))

    def actor_objective(self, obs: torch.Tensor) -> torch.Tensor:
        """What the actor maximises: Q1(s, pi(s)), the critic's weights held constant (no gradient computed for
        them). (B, 1)."""
        return self.critic.q1(obs, self.actor(obs), detach_weights=True)

    def update(self, batch: Batch, policy_due: bool) -> dict[str, torch.Tensor]:
        """One critic step, and where ``policy_due`` one actor step and the target updates.

        ``policy_due``: the update schedule's answer (schedule.py), every ``policy_delay``-th update by its
        count. Returns detached scalar tensors (no host sync): ``critic_loss``, ``q_mean``, and ``actor_loss``
        on the calls that updated the actor.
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

        # Regress every critic onto the shared target: the sum of the critics' mean squared errors.
        current_qs = self.critic(batch.obs, batch.action)
        critic_loss = (current_qs - target_q).square().mean(dim=(1, 2)).sum()
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()
        out = {"critic_loss": critic_loss.detach(), "q_mean": current_qs[0].detach().mean()}

        # Delayed policy updates: the actor and all target networks move once every d critic updates.
        if policy_due:
            actor_loss = -self.actor_objective(batch.obs).mean()
            self.actor_opt.zero_grad(set_to_none=True)
            actor_loss.backward()
            self.actor_opt.step()
            polyak_update(self.critic_target, self.critic, self.tau)
            polyak_update(self.actor_target, self.actor, self.tau)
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
