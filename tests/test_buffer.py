"""The replay buffer: rows stored as given, sampled whole, wrapped, checkpointed."""

from __future__ import annotations

import re

import numpy as np
import pytest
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


def test_each_column_is_its_field_whole_and_a_state_that_does_not_fit_is_refused():
    """column(k): field k of the stored rows, all its width (obs 2, action 1, reward 1, next_obs 2, not_done 1).
    A checkpointed buffer with more rows than the capacity, or rows of another width (another env), is refused
    naming both shapes, and the buffer keeps what it held."""
    buf = ReplayBuffer(obs_dim=2, act_dim=1, capacity=4)
    _fill(buf, 3)
    i = torch.tensor([[0.0], [1.0], [2.0]])
    assert torch.equal(buf.column(0), i.repeat(1, 2)) and torch.equal(buf.column(1), -i)
    assert torch.equal(buf.column(2), 10 * i) and torch.equal(buf.column(3), (i + 0.5).repeat(1, 2))
    assert torch.equal(buf.column(4), torch.tensor([[0.0], [1.0], [1.0]]))  # row 0 terminated (0 % 3 == 0)
    big = ReplayBuffer(obs_dim=2, act_dim=1, capacity=8)
    _fill(big, 6)
    wide = ReplayBuffer(obs_dim=3, act_dim=1, capacity=4)
    for _ in range(2):
        wide.add(np.zeros(3, np.float32), np.zeros(1, np.float32), 0.0, np.zeros(3, np.float32), terminated=False)
    before = buf.data.clone()
    for other, shape in ((big, "(6, 7)"), (wide, "(2, 9)")):
        with pytest.raises(ValueError, match=re.escape(f"checkpoint buffer {shape} does not fit (4, 7)")):
            buf.load_state_dict(other.state_dict())
        assert torch.equal(buf.data, before) and (buf.ptr, buf.size) == (3, 3)


def test_after_the_ring_wraps_every_stored_row_is_sampled_both_ways():
    """Capacity 4 after 6 adds holds transitions 4, 5, 2, 3 (ptr 2): sampling must reach the rows at and past ptr
    (2 and 3), not only those written last ([0, ptr)); sample and sample_block alike."""
    buf = ReplayBuffer(obs_dim=2, act_dim=1, capacity=4)
    _fill(buf, 6)
    torch.manual_seed(0)
    assert set(buf.sample(200).obs[:, 0].tolist()) == {2.0, 3.0, 4.0, 5.0}
    block = list(buf.sample_block(5, 40))
    assert len(block) == 5 and all(b.obs.shape == (40, 2) for b in block)
    assert set(torch.cat([b.obs[:, 0] for b in block]).tolist()) == {2.0, 3.0, 4.0, 5.0}
    assert all(torch.equal(b.reward[:, 0], 10 * b.obs[:, 0]) for b in block)  # whole rows, not mixed ones


def test_a_blocks_batches_are_independent_uniform_draws_over_every_stored_row():
    """sample_block(n, b): n batches, each b rows drawn with replacement from all `size` rows (the last row
    included), the batches drawn apart from each other: the same torch seed gives the same indices as n
    independent draws of one (n, b) call, and no two batches of a block are the same rows."""
    buf = ReplayBuffer(obs_dim=2, act_dim=1, capacity=10)
    _fill(buf, 7)
    torch.manual_seed(0)
    batches = list(buf.sample_block(400, 16))
    assert len(batches) == 400 and all(b.obs.shape == (16, 2) for b in batches)
    rows = torch.cat([b.obs[:, 0] for b in batches])
    counts = torch.bincount(rows.long(), minlength=7)
    assert counts.numel() == 7 and (counts > 0).all()  # every stored row, the last (6) included, none beyond
    assert counts.sum() == 400 * 16 and counts.min() > 0.8 * 400 * 16 / 7  # about uniform (914 a row expected)
    firsts = {tuple(b.obs[:, 0].tolist()) for b in batches}
    assert len(firsts) == 400  # no batch repeats another's indices
    torch.manual_seed(0)
    expected = torch.randint(0, 7, (400, 16))
    assert torch.equal(torch.stack([b.obs[:, 0] for b in batches]).long(), expected)
    for b in batches[:5]:  # whole transitions
        i = b.obs[:, 0]
        assert torch.equal(b.action[:, 0], -i) and torch.equal(b.reward[:, 0], 10 * i)


def test_a_walkers_transition_is_stored_field_by_field_at_its_own_widths():
    """BipedalWalker-v3's widths (obs 24, action 4): one transition comes back whole, each field in its own
    columns (obs 0-23, action 24-27, reward 28, next_obs 29-52, not_done 53), none spilling into the next."""
    buf = ReplayBuffer(obs_dim=24, act_dim=4, capacity=3)
    obs, action = np.arange(24, dtype=np.float32), np.array([-1.0, -0.5, 0.5, 1.0], np.float32)
    buf.add(obs, action, 7.25, obs + 100, terminated=True)
    assert buf.data.shape == (3, 54)
    b = buf.sample(2)
    assert torch.equal(b.obs, torch.from_numpy(obs).repeat(2, 1))
    assert torch.equal(b.action, torch.from_numpy(action).repeat(2, 1))
    assert b.reward.tolist() == [[7.25], [7.25]] and b.not_done.tolist() == [[0.0], [0.0]]
    assert torch.equal(b.next_obs, torch.from_numpy(obs + 100).repeat(2, 1))
