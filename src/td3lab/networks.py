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
        return self.head(self.net(obs))

    def head(self, u: torch.Tensor) -> torch.Tensor:
        """The action from the last layer's output ``u``: center + scale * tanh(u)."""
        return self.center + self.scale * torch.tanh(u)


class Critic(nn.Module):
    """``n`` independent Q networks evaluated as one: each layer's weights stacked, one batched matmul a layer.

    Q_k(s, a) = MLP_k([s, a]) for k = 1..n, the pair (s, a) entering at the first layer. Members are
    initialised one after the other exactly as n separate ``nn.Linear`` MLPs would be, so a seed gives
    the same networks as the plain implementation.
    """

    def __init__(self, obs_dim: int, act_dim: int, hidden_sizes: Sequence[int], n: int) -> None:
        super().__init__()
        self.n = n
        sizes = [obs_dim + act_dim, *hidden_sizes, 1]
        members = [mlp(obs_dim + act_dim, hidden_sizes, 1) for _ in range(n)]
        linears = [[m for m in member if isinstance(m, nn.Linear)] for member in members]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for layer in range(len(sizes) - 1):
            # (n, in, out) and (n, 1, out): x @ W + b is baddbmm(b, x, W)
            self.weights.append(nn.Parameter(torch.stack([lin[layer].weight.detach().T for lin in linears])))
            self.biases.append(nn.Parameter(torch.stack([lin[layer].bias.detach()[None] for lin in linears])))

    def forward(self, obs: torch.Tensor, action: torch.Tensor, detach_weights: bool = False) -> torch.Tensor:
        """Every member's Q(s, a), shape (n, batch, 1); ``detach_weights`` as in ``q1``."""
        h = torch.cat([obs, action], dim=-1).unsqueeze(0).expand(self.n, -1, -1)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = torch.baddbmm(b.detach(), h, w.detach()) if detach_weights else torch.baddbmm(b, h, w)
            if i < last:
                h = torch.relu(h)
        return h

    def q1(self, obs: torch.Tensor, action: torch.Tensor, detach_weights: bool = False) -> torch.Tensor:
        """The first member's Q(s, a), shape (batch, 1).

        With ``detach_weights`` the gradient flows to ``action`` only: the actor step needs
        dQ/da, not the critic's weight gradients it would otherwise compute and throw away.
        """
        h = torch.cat([obs, action], dim=-1)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            w0, b0 = (w[0].detach(), b[0].detach()) if detach_weights else (w[0], b[0])
            h = torch.addmm(b0, h, w0)
            if i < last:
                h = torch.relu(h)
        return h
