"""The actor and critic MLPs of the TD3 paper (400-300 ReLU by default)."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn


def mlp(in_dim: int, hidden_sizes: Sequence[int], out_dim: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    for width in hidden_sizes:
        layers += [nn.Linear(in_dim, width), nn.ReLU()]
        in_dim = width
    layers.append(nn.Linear(in_dim, out_dim))
    return nn.Sequential(*layers)


class Actor(nn.Module):
    """pi(s) = center + scale * tanh(MLP(s)): always inside the action bounds."""

    def __init__(self, obs_dim: int, act_dim: int, hidden_sizes: Sequence[int],
                 center: torch.Tensor, scale: torch.Tensor) -> None:
        super().__init__()
        self.net = mlp(obs_dim, hidden_sizes, act_dim)
        self.register_buffer("center", torch.as_tensor(center, dtype=torch.float32))
        self.register_buffer("scale", torch.as_tensor(scale, dtype=torch.float32))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.center + self.scale * torch.tanh(self.net(obs))


class Critic(nn.Module):
    """``n`` independent Q networks, each taking (s, a) together at its first layer."""

    def __init__(self, obs_dim: int, act_dim: int, hidden_sizes: Sequence[int], n: int) -> None:
        super().__init__()
        self.qs = nn.ModuleList(mlp(obs_dim + act_dim, hidden_sizes, 1) for _ in range(n))

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> list[torch.Tensor]:
        sa = torch.cat([obs, action], dim=-1)
        return [q(sa) for q in self.qs]

    def q1(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.qs[0](torch.cat([obs, action], dim=-1))
