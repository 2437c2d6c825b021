"""The update schedules (schedule.py): how many updates after each step, and which move the policy, by hand."""

from __future__ import annotations

import pytest
from helpers import compose_cfg

from td3lab.schedule import EpisodeBlock, PerStep, schedule_for


def test_per_step_updates_once_after_each_step_past_the_warm_up():
    s = PerStep(start_steps=3, policy_delay=2)
    assert [s.updates_now(step, 1, False) for step in range(1, 7)] == [0, 0, 0, 1, 1, 1]
    assert s.updates_now(5, 5, True) == 1  # an episode's end changes nothing


@pytest.mark.parametrize("delay, due", [(1, [1, 2, 3, 4, 5, 6]), (2, [2, 4, 6]), (3, [3, 6])])
def test_per_step_moves_the_policy_every_dth_update_of_the_run(delay, due):
    s = PerStep(0, delay)
    assert [u for u in range(1, 7) if s.policy_due(u, 0)] == due


def test_an_episode_block_runs_at_the_episode_end_one_update_a_step_past_the_warm_up():
    s = EpisodeBlock(start_steps=100, policy_delay=2, total_steps=1000, warmup_updates=False)
    assert s.updates_now(150, 150, False) == 0  # inside the episode: nothing
    assert s.updates_now(150, 150, True) == 50  # 150 steps, 100 of them the warm-up's
    assert s.updates_now(90, 90, True) == 0  # all warm-up
    assert s.updates_now(400, 200, True) == 200  # past the warm-up: every step
    assert s.updates_now(1000, 30, False) == 30  # the step budget cuts the episode: its block runs


def test_warmup_updates_counts_every_step_of_the_block():
    s = EpisodeBlock(start_steps=100, policy_delay=2, total_steps=1000, warmup_updates=True)
    assert s.updates_now(90, 90, True) == 90
    assert s.updates_now(150, 150, True) == 150


@pytest.mark.parametrize("delay, due", [(1, [0, 1, 2, 3, 4]), (2, [0, 2, 4]), (3, [0, 3])])
def test_a_block_moves_the_policy_by_the_index_from_its_start(delay, due):
    s = EpisodeBlock(0, delay, 1000, False)
    assert [i for i in range(5) if s.policy_due(57 + i, i)] == due  # the run's count does not matter


def test_the_config_chooses_the_schedule():
    assert schedule_for(compose_cfg(["agent.policy_delay=3"])) == PerStep(1000, 3)
    cfg = compose_cfg(["train.update_every=episode", "train.total_steps=5000", "agent.start_steps=10"])
    assert schedule_for(cfg) == EpisodeBlock(10, 2, 5000, False)
