"""The loop's behaviour, by what it writes: exploration noise, fixed evaluation seeds, snapshots and the solved
bookkeeping, a replay buffer that wraps around across a resume, and the agent each ablation builds."""

from __future__ import annotations

import csv
import time

import numpy as np
import pandas as pd
import pytest
import torch
from helpers import ABLATIONS, TINY, compose_cfg, logs_of, make_trainer, spy_updates

from td3lab import train
from td3lab.td3_fast import FastTD3

PENDULUM = ["env=pendulum", *TINY]


@pytest.mark.parametrize("ablation, std", [("baseline", 0.2), ("no_exploration_noise", 0.0)])
def test_exploration_is_uniform_then_policy_plus_scaled_clipped_noise(tmp_path, monkeypatch, ablation, std):
    """Pendulum's torque is in [-2, 2] (half-range 2): the noise std is 0.1 x 2 = 0.2, after start_steps only.

    The policy is pinned to 1.7 so that the noise alone is seen, and the clip at 2.0 bites.
    """
    cfg = compose_cfg([*PENDULUM, f"ablation={ablation}", "train.total_steps=3000", "agent.start_steps=1000"])
    trainer = make_trainer(cfg, tmp_path)
    monkeypatch.setattr(FastTD3, "act", lambda self, obs: np.array([1.7], dtype=np.float32))
    trainer.train()
    trainer.rd.close()
    actions = trainer.buffer.column(1)[:, 0].numpy()
    warm, policy = actions[:1000], actions[1000:3000]
    assert warm.min() >= -2.0 and warm.max() <= 2.0
    assert warm.std() == pytest.approx(4 / np.sqrt(12), rel=0.08)  # uniform on [-2, 2]
    assert warm.min() < -1.8 and warm.max() > 1.8
    assert policy.max() <= 2.0
    if std == 0.0:
        assert np.all(policy == np.float32(1.7))  # the pure policy
    else:
        below = policy[policy < 2.0]
        # clip(1.7 + N(0, 0.2), -2, 2): P(clipped) = P(z > 1.5) = 6.7%.
        assert np.mean(policy == 2.0) == pytest.approx(0.0668, abs=0.02)
        assert np.median(policy - 1.7) == pytest.approx(0.0, abs=0.02)
        assert np.percentile(below - 1.7, 16) == pytest.approx(-0.2, abs=0.03)  # one std below


def test_each_exploring_action_is_drawn_from_the_runs_generator_exactly(tmp_path, monkeypatch):
    """Trainer.explore, draw for draw against a copy of the run's generator (Pendulum: torque in [-2, 2], so the
    noise std is 0.1 x 2 = 0.2): uniform on [-2, 2] before start_steps (100; step 99 is the last), the policy plus
    N(0, 0.2) from step 100, clipped to the bounds (a policy pinned at +5 or -5 acts at 2 or -2), a float32 action;
    with train.warmup=policy the warm-up acts as after it."""
    import copy

    for warmup in ("uniform", "policy"):
        cfg = compose_cfg([*PENDULUM, "agent.start_steps=100", "train.total_steps=400", f"train.warmup={warmup}"])
        trainer = make_trainer(cfg, tmp_path / warmup)
        obs = np.array([0.1, -0.2, 0.3], dtype=np.float32)
        policy = trainer.agent.act(obs)
        for step in (0, 99, 100, 300):
            trainer.loop.global_step = step
            twin = copy.deepcopy(trainer.rng)
            action = trainer.explore(obs)
            uniform = warmup == "uniform" and step < 100
            std = np.float32(0.2)  # the half-range's float32 times 0.1
            expected = twin.uniform(-2.0, 2.0, 1) if uniform else np.clip(policy + twin.normal(0.0, std, 1), -2, 2)
            assert action.dtype == np.float32 and np.array_equal(action, expected.astype(np.float32)), (warmup, step)
        for pinned, bound in ((5.0, 2.0), (-5.0, -2.0)):
            monkeypatch.setattr(FastTD3, "act", lambda self, obs, p=pinned: np.array([p], dtype=np.float32))
            assert trainer.explore(obs).tolist() == [bound]
        monkeypatch.undo()


def test_evaluation_is_fixed_and_does_not_touch_training(tmp_path):
    """Two evaluations of an unchanged actor are equal; the training CSVs do not depend on eval_episodes."""
    cfg = compose_cfg([*PENDULUM, "train.total_steps=600", "train.eval_every=600"])
    trainer = make_trainer(cfg, tmp_path / "a")
    trainer.train()
    first = pd.read_csv(tmp_path / "a" / "evals.csv").iloc[-1]
    trainer.evaluate()
    trainer.rd.close()
    again = pd.read_csv(tmp_path / "a" / "evals.csv").iloc[-1]
    for col in ("eval_mean", "eval_std", "eval_min", "eval_max", "q_estimate", "mc_return"):
        assert again[col] == first[col], col

    runs = {}
    for n in (1, 4):
        run_dir = tmp_path / f"eval{n}"
        train.run(compose_cfg([*PENDULUM, "train.total_steps=1200", "train.eval_every=400",
                               f"train.eval_episodes={n}"]), run_dir)
        runs[n] = logs_of(run_dir)
    assert runs[1]["episodes"] == runs[4]["episodes"] and runs[1]["losses"] == runs[4]["losses"]
    assert runs[1]["evals"] != runs[4]["evals"]


def test_snapshots_and_solved_bookkeeping(tmp_path):
    """A threshold every return passes: solved in training at the solve_window-th episode, in evaluation at the
    first one; snapshots every 3 episodes after episode 2."""
    cfg = compose_cfg([*PENDULUM, "train.total_steps=2000", "env.solve_threshold=-100000", "env.solve_window=4",
                       "train.snapshot_after_episode=2", "train.snapshot_every_episodes=3"])
    status, _ = train.run(cfg, tmp_path)
    assert status["solved_train_episode"] == 4 and status["solved_eval_step"] == 500
    names = sorted(p.name for p in (tmp_path / "checkpoints").glob("actor_*.pt"))
    assert names == ["actor_ep3.pt", "actor_ep6.pt", "actor_ep9.pt", "actor_solved_eval.pt", "actor_solved_train.pt"]
    snap = torch.load(tmp_path / "checkpoints" / "actor_ep3.pt", weights_only=False)
    assert set(snap["actor"]) >= {"net.0.weight", "net.0.bias", "center", "scale"}

    never = compose_cfg([*PENDULUM, "train.total_steps=1000", "env.solve_threshold=100000"])
    status, _ = train.run(never, tmp_path / "never")
    assert status["solved_train_episode"] is None and status["solved_eval_step"] is None
    assert not list((tmp_path / "never" / "checkpoints").glob("actor_solved*"))


def test_the_first_evaluation_at_the_threshold_is_the_solved_one_and_its_actor_is_kept(tmp_path):
    """Cheap bookkeeping of solving (400 steps, an evaluation every 100): with a threshold every evaluation passes,
    the first one (step 100) is the solved one, later ones change nothing, and checkpoints/actor_solved_eval.pt
    holds the actor; with no threshold (null), nothing is solved and no snapshot is written."""
    base = [*PENDULUM, "agent.start_steps=150", "train.total_steps=400", "train.eval_every=100"]
    status, _ = train.run(compose_cfg([*base, "env.solve_threshold=-100000"]), tmp_path / "low")
    assert status["solved_eval_step"] == 100
    snap = torch.load(tmp_path / "low" / "checkpoints" / "actor_solved_eval.pt", weights_only=False)
    assert set(snap["actor"]) >= {"net.0.weight", "net.0.bias", "center", "scale"}
    status, _ = train.run(compose_cfg([*base, "env.solve_threshold=null"]), tmp_path / "none")
    assert status["solved_eval_step"] is None and status["solved_train_episode"] is None
    assert not list((tmp_path / "none" / "checkpoints").glob("actor_solved*"))


def test_an_evaluation_exactly_at_the_threshold_solves_the_run(tmp_path):
    """Reaching the solve threshold is >=: a run whose threshold is exactly its step-100 evaluation's mean (read
    back from the first run's evals.csv, to the last bit) is solved there. 100 steps, one update: cheap."""
    base = [*PENDULUM, "agent.start_steps=99", "train.total_steps=100", "train.eval_every=100"]
    train.run(compose_cfg([*base, "env.solve_threshold=null"]), tmp_path / "first")
    with open(tmp_path / "first" / "evals.csv") as f:  # the csv module: the float as written, to the last bit
        mean = float(next(csv.DictReader(f))["eval_mean"])
    status, _ = train.run(compose_cfg([*base, f"env.solve_threshold={mean!r}"]), tmp_path / "exact")
    assert status["solved_eval_step"] == 100


def test_a_launch_opens_its_mirrors_on_the_run_records_where_it_started_and_a_resume_says_so(tmp_path,
                                                                                               monkeypatch, capsys):
    """Two launches of one run: 200 steps, the buffer kept, then extended to 400. The mirrors (spied on: their own
    tests are test_tensorboard and test_wandb) are opened each launch: TensorBoard with no purge step on the fresh
    start and the resumed step (200) on the resume, under the run's label; W&B with the run's config.yaml as it is
    then (the extension's 400 steps), its study, name and seed. provenance.json records each launch's first step and
    torch threads, and once it ends its CPU seconds and end time; the first status each launch writes says
    running; the resume's progress line names the checkpoint it resumed from, its step and episode."""
    import json

    import yaml

    from td3lab.rundir import RunDir

    mirrors, states = [], []
    monkeypatch.setattr(RunDir, "open_tensorboard", lambda self, purge, label: mirrors.append(("tb", purge, label)))
    monkeypatch.setattr(RunDir, "open_wandb", lambda self, config, study, name, seed: mirrors.append(
        ("wandb", config, study, name, seed)))
    real_write = RunDir.write_status
    firsts = []  # the first status of each launch, whole

    def write_status(self, status):
        if states and states[-1] == "launch":
            firsts.append(status)
        states.append(status["state"])
        return real_write(self, status)

    monkeypatch.setattr(RunDir, "write_status", write_status)
    base = [*PENDULUM, "agent.start_steps=150", "train.keep_buffer=true", "train.tensorboard=true",
            "train.wandb=true", "study=launches", "seed=3"]
    run_dir = tmp_path / "run"
    configs = []
    cpu, walls = [], []  # this process's CPU seconds over each launch (a bound on what it records); wall_s at its end
    for steps in (200, 400):
        cfg = compose_cfg([*base, f"train.total_steps={steps}"])
        states.append("launch")
        before = time.process_time()
        ended, _ = train.run(cfg, run_dir)
        cpu.append(time.process_time() - before)
        configs.append(yaml.safe_load((run_dir / "config.yaml").read_text()))
        walls.append(ended["wall_s"])
    label = f"{cfg.name} seed 3 (Pendulum-v1); config: {run_dir / 'config.yaml'}"
    assert configs[0]["train"]["total_steps"] == 200 and configs[1]["train"]["total_steps"] == 400
    assert mirrors == [("tb", None, label), ("wandb", configs[0], "launches", cfg.name, 3),
                       ("tb", 200, label), ("wandb", configs[1], "launches", cfg.name, 3)]
    launches = json.loads((run_dir / "provenance.json").read_text())["launches"]
    assert [(x["from_step"], x["threads"]) for x in launches] == [(0, cfg.threads), (200, cfg.threads)]
    for launch, spent in zip(launches, cpu, strict=True):  # each ended: its CPU seconds (to the ms) and end time
        assert 0 < launch["cpu_s"] <= spent and round(launch["cpu_s"], 3) == launch["cpu_s"]
        assert launch["launched_at"] < launch["ended_at"] and launch["ended_at"].endswith("+00:00")  # UTC
    assert [states[i + 1] for i, s in enumerate(states) if s == "launch"] == ["running", "running"]
    # Before its first episode a fresh launch has no average and no speed yet; the status names the run.
    assert (firsts[0]["global_step"], firsts[0]["moving_average"], firsts[0]["steps_per_s"]) == (0, None, None)
    final = json.loads((run_dir / "status.json").read_text())
    # The resumed launch's speed is its own 200 steps over its own seconds (wall_s goes on from the first's, from
    # its final checkpoint, a little before its final status: hence the loose bound; 600 steps would be 3 times).
    assert final["steps_per_s"] == pytest.approx(200 / (walls[1] - walls[0]), rel=0.5)
    assert all(round(wall, 3) == wall for wall in walls)  # to the millisecond
    # started_at is this launch's start, after the first launch ended; updated_at is when the status was written.
    assert launches[0]["ended_at"] < final["started_at"] < final["updated_at"]
    assert final["started_at"].endswith("+00:00") and final["updated_at"].endswith("+00:00")
    assert (final["study"], final["name"], final["seed"], final["env_id"]) == ("launches", cfg.name, 3, "Pendulum-v1")
    err = capsys.readouterr().err
    assert f"[{cfg.name} seed 3] resumed from {run_dir / 'checkpoints' / 'latest.pt'} at step 200, episode 1" in err
    assert f"[{cfg.name} seed 3] None" not in err  # a launch with nothing to say prints no note


def test_each_training_episode_starts_from_its_own_reset_seed(tmp_path, monkeypatch):
    """Training episode k (from 0) resets with train_reset_seed(seed, k), a pure function of the run's seed: three
    200-step Pendulum episodes of seed 5 reset with its seeds 0, 1, 2; then the final evaluation's two episodes
    with the evaluation seeds, the same at every evaluation (none within the 600 steps)."""
    from td3lab.envs import EpisodeEnv, eval_reset_seed, train_reset_seed

    seeds, real_reset = [], EpisodeEnv.reset

    def reset(self, seed):
        seeds.append(seed)
        return real_reset(self, seed)

    monkeypatch.setattr(EpisodeEnv, "reset", reset)
    train.run(compose_cfg([*PENDULUM, "seed=5", "agent.start_steps=599", "train.total_steps=600",
                           "train.eval_every=1000"]), tmp_path)
    assert seeds == [train_reset_seed(5, k) for k in range(3)] + [eval_reset_seed(5, k) for k in range(2)]


def test_solving_in_training_is_the_first_full_window_at_the_threshold(tmp_path, capsys):
    """Three 200-step episodes (warm-up only: cheap), a 2-episode solve window, the episode budget 3. A first run
    without a threshold gives the returns r1, r2, r3 (episodes.csv, to the last bit; here r1 > r2, so episode 1
    alone would pass the threshold below). With the threshold exactly mean(r1, r2): solved at episode 2, the first
    full window, >= (episode 3's window is higher still), and the actor kept (and a periodic snapshot where one is
    asked for). Each episode row records its wall
    time, rising; a progress line each episode counts them against the budget, names the window and says the last
    evaluation and the speed."""
    base = [*PENDULUM, "agent.start_steps=599", "train.total_steps=100000", "train.total_episodes=3",
            "env.solve_window=2", "train.eval_every=400", "train.progress_every_s=1e-9"]
    started = time.monotonic()
    status, _ = train.run(compose_cfg([*base, "env.solve_threshold=null"]), tmp_path / "free")
    took = time.monotonic() - started
    assert status["solved_train_episode"] is None
    lines = [line for line in capsys.readouterr().err.splitlines() if "] step " in line]
    with open(tmp_path / "free" / "episodes.csv") as f:
        rows = list(csv.DictReader(f))
    r1, r2, r3 = (float(r["return"]) for r in rows)
    with open(tmp_path / "free" / "evals.csv") as f:
        at_400 = float(next(csv.DictReader(f))["eval_mean"])
    # A progress line each episode: its step, the episodes against the budget, the return, the window's average
    # (how many episodes it has while short of it), the last evaluation (none before step 400), the speed.
    name = status["name"]
    assert [line.split(" steps/s")[0].rsplit(" | ", 1)[0] for line in lines] == [
        f"[{name} seed 0] step 200/100000 | ep 1/3 | return {r1:.1f} | avg2 {r1:.1f} (1 ep) | eval -",
        f"[{name} seed 0] step 400/100000 | ep 2/3 | return {r2:.1f} | avg2 {(r1 + r2) / 2:.1f} | eval {at_400:.1f}",
        f"[{name} seed 0] step 600/100000 | ep 3/3 | return {r3:.1f} | avg2 {(r2 + r3) / 2:.1f} | eval {at_400:.1f}"]
    # The speed: the launch's steps over its seconds, so at least 200 steps over the whole run's time.
    speeds = [int(line.split(" | ")[-2].removesuffix(" steps/s")) for line in lines]
    assert all(speed >= 200 * k / took - 1 for k, speed in enumerate(speeds, 1)), (speeds, took)
    assert status["last_return"] == r3
    walls = [float(r["wall_s"]) for r in rows]
    assert r1 > r2 and (r2 + r3) / 2 > (r1 + r2) / 2 and walls == sorted(walls) and 0 < walls[0] < walls[-1] < took
    threshold = float(np.mean([r1, r2]))
    at = tmp_path / "at"  # and a periodic snapshot past episode 2, every episode: episode 3's alone
    status, _ = train.run(compose_cfg([*base, f"env.solve_threshold={threshold!r}", "train.snapshot_after_episode=2",
                                       "train.snapshot_every_episodes=1"]), at)
    assert (status["solved_train_episode"], status["solve_threshold"]) == (2, threshold)
    assert [p.name for p in (at / "checkpoints").glob("actor_ep*.pt")] == ["actor_ep3.pt"]
    for name in ("actor_ep3.pt", "actor_solved_train.pt"):
        snap = torch.load(at / "checkpoints" / name, weights_only=False)
        assert set(snap["actor"]) >= {"net.0.weight", "net.0.bias", "center", "scale"}, name


def test_checkpoints_fall_at_the_first_episode_end_past_each_multiple_and_running_between(tmp_path, monkeypatch):
    """checkpoint_every=300 over five 200-step episodes (warm-up only: cheap): the episode ends at steps 400 (past
    300), 600 (at 600) and 1000 (past 900, and the run's end) checkpoint; 200 and 800 do not, and there the status
    says running (its 10-second throttle set to 0 here)."""
    from td3lab import loop
    from td3lab.rundir import RunDir

    saved, states = [], []
    real_save, real_status = RunDir.save_checkpoint, RunDir.write_status
    monkeypatch.setattr(RunDir, "save_checkpoint", lambda self, state, path=None: (
        saved.append(state["loop"]["global_step"]), real_save(self, state, path))[1])
    monkeypatch.setattr(RunDir, "write_status", lambda self, status: (
        states.append((status["global_step"], status["state"])), real_status(self, status))[1])
    monkeypatch.setattr(loop, "STATUS_EVERY_S", 0.0)
    train.run(compose_cfg([*PENDULUM, "agent.start_steps=999", "train.total_steps=1000", "train.checkpoint_every=300",
                           "train.eval_every=100000"]), tmp_path)
    assert sorted(set(saved)) == [400, 600, 1000]
    assert (200, "running") in states and (800, "running") in states
    # With its 10-second throttle, a run of a second writes no status between its checkpoints.
    monkeypatch.setattr(loop, "STATUS_EVERY_S", 10.0)
    states.clear()
    train.run(compose_cfg([*PENDULUM, "agent.start_steps=999", "train.total_steps=1000", "train.checkpoint_every=300",
                           "train.eval_every=100000"]), tmp_path / "throttled")
    assert [step for step, _ in states if step in (200, 800)] == []


def test_the_same_seed_trains_the_same_run_and_another_seed_another(tmp_path):
    """Two 300-step runs of seed 4 (200 uniform warm-up steps, the first episode, then the policy and its noise and
    100 updates) write the same returns, evaluations and losses, row for row; seed 5 writes other returns. Cheap."""
    def returns(seed: int, name: str) -> tuple[list, dict]:
        train.run(compose_cfg([*PENDULUM, f"seed={seed}", "agent.start_steps=200", "train.total_steps=300",
                               "train.eval_every=300", "train.log_losses_every=50"]), tmp_path / name)
        logs = logs_of(tmp_path / name)
        return [row["return"] for row in logs["episodes"]], logs

    (first, logs), (again, logs_again), (other, _) = returns(4, "a"), returns(4, "b"), returns(5, "c")
    timeless = {name: [{k: v for k, v in row.items() if k != "wall_s"} for row in rows] for name, rows in logs.items()}
    assert timeless == {name: [{k: v for k, v in row.items() if k != "wall_s"} for row in rows]
                        for name, rows in logs_again.items()}
    assert first == again and first != other and len(logs["losses"]) > 0


def test_each_episode_row_sums_the_rewards_its_transitions_stored(tmp_path):
    """episodes.csv against the replay buffer (kept, train.keep_buffer=true): each Pendulum episode is 200 steps, its
    return the sum of its 200 stored rewards (float32 in the buffer), never terminated; stored with
    train.truncation_as_terminal=true, only the time-limit cut at each episode's last step is a terminal row, and
    without it none is."""
    status, _ = train.run(compose_cfg([*PENDULUM, "agent.start_steps=150", "train.total_steps=400",
                                       "train.keep_buffer=true", "train.truncation_as_terminal=true"]), tmp_path)
    episodes = pd.read_csv(tmp_path / "episodes.csv")
    data = torch.load(tmp_path / "checkpoints" / "latest.pt", weights_only=False)["buffer"]["data"].double()
    reward, not_done = data[:, 4], data[:, -1]  # obs 3, action 1, reward, next obs 3, not done
    assert episodes["length"].tolist() == [200, 200] and episodes["terminated"].tolist() == [0, 0]
    assert episodes["return"].tolist() == pytest.approx([reward[:200].sum().item(), reward[200:].sum().item()],
                                                        rel=1e-6)
    assert torch.nonzero(not_done == 0).flatten().tolist() == [199, 399]
    train.run(compose_cfg([*PENDULUM, "agent.start_steps=150", "train.total_steps=400", "train.keep_buffer=true"]),
              tmp_path / "cut")  # the default: a time-limit cut bootstraps, so no row is terminal
    cut = torch.load(tmp_path / "cut" / "checkpoints" / "latest.pt", weights_only=False)["buffer"]["data"]
    assert cut[:, -1].min() == 1.0


def test_an_episode_that_terminates_is_stored_and_logged_as_terminated(tmp_path):
    """BipedalWalker under random actions (start_steps) falls within its first 300 steps: the episode's row says
    terminated, its last stored transition is terminal and the others are not."""
    train.run(compose_cfg([*TINY, "agent.start_steps=290", "train.total_steps=300", "train.keep_buffer=true",
                           "train.eval_episodes=1"]), tmp_path)
    episodes = pd.read_csv(tmp_path / "episodes.csv")
    first = episodes.iloc[0]
    assert first["terminated"] == 1 and first["length"] < 300
    not_done = torch.load(tmp_path / "checkpoints" / "latest.pt", weights_only=False)["buffer"]["data"][:, -1]
    ends = episodes["global_step"][episodes["terminated"] == 1].tolist()
    assert torch.nonzero(not_done == 0).flatten().tolist() == [step - 1 for step in ends]


def _crash_at_update(cfg, run_dir, monkeypatch, updates: int) -> None:
    """train.run until the agent's ``updates``-th update, which a simulated crash stops; the update restored after."""
    real_update = FastTD3.update

    def crash(self, batch, policy_due):
        if self.updates == updates:
            raise RuntimeError("simulated crash")
        return real_update(self, batch, policy_due)

    monkeypatch.setattr(FastTD3, "update", crash)
    with pytest.raises(RuntimeError, match="simulated crash"):
        train.run(cfg, run_dir)
    monkeypatch.setattr(FastTD3, "update", real_update)


def test_a_buffer_that_wraps_around_resumes_exactly(tmp_path, monkeypatch):
    """A 500-row buffer over 2,000 steps wraps three times; a crash after the wrap, then a resume."""
    overrides = [*PENDULUM, "agent.buffer_size=500", "train.total_steps=2000", "train.checkpoint_every=600"]
    train.run(compose_cfg(overrides), tmp_path / "ref")
    _crash_at_update(compose_cfg(overrides), tmp_path / "crashed", monkeypatch, 1300)  # step 1500
    ckpt = torch.load(tmp_path / "crashed" / "checkpoints" / "latest.pt", weights_only=False)
    assert ckpt["loop"]["global_step"] == 1200 and ckpt["buffer"]["size"] == 500 and ckpt["buffer"]["ptr"] == 200
    train.run(compose_cfg(overrides), tmp_path / "crashed")
    assert logs_of(tmp_path / "crashed") == logs_of(tmp_path / "ref")


def test_phase_times_count_the_steps_of_the_launch_that_wrote_them(tmp_path, monkeypatch):
    """train.time_phases: phase_times.json times this launch's steps. A run stopped after its checkpoint at step 200
    (Pendulum's first episode end) resumes there, so its second launch times steps 200-600: 400 of them, past an
    episode's end and the next reset (step 400)."""
    import json

    cfg = compose_cfg([*PENDULUM, "train.total_steps=600", "train.checkpoint_every=200", "train.time_phases=true",
                       "train.eval_every=300"])
    _crash_at_update(cfg, tmp_path, monkeypatch, 100)  # updates start at step 200 (start_steps): step 300
    train.run(cfg, tmp_path)
    phases = json.loads((tmp_path / "phase_times.json").read_text())
    assert phases["steps"] == 400
    assert sorted(phases["seconds"]) == ["acting", "batch sampling", "buffer add", "checkpoint", "env step",
                                         "episode end and reset", "evaluation", "loss logging", "update: critic only",
                                         "update: critic, actor, targets"]  # each phase the loop laps, by its name
    # Policy delay 1: every update moves the actor, so no update is timed as the critic's alone.
    one = compose_cfg([*PENDULUM, "ablation=policy_delay_1", "train.total_steps=400", "train.time_phases=true"])
    train.run(one, tmp_path / "d1")
    seconds = json.loads((tmp_path / "d1" / "phase_times.json").read_text())["seconds"]
    assert "update: critic, actor, targets" in seconds and "update: critic only" not in seconds


def test_each_evaluation_is_a_row_of_its_step_episode_and_wall_time_and_the_best_is_kept(tmp_path):
    """train.eval_every=100 over 400 steps of Pendulum (200-step episodes): evaluation rows at steps 100-400, each
    with the episodes completed before it (the step's evaluation runs before its episode's end is counted: 0, 0, 1,
    1), their wall times rising; status.json's best_eval is the highest of the means, its last_eval the last."""
    import json

    status, _ = train.run(compose_cfg([*PENDULUM, "agent.start_steps=150", "train.total_steps=400",
                                       "train.eval_every=100"]), tmp_path)
    evals = pd.read_csv(tmp_path / "evals.csv")
    assert evals["global_step"].tolist() == [100, 200, 300, 400] and evals["episode"].tolist() == [0, 0, 1, 1]
    assert 0 < evals["wall_s"].iloc[0] and evals["wall_s"].is_monotonic_increasing
    written = json.loads((tmp_path / "status.json").read_text())
    assert written["best_eval"] == status["best_eval"] == evals["eval_mean"].max()
    assert written["last_eval"] == evals["eval_mean"].iloc[-1]


def test_a_run_stopped_after_its_checkpoint_resumes_to_the_logs_of_a_run_never_stopped(tmp_path, monkeypatch):
    """The cheapest resume there is: 400 steps, a checkpoint at step 200 (the first episode's end), a crash at step
    250; the relaunch resumes from the checkpoint (its networks, buffer, RNGs, counters and the CSVs' lengths) and
    every CSV row equals those of a run never stopped (wall times aside)."""
    overrides = [*PENDULUM, "agent.start_steps=150", "train.total_steps=400", "train.checkpoint_every=200",
                 "train.eval_every=100"]
    train.run(compose_cfg(overrides), tmp_path / "straight")
    _crash_at_update(compose_cfg(overrides), tmp_path / "stopped", monkeypatch, 100)  # from step 150: step 250
    status, _ = train.run(compose_cfg(overrides), tmp_path / "stopped")
    assert (status["state"], status["global_step"]) == ("completed", 400)
    assert logs_of(tmp_path / "stopped") == logs_of(tmp_path / "straight")


STRUCTURE = {  # critics, policy delay, smoothing, exploration std (x half-range 1), tau
    "baseline": (2, 2, True, 0.1, 0.005),
    "no_target_noise": (2, 2, False, 0.1, 0.005),
    "no_exploration_noise": (2, 2, True, 0.0, 0.005),
    "small_tau": (2, 2, True, 0.1, 0.0005),
    "policy_delay_1": (2, 1, True, 0.1, 0.005),
    "policy_delay_3": (2, 3, True, 0.1, 0.005),
    "single_critic": (1, 2, True, 0.1, 0.005),
    "ddpg_like": (1, 1, False, 0.1, 0.005),
}


@pytest.mark.parametrize("ablation", ABLATIONS)
def test_each_ablation_builds_the_agent_it_names(tmp_path, ablation):
    cfg = compose_cfg([f"ablation={ablation}", "agent.hidden_sizes=[8]"])
    trainer = make_trainer(cfg, tmp_path)
    critics, delay, smoothing, expl, tau = STRUCTURE[ablation]
    agent = trainer.agent
    assert agent.critic.n == critics and agent.critic_target.n == critics
    assert trainer.schedule.policy_delay == delay and agent.smoothing == smoothing and agent.tau == tau
    assert np.allclose(trainer.expl_std, expl)  # BipedalWalker: half-range 1
    if smoothing:
        assert torch.allclose(agent.target_noise_std, torch.full((4,), 0.2))
        assert torch.allclose(agent.target_noise_clip, torch.full((4,), 0.5))
    assert isinstance(agent, FastTD3)


@pytest.mark.parametrize("delay", [1, 2, 3])
def test_per_step_the_run_moves_the_actor_on_its_every_dth_update_past_the_warm_up(tmp_path, delay):
    """td3lab's loop, through the Trainer: start_steps=200 of a 260-step run, so one update after each of steps
    201-260 (60 updates, each alone in its round), and the actor and targets move on the run's d-th, 2d-th, ...
    update: d=1 at every step; d=2 at steps 202, 204, ..., 260 (30 times); d=3 at 203, 206, ..., 260 (20)."""
    cfg = compose_cfg([*PENDULUM, f"agent.policy_delay={delay}", "train.total_steps=260"])
    trainer = make_trainer(cfg, tmp_path)
    calls = spy_updates(trainer)
    trainer.train()
    trainer.rd.close()
    assert [(step, i) for step, i, _ in calls] == [(step, 0) for step in range(201, 261)]
    moved = [step for step, _, actor_moved in calls if actor_moved]
    assert moved == list(range(200 + delay, 261, delay)) and len(moved) == {1: 60, 2: 30, 3: 20}[delay]
