"""The episode budget (train.total_episodes): a run stops at the end of that episode or at train.total_steps,
whichever comes first; like total_steps it is a budget, so a larger one extends a completed run exactly."""

from __future__ import annotations

import os
import signal

import pandas as pd
import pytest
from helpers import TINY, compose_cfg, fake_run, logs_of

from td3lab import train
from td3lab.config import ConfigError
from td3lab.envs import EpisodeEnv
from td3lab.preflight import check_same_run, config_yaml
from td3lab.signals import Stopped

# Pendulum's episodes are 200 steps: episode k ends at step 200 k.
PENDULUM = ["env=pendulum", *TINY, "train.eval_every=600", "train.checkpoint_every=400"]


def test_a_run_stops_at_the_end_of_its_last_episode(tmp_path):
    cfg = compose_cfg([*PENDULUM, "train.total_steps=100000", "train.total_episodes=3"])
    status, _ = train.run(cfg, tmp_path)
    assert status["state"] == "completed" and status["global_step"] == 600 and status["episodes"] == 3
    assert status["total_episodes"] == 3 and status["total_steps"] == 100000
    episodes = pd.read_csv(tmp_path / "episodes.csv")
    assert episodes["episode"].tolist() == [1, 2, 3]
    assert pd.read_csv(tmp_path / "evals.csv")["global_step"].tolist() == [600]  # the final evaluation


def test_the_step_budget_stops_a_run_first_when_it_comes_first(tmp_path):
    status, _ = train.run(compose_cfg([*PENDULUM, "train.total_steps=500", "train.total_episodes=10"]), tmp_path)
    assert status["global_step"] == 500 and status["episodes"] == 2  # the third episode was cut at 500


def test_an_episode_budget_equals_the_step_budget_that_ends_at_the_same_step(tmp_path):
    """Per step and under the seed study's loop: 3 episodes and 600 steps are the same run, to the last bit."""
    for loop in ("per_step", "seed_study"):
        by_episodes, by_steps = tmp_path / f"{loop}_episodes", tmp_path / f"{loop}_steps"
        train.run(compose_cfg([*PENDULUM, f"protocol={loop}", "train.total_steps=100000",
                               "train.total_episodes=3"]), by_episodes)
        train.run(compose_cfg([*PENDULUM, f"protocol={loop}", "train.total_steps=600"]), by_steps)
        assert logs_of(by_episodes) == logs_of(by_steps)


def test_the_last_episodes_block_runs_before_the_stop(tmp_path):
    """train.update_every=episode: the three blocks are 0, 200 and 200 updates (the warm-up is the first 200 steps),
    so a run that stopped before its last block would log 200 updates, not 400."""
    cfg = compose_cfg([*PENDULUM, "protocol=seed_study", "train.total_steps=100000", "train.total_episodes=3"])
    train.run(cfg, tmp_path)
    losses = pd.read_csv(tmp_path / "losses.csv")
    assert losses["updates"].tolist() == [100, 200, 300, 400]
    assert losses["global_step"].tolist() == [400, 400, 600, 600]  # each row at the end of its block


def test_a_completed_run_extends_to_a_larger_episode_budget_exactly(tmp_path):
    """Stop at 3 episodes with the buffer kept, extend to 6: the CSVs equal a run that had 6 from the start."""
    extended, straight = tmp_path / "extended", tmp_path / "straight"
    base = [*PENDULUM, "train.total_steps=1400", "train.keep_buffer=true"]
    train.run(compose_cfg([*base, "train.total_episodes=3"]), extended)
    status, already = train.run(compose_cfg([*base, "train.total_episodes=6"]), extended)
    assert not already and status["state"] == "completed" and status["global_step"] == 1200
    assert "total_episodes: 6" in (extended / "config.yaml").read_text()
    train.run(compose_cfg([*base, "train.total_episodes=6"]), straight)
    assert logs_of(extended) == logs_of(straight)
    # The same budget again: nothing to do, nothing written.
    assert train.run(compose_cfg([*base, "train.total_episodes=6"]), extended)[1] is True
    # No episode budget is larger than any: the run goes on to the step budget.
    status, _ = train.run(compose_cfg(base), extended)
    assert status["global_step"] == 1400 and status["total_episodes"] is None


def test_a_run_extended_in_steps_records_its_new_budget_and_trains_on_from_where_it_stopped(tmp_path):
    """The cheap extension (one 200-step episode, the buffer kept, then 400 steps): config.yaml records the new
    budget, the run trains on from step 200 to 400, and its first episode's row is kept as written."""
    base = [*PENDULUM, "agent.start_steps=150", "train.keep_buffer=true"]
    train.run(compose_cfg([*base, "train.total_steps=200"]), tmp_path)
    first = (tmp_path / "episodes.csv").read_text()
    status, already = train.run(compose_cfg([*base, "train.total_steps=400"]), tmp_path)
    assert (status["state"], status["global_step"], already) == ("completed", 400, False)
    assert "total_steps: 400" in (tmp_path / "config.yaml").read_text()
    episodes = (tmp_path / "episodes.csv").read_text()
    assert episodes.startswith(first) and len(episodes.splitlines()) == 3  # the header and two episodes


def test_a_stopped_run_resumes_to_its_episode_budget_exactly(tmp_path, monkeypatch):
    """SIGTERM in the middle of episode 3: the run checkpoints at that episode's end and stops; the same command
    resumes it to its budget, and the CSVs equal an uninterrupted run."""
    stopped, straight = tmp_path / "stopped", tmp_path / "straight"
    args = [*PENDULUM, "train.total_steps=100000", "train.total_episodes=5"]
    real_step, steps = EpisodeEnv.step, []

    def step_then_signal(self, action):
        steps.append(1)
        if len(steps) == 450:
            os.kill(os.getpid(), signal.SIGTERM)
        return real_step(self, action)

    monkeypatch.setattr(EpisodeEnv, "step", step_then_signal)
    with pytest.raises(Stopped):
        train.run(compose_cfg(args), stopped)
    monkeypatch.setattr(EpisodeEnv, "step", real_step)
    status, _ = train.run(compose_cfg(args), stopped)
    assert status["state"] == "completed" and status["episodes"] == 5 and status["global_step"] == 1000
    train.run(compose_cfg(args), straight)
    assert logs_of(stopped) == logs_of(straight)


def test_a_smaller_episode_budget_or_adding_one_is_another_run(tmp_path):
    base = [*PENDULUM, "train.total_steps=100000", "train.keep_buffer=true"]
    train.run(compose_cfg([*base, "train.total_episodes=3"]), tmp_path / "a")
    with pytest.raises(ConfigError, match="train.total_episodes=2 is not allowed"):
        train.run(compose_cfg([*base, "train.total_episodes=2"]), tmp_path / "a")
    train.run(compose_cfg([*PENDULUM, "train.total_steps=600", "train.keep_buffer=true"]), tmp_path / "b")
    with pytest.raises(ConfigError, match="train.total_episodes=4 is not allowed"):  # no budget -> a budget
        train.run(compose_cfg([*PENDULUM, "train.total_steps=600", "train.keep_buffer=true",
                               "train.total_episodes=4"]), tmp_path / "b")


def test_check_same_run_orders_budgets_with_none_as_the_largest(tmp_path):
    def config(steps, episodes):
        return config_yaml(compose_cfg([*PENDULUM, f"train.total_steps={steps}",
                                              f"train.total_episodes={episodes}"]))

    old = config(1000, 5)
    assert check_same_run(old, config(1000, 6), tmp_path) is True
    assert check_same_run(old, config(2000, 5), tmp_path) is True
    assert check_same_run(old, config(1000, "null"), tmp_path) is True
    assert check_same_run(old, old, tmp_path) is False
    with pytest.raises(ConfigError, match="train.total_steps=999"):  # one grows, the other shrinks
        check_same_run(old, config(999, 6), tmp_path)
    with pytest.raises(ConfigError, match="train.total_episodes=5"):  # no budget is larger than any
        check_same_run(config(1000, "null"), old, tmp_path)


def test_the_report_names_each_runs_budget_in_both_units(tmp_path):
    from td3lab.analysis import load_runs
    from td3lab.analysis.captions import what_ran
    from td3lab.analysis.stats import per_run

    for seed in (0, 1):
        d = fake_run(tmp_path, "baseline", seed, evals=[(400, -50.0), (800, 10.0 + seed)], total=5000, episodes=4)
        (d / "config.yaml").write_text((d / "config.yaml").read_text() + "  total_episodes: 4\n")
    table = per_run(load_runs(tmp_path)).assign(included=True)
    assert table["reached_step"].tolist() == [800, 800]  # where they stopped, not the 5,000-step cap
    line = what_ran(table)
    assert "a budget of 4 training episodes or 5,000 env steps a run, whichever comes first" in line
    assert "(they stopped at 800 env steps)" in line and "; 4 training episodes a run." in line


def test_a_larger_budget_that_the_other_still_stops_is_the_same_completed_run(tmp_path):
    """Stopped at 3 episodes with a cap of 1,000 steps: a larger cap trains nothing more (the episode budget still
    stops it where it stopped), so it is the completed run: nothing written, its identity unchanged."""
    base = [*PENDULUM, "train.keep_buffer=true", "train.total_episodes=3"]
    train.run(compose_cfg([*base, "train.total_steps=1000"]), tmp_path)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()}
    status, already = train.run(compose_cfg([*base, "train.total_steps=5000"]), tmp_path)
    assert already and status["global_step"] == 600
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()} == before


def test_extending_without_the_buffer_names_the_budget_that_grew(tmp_path):
    train.run(compose_cfg([*PENDULUM, "train.total_steps=1000", "train.total_episodes=3"]), tmp_path)
    with pytest.raises(ConfigError, match=r"train.total_episodes=4 is not allowed: 3, the budget of the completed "
                                          r"run .*train.keep_buffer=true"):
        train.run(compose_cfg([*PENDULUM, "train.total_steps=1000", "train.total_episodes=4"]), tmp_path)


def test_runs_with_and_without_an_episode_budget_are_labelled_apart(tmp_path):
    from td3lab.analysis import load_runs

    fake_run(tmp_path, "baseline", 0, evals=[(400, -50.0)], total=5000, episodes=4)
    d = fake_run(tmp_path, "baseline", 1, evals=[(400, -40.0)], total=5000, episodes=4)
    (d / "config.yaml").write_text((d / "config.yaml").read_text() + "  total_episodes: 4\n")
    labels = sorted(load_runs(tmp_path).runs["configuration"])
    assert labels == ["baseline · train.total_episodes=4", "baseline · train.total_episodes=None"]
