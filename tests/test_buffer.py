"""The replay buffer: rows stored as given, sampled whole, wrapped, checkpointed."""

from __future__ import annotations

import numpy as np
import torch

from td3lab.buffer import ReplayBuffer


def _fill(buf: ReplayBuffer, n: int) -> None:
    for i in range(n):
        buf.add(np.full(2, i, np.float32), np.full(1, -i, np.float32), float(10 * i), np.full(2, i + 0.5, np.float32),
                terminated=(i % 3 == 0))


def test_sample_returns_whole_transitions():
    buf = ReplayBuffer(obs_dim=2, act_dim=1, capacity=10)
    _fill(buf, 5)
    torch.manual_seed(0)
    b = buf.sample(64)
    i = b.obs[:, 0]
    assert set(i.tolist()) == {0.0, 1.0, 2.0, 3.0, 4.0}  # uniform over what is stored, with replacement
    assert torch.equal(b.obs[:, 1], i) and torch.equal(b.action[:, 0], -i)
    assert torch.equal(b.reward[:, 0], 10 * i) and torch.equal(b.next_obs[:, 0], i + 0.5)
    assert torch.equal(b.not_done[:, 0], (i % 3 != 0).float())
    assert b.obs.shape == (64, 2) and b.reward.shape == (64, 1)


def test_ring_overwrites_the_oldest_and_state_round_trips():
    buf = ReplayBuffer(obs_dim=2, act_dim=1, capacity=4)
    _fill(buf, 6)
    assert len(buf) == 4 and buf.ptr == 2
    assert buf.column(0)[:, 0].tolist() == [4.0, 5.0, 2.0, 3.0]
    other = ReplayBuffer(obs_dim=2, act_dim=1, capacity=4)
    other.load_state_dict(buf.state_dict())
    assert torch.equal(other.data, buf.data) and (other.ptr, other.size) == (2, 4)
