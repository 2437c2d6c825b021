"""A preallocated uniform replay buffer; knows nothing of TD3."""

from __future__ import annotations

from collections.abc import Iterator
from typing import NamedTuple

import numpy as np
import torch


class Batch(NamedTuple):
    obs: torch.Tensor
    action: torch.Tensor
    reward: torch.Tensor  # (B, 1)
    next_obs: torch.Tensor
    not_done: torch.Tensor  # (B, 1): 0 where the row was stored terminal, 1 where the target bootstraps


class ReplayBuffer:
    """Ring buffer of transitions, one preallocated float32 tensor of rows on ``device``.

    A row is [obs, action, reward, next_obs, not_done]; sampling gathers the batch's rows
    with one index_select and hands out column views of it. On the CPU the tensor shares
    memory with a numpy view, so ``add`` writes one row with no tensor created. Indices
    come from torch's global generator, which the run seeds and checkpoints.
    """

    def __init__(self, obs_dim: int, act_dim: int, capacity: int, device: torch.device | str = "cpu") -> None:
        self.capacity = int(capacity)
        self.device = torch.device(device)
        self.ptr = 0
        self.size = 0
        widths = (obs_dim, act_dim, 1, obs_dim, 1)
        self._bounds = np.cumsum((0, *widths)).tolist()
        self.data = torch.empty((self.capacity, self._bounds[-1]), dtype=torch.float32, device=self.device)
        self._np = self.data.numpy() if self.device.type == "cpu" else None
        self._row = np.empty(self._bounds[-1], dtype=np.float32)

    def add(self, obs: np.ndarray, action: np.ndarray, reward: float, next_obs: np.ndarray, terminated: bool) -> None:
        row, b = self._row, self._bounds
        row[b[0]:b[1]], row[b[1]:b[2]], row[b[2]] = obs, action, reward
        row[b[3]:b[4]], row[b[4]] = next_obs, 0.0 if terminated else 1.0
        if self._np is not None:
            self._np[self.ptr] = row
        else:
            self.data[self.ptr].copy_(torch.from_numpy(row))
        self.ptr = (self.ptr + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int) -> Batch:
        """``batch_size`` transitions drawn uniformly with replacement."""
        idx = torch.randint(0, self.size, (batch_size,), device=self.device)
        rows = self.data.index_select(0, idx)
        b = self._bounds
        return Batch(*(rows[:, lo:hi] for lo, hi in zip(b[:-1], b[1:], strict=True)))

    def sample_block(self, n: int, batch_size: int) -> Iterator[Batch]:
        """``n`` batches of ``batch_size``, drawn uniformly with replacement from the rows stored now; the indices
        of all of them in one call (a block of updates adds no rows between its batches)."""
        idx = torch.randint(0, self.size, (n, batch_size), device=self.device)
        b = self._bounds
        for i in range(n):
            rows = self.data.index_select(0, idx[i])
            yield Batch(*(rows[:, lo:hi] for lo, hi in zip(b[:-1], b[1:], strict=True)))

    def column(self, k: int) -> torch.Tensor:
        """Field ``k`` (0 obs, 1 action, 2 reward, 3 next_obs, 4 not_done) of the stored transitions."""
        return self.data[: self.size, self._bounds[k]:self._bounds[k + 1]]

    def __len__(self) -> int:
        return self.size

    def state_dict(self) -> dict:
        """The stored transitions (a copy of the filled rows only) and the write position."""
        return {"ptr": self.ptr, "size": self.size, "data": self.data[: self.size].cpu().clone()}

    def load_state_dict(self, state: dict) -> None:
        n = int(state["size"])
        if n > self.capacity or state["data"].shape[1] != self.data.shape[1]:
            raise ValueError(f"checkpoint buffer {tuple(state['data'].shape)} does not fit {tuple(self.data.shape)}")
        self.data[:n].copy_(state["data"])
        self.ptr, self.size = int(state["ptr"]), n
