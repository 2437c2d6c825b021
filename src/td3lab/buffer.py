"""A preallocated uniform replay buffer; knows nothing of TD3."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch


class Batch(NamedTuple):
    obs: torch.Tensor
    action: torch.Tensor
    reward: torch.Tensor  # (B, 1)
    next_obs: torch.Tensor
    not_done: torch.Tensor  # (B, 1): 0 where the episode terminated, 1 otherwise (truncation bootstraps)


class ReplayBuffer:
    """Ring buffer of transitions, stored as float32 tensors on ``device``.

    On the CPU the tensors share memory with numpy views, so ``add`` is a few
    array writes with no tensor creation; sampling draws indices from torch's
    global generator, which the run seeds and checkpoints.
    """

    def __init__(self, obs_dim: int, act_dim: int, capacity: int, device: torch.device | str = "cpu") -> None:
        self.capacity = int(capacity)
        self.device = torch.device(device)
        self.ptr = 0
        self.size = 0

        def alloc(width: int) -> torch.Tensor:
            return torch.empty((self.capacity, width), dtype=torch.float32, device=self.device)

        self.obs, self.next_obs = alloc(obs_dim), alloc(obs_dim)
        self.action, self.reward, self.not_done = alloc(act_dim), alloc(1), alloc(1)
        self._fields = (self.obs, self.action, self.reward, self.next_obs, self.not_done)
        self._np = tuple(t.numpy() for t in self._fields) if self.device.type == "cpu" else None

    def add(self, obs: np.ndarray, action: np.ndarray, reward: float, next_obs: np.ndarray, terminated: bool) -> None:
        i = self.ptr
        values = (obs, action, reward, next_obs, 0.0 if terminated else 1.0)
        if self._np is not None:
            for array, value in zip(self._np, values, strict=False):
                array[i] = value
        else:
            for tensor, value in zip(self._fields, values, strict=False):
                tensor[i] = torch.as_tensor(value, dtype=torch.float32)
        self.ptr = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int) -> Batch:
        """``batch_size`` transitions drawn uniformly with replacement."""
        idx = torch.randint(0, self.size, (batch_size,), device=self.device)
        return Batch(*(t.index_select(0, idx) for t in self._fields))

    def __len__(self) -> int:
        return self.size

    def state_dict(self) -> dict:
        """The stored transitions (copies of the filled rows only) and the write position."""
        n = self.size
        return {
            "ptr": self.ptr,
            "size": n,
            "fields": [t[:n].cpu().clone() for t in self._fields],
        }

    def load_state_dict(self, state: dict) -> None:
        n = int(state["size"])
        if n > self.capacity:
            raise ValueError(f"checkpoint buffer holds {n} transitions, capacity is {self.capacity}")
        for tensor, saved in zip(self._fields, state["fields"], strict=False):
            tensor[:n].copy_(saved)
        self.ptr, self.size = int(state["ptr"]), n
