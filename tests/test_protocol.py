"""The seed study's loop as three switches (train.update_every, train.truncation_as_terminal, train.warmup) and
the protocol group that sets them, checked against counts worked out by hand on Pendulum-v1, whose episodes are
always 200 steps long and always end truncated by the time limit."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from helpers import TINY, compose_cfg, logs_of, make_trainer, spy_updates

from td3lab import train
from td3lab.config import ConfigError, validate
from td3lab.envs import EpisodeEnv, train_reset_seed
from td3lab.td3 import TD3
from td3lab.td3_fast import FastTD3

PENDULUM = ["env=pendulum", *TINY]
EPISODE = 200  # Pendulum-v1's time limit: every episode is cut there
SEED_LOOP = ["train.update_every=episode"]


def test_protocol_group_sets_the_three_switches():
    default = compose_cfg([])
    assert (default.train.update_every, default.train.truncation_as_terminal, default.train.warmup) == \
        ("step", False, "uniform")
    seed = compose_cfg(["protocol=seed_study"])
    assert (seed.train.update_every, seed.train.truncation_as_terminal, seed.train.warmup) == \
        ("episode", True, "policy")
    # Nothing else moves: the seed's tau=0.995 is the Polyak factor of the target, td3lab's tau = 1 - 0.995.
    assert seed.agent == default.agent
    small_tau = compose_cfg(["protocol=seed_study", "ablation=small_tau"])
    assert small_tau.agent.tau == 0.0005 and small_tau.train.update_every == "episode"
    # A switch given on the command line wins over the group: each can be tried alone.
    one = compose_cfg(["protocol=seed_study", "train.warmup=uniform"])
    assert (one.train.update_every, one.train.warmup) == ("episode", "uniform")


@pytest.mark.parametrize("override, allowed", [("train.update_every=epoch", "step or episode"),
                                               ("train.warmup=random", "uniform or policy")])
def test_a_bad_switch_value_names_the_field_and_what_is_allowed(override, allowed):
    cfg = compose_cfg([override])
    with pytest.raises(ConfigError) as info:
        validate(cfg)
    assert info.value.field == override.split("=")[0] and allowed in str(info.value)


def test_an_episode_is_followed_by_exactly_its_updates_and_none_happen_during_it(tmp_path):
    """start_steps 300 and a budget of 900 steps (4.5 episodes): episode 1 is all warm-up (no updates), episode 2
    has 100 steps past it, episodes 3-4 have 200, and the budget cuts episode 5 after 100 steps: its block runs
    at the cut. Every update runs at an episode's last step: 600 in all, total_steps - start_steps, as per-step."""
    cfg = compose_cfg([*PENDULUM, *SEED_LOOP, "agent.start_steps=300", "train.total_steps=900"])
    trainer = make_trainer(cfg, tmp_path)
    calls = spy_updates(trainer)
    trainer.train()
    trainer.rd.close()
    per_step = {}
    for step, _, _ in calls:
        per_step[step] = per_step.get(step, 0) + 1
    assert per_step == {400: 100, 600: 200, 800: 200, 900: 100}
    assert len(calls) == cfg.train.total_steps - cfg.agent.start_steps == trainer.agent.updates
    # Each block's indices count from 0.
    assert [i for s, i, _ in calls if s == 400] == list(range(100))
    assert [i for s, i, _ in calls if s == 600] == list(range(200))

    ref = compose_cfg([*PENDULUM, "agent.start_steps=300", "train.total_steps=900"])
    trainer = make_trainer(ref, tmp_path / "per_step")
    per_step_calls = spy_updates(trainer)
    trainer.train()
    trainer.rd.close()
    assert [s for s, _, _ in per_step_calls] == list(range(301, 901))  # one at each step past the warm-up
    assert all(i == 0 for _, i, _ in per_step_calls)


@pytest.mark.parametrize("impl", ["fast", "autograd"])
@pytest.mark.parametrize("delay, per_block", [(1, 200), (2, 100), (3, 67)])
def test_actor_updates_within_a_block_count_from_its_start(tmp_path, delay, per_block, impl):
    """A 200-update block moves the actor at i = 0, d, 2d, ...: ceil(200 / d) times (67 for d = 3, i = 0..198),
    with the fast update and with the readable one."""
    cfg = compose_cfg([*PENDULUM, *SEED_LOOP, f"agent.policy_delay={delay}", "train.total_steps=800",
                       f"agent.impl={impl}"])
    trainer = make_trainer(cfg, tmp_path)
    calls = spy_updates(trainer)
    trainer.train()
    trainer.rd.close()
    for end in (400, 600, 800):
        block = [(i, moved) for s, i, moved in calls if s == end]
        assert [i for i, moved in block if moved] == list(range(0, EPISODE, delay))
        assert sum(moved for _, moved in block) == per_block == math.ceil(EPISODE / delay)


@pytest.mark.parametrize("impl", [TD3, FastTD3], ids=["readable", "fast"])
@pytest.mark.parametrize("delay, in_block, per_step", [(1, 7, 7), (2, 4, 3), (3, 3, 2)])
def test_actor_and_targets_move_on_the_updates_the_schedule_names(impl, delay, in_block, per_step):
    """Seven updates: a block moves the actor and both targets at i % d == 0 (d=2: i = 0, 2, 4, 6), per-step at
    updates % d == 0 counting from 1 (d=2: the 2nd, 4th, 6th)."""
    from td3lab.buffer import Batch
    from td3lab.config import AgentConfig
    from td3lab.schedule import EpisodeBlock, PerStep

    g = torch.Generator().manual_seed(0)
    batch = Batch(torch.randn(16, 3, generator=g), torch.rand(16, 1, generator=g) * 4 - 2,
                  torch.randn(16, 1, generator=g), torch.randn(16, 3, generator=g), torch.ones(16, 1))
    for block, expected in ((True, in_block), (False, per_step)):
        torch.manual_seed(0)
        agent = impl(3, 1, np.array([-2.0]), np.array([2.0]),
                     AgentConfig(hidden_sizes=[8], policy_delay=delay), "cpu")
        schedule = EpisodeBlock(0, delay, 10**6, False) if block else PerStep(0, delay)
        moved = {"actor": 0, "actor_target": 0, "critic_target": 0}
        for i in range(7):
            before = {k: torch.cat([p.detach().flatten().clone() for p in getattr(agent, k).parameters()])
                      for k in moved}
            agent.update(batch, schedule.policy_due(agent.updates + 1, i))
            for k in moved:
                after = torch.cat([p.detach().flatten() for p in getattr(agent, k).parameters()])
                moved[k] += int(not torch.equal(before[k], after))
        assert moved == dict.fromkeys(moved, expected), (block, moved)


@pytest.mark.parametrize("as_terminal", [True, False])
def test_a_truncated_transition_is_stored_terminal_only_under_the_switch(tmp_path, as_terminal):
    cfg = compose_cfg([*PENDULUM, "train.total_steps=600", f"train.truncation_as_terminal={as_terminal}"])
    trainer = make_trainer(cfg, tmp_path)
    trainer.train()
    trainer.rd.close()
    not_done = trainer.buffer.column(4)[:, 0].numpy()
    cut = np.arange(EPISODE - 1, 600, EPISODE)  # rows 199, 399, 599: each episode's last step
    assert np.all(not_done[cut] == (0.0 if as_terminal else 1.0))
    assert np.all(np.delete(not_done, cut) == 1.0)


@pytest.mark.parametrize("noise", [0.1, 0.0])
def test_policy_warmup_acts_with_the_untrained_policy_plus_the_exploration_noise(tmp_path, noise):
    """Every warm-up action is clip(pi_0(s) + N(0, 0.1 x 2)) with pi_0 the initial actor (no update has run), the
    noise redrawn here from the run's own generator; at noise 0 the pure policy."""
    cfg = compose_cfg([*PENDULUM, "train.warmup=policy", f"agent.exploration_noise={noise}",
                       "agent.start_steps=300", "train.total_steps=300"])
    trainer = make_trainer(cfg, tmp_path)
    torch.manual_seed(cfg.seed)
    initial = FastTD3(3, 1, np.array([-2.0]), np.array([2.0]), cfg.agent, "cpu")
    initial.load_state_dict(trainer.agent.state_dict())
    trainer.train()
    trainer.rd.close()
    assert trainer.agent.updates == 0
    obs, actions = trainer.buffer.column(0).numpy(), trainer.buffer.column(1).numpy()
    rng = np.random.default_rng([cfg.seed, 0])  # the loop's exploration generator
    assert np.allclose(trainer.expl_std, 2.0 * noise)  # Pendulum's half-range is 2
    low, high = trainer.bounds.low, trainer.bounds.high
    expected = np.stack([np.clip(initial.act(o) + rng.normal(0.0, trainer.expl_std), low, high) for o in obs])
    np.testing.assert_array_equal(actions, expected.astype(np.float32))
    if noise == 0.0:
        np.testing.assert_array_equal(actions, np.stack([initial.act(o) for o in obs]))
    else:
        assert np.std(actions - np.stack([initial.act(o) for o in obs])) == pytest.approx(0.2, rel=0.2)


def test_uniform_warmup_is_not_the_policy(tmp_path):
    """The default warm-up draws from U(-2, 2) whatever the actor says (its std 4 / sqrt(12) = 1.15)."""
    cfg = compose_cfg([*PENDULUM, "agent.start_steps=400", "train.total_steps=400"])
    trainer = make_trainer(cfg, tmp_path)
    trainer.train()
    trainer.rd.close()
    assert trainer.buffer.column(1).numpy().std() == pytest.approx(4 / np.sqrt(12), rel=0.15)


SEED_PROTOCOL = [*PENDULUM, "protocol=seed_study", "train.total_steps=1400", "train.checkpoint_every=300"]


@pytest.mark.parametrize("where", ["inside a block", "between blocks"])
def test_a_crash_resumes_exactly_under_the_seed_protocol(tmp_path, monkeypatch, where):
    """Checkpoints fall at episode ends, after the episode's block: a crash in the middle of a block (the 501st update:
    the 3rd block, at step 800) or in the middle of an episode (step 1,050) resumes from step 600 or 1,000 to
    the same CSVs as a run never stopped."""
    train.run(compose_cfg(SEED_PROTOCOL), tmp_path / "ref")
    crashed = tmp_path / "crashed"
    if where == "inside a block":
        real = FastTD3.update

        def crash(self, batch, policy_due):
            if self.updates == 500:
                raise RuntimeError("simulated crash")
            return real(self, batch, policy_due)

        monkeypatch.setattr(FastTD3, "update", crash)
        resumed_from = 600
    else:
        real_reset, real_step = EpisodeEnv.reset, EpisodeEnv.step

        def reset(self, seed):  # arm the crash in training episode 6 (steps 1,001-1,200), not in an evaluation
            self.armed, self.steps = seed == train_reset_seed(0, 5), 0
            return real_reset(self, seed)

        def crash(self, action):
            self.steps += 1
            if self.armed and self.steps == 50:
                raise RuntimeError("simulated crash")
            return real_step(self, action)

        monkeypatch.setattr(EpisodeEnv, "reset", reset)
        monkeypatch.setattr(EpisodeEnv, "step", crash)
        resumed_from = 1000
    with pytest.raises(RuntimeError, match="simulated"):
        train.run(compose_cfg(SEED_PROTOCOL), crashed)
    ckpt = torch.load(crashed / "checkpoints" / "latest.pt", weights_only=False)
    assert ckpt["loop"]["global_step"] == resumed_from
    monkeypatch.undo()
    train.run(compose_cfg(SEED_PROTOCOL), crashed)
    assert logs_of(crashed) == logs_of(tmp_path / "ref")


def test_the_switches_change_what_is_computed_and_are_part_of_the_run(tmp_path):
    """Each switch alone changes the run's numbers (none is ignored), and a run dir refuses to resume under
    another protocol."""
    base = [*PENDULUM, "train.total_steps=800"]
    logs = {}
    for name, extra in {"per_step": [], "update_every": SEED_LOOP, "truncation": ["train.truncation_as_terminal=true"],
                        "warmup": ["train.warmup=policy"]}.items():
        train.run(compose_cfg([*base, *extra]), tmp_path / name)
        logs[name] = logs_of(tmp_path / name)
    for name in ("update_every", "truncation", "warmup"):
        assert logs[name]["evals"] != logs["per_step"]["evals"], name
    with pytest.raises(ConfigError, match=r"train\.(truncation_as_terminal|update_every|warmup)=.*the run already"):
        train.run(compose_cfg([*base, "protocol=seed_study"]), tmp_path / "per_step")


def test_a_run_dir_made_before_the_switches_resumes_per_step_and_refuses_the_seed_loop():
    """A run dir written before train.update_every, truncation_as_terminal and warmup existed (Stage 1's) holds the
    per-step loop: today's defaults resume it; protocol=seed_study is another run, refused, naming the key."""
    from pathlib import Path

    import yaml

    from td3lab.preflight import check_same_run, config_yaml

    now = compose_cfg([])
    stored = yaml.safe_load(config_yaml(now))
    for key in ("update_every", "truncation_as_terminal", "warmup"):
        del stored["train"][key]
    older = yaml.safe_dump(stored)
    assert check_same_run(older, config_yaml(now), Path("runs/ablation/baseline/seed_0")) is False  # not extended
    for overrides, key in ((["protocol=seed_study"], "train.truncation_as_terminal"),
                           (["train.update_every=episode"], "train.update_every"),
                           (["train.warmup=policy"], "train.warmup")):
        with pytest.raises(ConfigError) as info:
            check_same_run(older, config_yaml(compose_cfg(overrides)), Path("runs/ablation/baseline/seed_0"))
        assert info.value.field == key, overrides


@pytest.mark.parametrize("as_terminal", [True, False])
def test_a_terminal_transition_is_stored_terminal_whatever_the_switch(tmp_path, as_terminal):
    """BipedalWalker-v3 ends an episode where the walker falls (terminated, never cut in 600 steps of a 1,600-step
    limit): each such last step is stored with not_done = 0 under the switch and without it, every other step 1."""
    cfg = compose_cfg(["env=bipedal_walker", *TINY, "agent.hidden_sizes=[16]", "train.total_steps=600",
                       "train.eval_every=600", "train.eval_episodes=1",
                       f"train.truncation_as_terminal={as_terminal}"])
    trainer = make_trainer(cfg, tmp_path)
    trainer.train()
    trainer.rd.close()
    episodes = logs_of(tmp_path)["episodes"]
    assert len(episodes) >= 2 and all(float(r["terminated"]) == 1 for r in episodes)  # the falls tested here
    ends = np.array([int(r["global_step"]) for r in episodes]) - 1  # buffer rows of each episode's last step
    not_done = trainer.buffer.column(4)[:600, 0].numpy()
    assert np.all(not_done[ends] == 0.0)
    assert np.all(np.delete(not_done, ends) == 1.0)
