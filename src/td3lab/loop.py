"""The training loop: the only place that knows the order of things in a run.

Per env step: act, step, store, and the updates the schedule (schedule.py) asks for now: one after each step, or
an episode's updates in one block at its end. Then the evaluations, the loss rows, the episode's end with its
checkpoints and snapshots. The loop owns the RNGs and the counters (``LoopState``); the run dir (rundir.py) is
where everything it learns is written. The launch's checks and the lock are train.py's.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, fields
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import torch
import yaml

from td3lab import schema
from td3lab.budget import budget_reached
from td3lab.buffer import ReplayBuffer
from td3lab.clock import clock_for
from td3lab.config import Config, ConfigError
from td3lab.envs import action_bounds, dims, train_reset_seed
from td3lab.evaluation import Evaluator
from td3lab.losses import LossWindow
from td3lab.progress import Progress
from td3lab.provenance import provenance
from td3lab.rundir import NoLoadableCheckpoint, RunDir, io_error_message
from td3lab.schedule import schedule_for
from td3lab.signals import Stopped, StopSignals
from td3lab.td3 import TD3
from td3lab.td3_fast import FastTD3

CHECKPOINT_VERSION = 1
STATUS_EVERY_S = 10.0
# agent.impl: the update that trains. Both give the same numbers (to float rounding; tests/test_td3_reference.py).
AGENTS = {"fast": FastTD3, "autograd": TD3}


@dataclass
class LoopState:
    """The loop's counters and bookkeeping: the checkpoint saves and restores these fields, nobody lists them again."""

    next_checkpoint: int
    recent_returns: deque[float]
    global_step: int = 0
    episode: int = 0
    best_eval: float | None = None
    last_eval: float | None = None
    last_eval_step: int = 0
    solved_train_episode: int | None = None
    solved_eval_step: int | None = None
    wall_offset: float = 0.0  # wall seconds of earlier launches (saved as the checkpoint's wall_s)

    def checkpoint(self) -> dict:
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "wall_offset"}
        out["recent_returns"] = list(self.recent_returns)
        return out

    def restore(self, loop: dict) -> None:
        for f in fields(self):
            if f.name == "recent_returns":
                self.recent_returns.clear()
                self.recent_returns.extend(loop["recent_returns"])
            elif f.name == "wall_offset":
                self.wall_offset = loop["wall_s"]
            else:
                setattr(self, f.name, loop[f.name])


class Trainer:
    """One run's loop over its env, agent, buffer and run dir: ``train()`` opens the run (fresh or from its last
    checkpoint), steps it to its budget, and returns its final status."""

    def __init__(self, cfg: Config, rd: RunDir, env, eval_env, device: torch.device) -> None:
        self.cfg, self.rd, self.env, self.eval_env, self.device = cfg, rd, env, eval_env, device
        a = cfg.agent
        torch.manual_seed(cfg.seed)
        self.rng = np.random.default_rng([cfg.seed, 0])  # random warm-up actions and exploration noise
        self.bounds = action_bounds(env)
        self.expl_std = self.bounds.scale * a.exploration_noise
        obs_dim, act_dim = dims(env)
        self.agent = AGENTS[a.impl](obs_dim, act_dim, self.bounds.low, self.bounds.high, a, device)
        # The capacity is the configured one, whatever total_steps is, so a run can be extended; memory is
        # only touched as rows are written.
        self.buffer = ReplayBuffer(obs_dim, act_dim, a.buffer_size, device)
        self.schedule = schedule_for(cfg)
        self.evaluator = Evaluator(eval_env, cfg.train.eval_episodes, cfg.seed, a.gamma)

        self.loop = LoopState(next_checkpoint=cfg.train.checkpoint_every,
                              recent_returns=deque(maxlen=cfg.env.solve_window))
        self.losses = LossWindow(device)
        self._last_status = 0.0
        self._start_session()

    def _start_session(self) -> None:
        """This launch's clock: wall time, CPU time and steps per second count from here (a resume starts anew)."""
        self.t0 = time.monotonic()
        self.cpu0 = time.process_time()  # user + system seconds of this process, every thread
        self.launch: int | None = None  # this launch's record in provenance.json, once written
        self.started_at = datetime.now(UTC).isoformat()
        self.session_step0 = self.loop.global_step

    # -- checkpoints -------------------------------------------------------------------
    def state_dict(self, with_buffer: bool) -> dict:
        return {
            "version": CHECKPOINT_VERSION,
            "agent": self.agent.state_dict(),
            "buffer": self.buffer.state_dict() if with_buffer else None,
            "rng": {
                "torch": torch.get_rng_state(),
                "cuda": torch.cuda.get_rng_state_all() if self.device.type == "cuda" else None,
                "numpy": self.rng.bit_generator.state,
            },
            "loop": {
                **self.loop.checkpoint(),
                "wall_s": self.wall_s(),
                **self.losses.state_dict(),
            },
            "csv_offsets": self.rd.sync_logs(),
        }

    @staticmethod
    def check_checkpoint(state: dict) -> None:
        """A checkpoint this version can resume from (its buffer may be absent: a completed run's)."""
        if not isinstance(state, dict) or state.get("version") != CHECKPOINT_VERSION:
            raise ValueError(f"not a td3lab checkpoint of version {CHECKPOINT_VERSION}")
        missing = {"agent", "buffer", "rng", "loop", "csv_offsets"} - set(state)
        if missing:
            raise ValueError(f"checkpoint lacks {sorted(missing)}")

    def load_state_dict(self, state: dict) -> None:
        self.check_checkpoint(state)
        finished = budget_reached(state["loop"]["global_step"], state["loop"]["episode"], self.cfg.train)
        if state.get("buffer") is None and not finished:
            raise ConfigError("train.total_steps", self.cfg.train.total_steps,
                              f"at most {state['loop']['global_step']}: the run in {self.rd.path} completed "
                              "without its replay buffer (only a run started with train.keep_buffer=true can be "
                              "extended)")
        self.agent.load_state_dict(state["agent"])
        if state.get("buffer") is not None:  # absent only in a final checkpoint: nothing is left to train
            self.buffer.load_state_dict(state["buffer"])
        torch.set_rng_state(state["rng"]["torch"])
        if state["rng"]["cuda"] is not None:
            torch.cuda.set_rng_state_all(state["rng"]["cuda"])
        self.rng.bit_generator.state = state["rng"]["numpy"]
        loop = state["loop"]
        self.loop.restore(loop)
        self.losses.load_state_dict(loop)

    def checkpoint(self) -> None:
        self.rd.save_checkpoint(self.state_dict(with_buffer=True))
        self.write_status(schema.RUNNING, force=True)

    # -- the loop ------------------------------------------------------------------------
    def train(self, extended_yaml: str | None = None) -> dict:
        """Run (or resume) to the budget (total_steps, or total_episodes if it comes first); ``extended_yaml``: the
        new config of a run being extended."""
        progress = self.open(extended_yaml)
        clock = clock_for(self.cfg.train.time_phases)
        try:
            with StopSignals() as stop:
                self.run_episodes(stop, progress, clock)
                self.write_phase_times(clock)
                return self.finish(progress)
        except Stopped:
            raise
        except KeyboardInterrupt:
            self._try_status(schema.INTERRUPTED, "interrupted (resume by running the same command)")
            raise
        except OSError as e:
            self._try_status(schema.FAILED, io_error_message(e, self.rd.path))
            raise
        except Exception as e:
            self._try_status(schema.FAILED, f"{type(e).__name__}: {e}")
            raise
        finally:
            progress.close()
            self.evaluator.close()
            self.end_launch()

    def run_episodes(self, stop: StopSignals, progress: Progress, clock) -> None:
        """Act, step, store and update until the budget, episode after episode; a stop signal ends the run at an
        episode's end, checkpointed."""
        s, t = self.loop, self.cfg.train
        obs, ep_return, ep_length = self.reset(), 0.0, 0
        clock.lap("episode end and reset")
        while not budget_reached(s.global_step, s.episode, t):
            action = self.explore(obs)
            clock.lap("acting")
            next_obs, reward, terminated, truncated, _ = self.env.step(action)
            clock.lap("env step")
            self.store(obs, action, float(reward), next_obs, terminated, truncated)
            obs, ep_return, ep_length = next_obs, ep_return + float(reward), ep_length + 1
            clock.lap("buffer add")
            self.update(self.schedule.updates_now(s.global_step, ep_length, terminated or truncated), clock)
            if s.global_step % t.eval_every == 0:
                self.evaluate()
                clock.lap("evaluation")
            if terminated or truncated:
                self.end_episode(ep_return, ep_length, bool(terminated), progress, clock)
                if stop.signum is not None:  # at an episode's end: resuming from here is exact
                    self.checkpoint()
                    stopped = stop.stopped(s.global_step)
                    self.write_status(schema.INTERRUPTED, force=True, error=str(stopped))
                    raise stopped
                if budget_reached(s.global_step, s.episode, t):
                    break  # the episode budget: no reset for an episode that is not trained
                obs, ep_return, ep_length = self.reset(), 0.0, 0
                clock.lap("episode end and reset")

    def open(self, extended_yaml: str | None) -> Progress:
        """The run's state from its last checkpoint (or a fresh start), its logs and mirrors opened, this launch
        recorded; returns the progress line."""
        cfg, t = self.cfg, self.cfg.train
        self.rd.remove_stale_temp_files()
        try:
            state, note = self.rd.load_resumable(self.check_checkpoint)
        except NoLoadableCheckpoint as e:
            self._fail_keeping_status(str(e))
            raise
        if state is not None:
            self.load_state_dict(state)  # checks everything first: nothing is written if it cannot resume
            self.rd.open_logs(state["csv_offsets"])
            if extended_yaml is not None:
                self.rd.update_config(extended_yaml)
        else:
            self.rd.clear_snapshots()
            self.rd.clear_tensorboard()
            self.rd.clear_wandb()
            self.rd.open_logs(None)
        if t.tensorboard:
            self.rd.open_tensorboard(self.loop.global_step if state is not None else None,
                                     f"{cfg.name} seed {cfg.seed} ({cfg.env.id}); config: {self.rd.config_path}")
        if t.wandb:
            self.rd.open_wandb(yaml.safe_load(self.rd.config_path.read_text()), cfg.study, cfg.name, cfg.seed)
        self._start_session()
        self.launch = self.rd.record_launch({**provenance(), "from_step": self.loop.global_step,
                                             "threads": torch.get_num_threads()})
        self.write_status(schema.RUNNING, force=True)
        progress = Progress(t.total_steps, self.loop.global_step, f"{cfg.name} seed {cfg.seed}", t.progress_every_s,
                            window=cfg.env.solve_window, total_episodes=t.total_episodes)
        if note is not None:
            progress.note(note)
        if state is not None:
            progress.note(f"resumed from {self.rd.latest_path if note is None else self.rd.previous_path} "
                          f"at step {self.loop.global_step}, episode {self.loop.episode}")
        return progress

    def reset(self) -> np.ndarray:
        """The next training episode's first observation, from the run's reset seed for that episode."""
        obs, _ = self.env.reset(seed=train_reset_seed(self.cfg.seed, self.loop.episode))
        return obs

    def explore(self, obs: np.ndarray) -> np.ndarray:
        """The warm-up acts uniformly at random (train.warmup=uniform) or with the untrained policy; after it, the
        policy plus Gaussian exploration noise."""
        low, high = self.bounds.low, self.bounds.high
        if self.loop.global_step < self.cfg.agent.start_steps and self.cfg.train.warmup == "uniform":
            return self.rng.uniform(low, high).astype(np.float32)
        noise = self.rng.normal(0.0, self.expl_std)
        return np.clip(self.agent.act(obs) + noise, low, high).astype(np.float32)

    def store(self, obs, action, reward: float, next_obs, terminated: bool, truncated: bool) -> None:
        """One transition into the buffer, one step on the counter. Only termination stops the target: a
        time-limit cut bootstraps, unless it is stored as terminal the way gym < 0.26's `done` was
        (train.truncation_as_terminal)."""
        done = terminated or (truncated and self.cfg.train.truncation_as_terminal)
        self.buffer.add(obs, action, reward, next_obs, done)
        self.loop.global_step += 1

    def update(self, n: int, clock) -> None:
        """``n`` TD3 updates in a row, each told by the schedule whether it moves the policy; a round's batches
        are drawn in one call (a round adds no rows between its batches)."""
        if n <= 0:
            return
        for i, batch in enumerate(self.buffer.sample_block(n, self.cfg.agent.batch_size)):
            clock.lap("batch sampling")
            out = self.agent.update(batch, self.schedule.policy_due(self.agent.updates + 1, i))
            clock.lap("update: critic, actor, targets" if "actor_loss" in out else "update: critic only")
            self.record_losses(out)
            clock.lap("loss logging")

    def end_episode(self, ep_return: float, ep_length: int, terminated: bool, progress: Progress, clock) -> None:
        """The episode's row, the solved and periodic snapshots, and a checkpoint where one is due."""
        cfg, t, s = self.cfg, self.cfg.train, self.loop
        s.episode += 1
        s.recent_returns.append(ep_return)
        self.rd.log("episodes", {"episode": s.episode, "global_step": s.global_step, "return": ep_return,
                                 "length": ep_length, "terminated": int(terminated), "wall_s": self.wall_s()})
        threshold = cfg.env.solve_threshold
        if (threshold is not None and s.solved_train_episode is None
                and len(s.recent_returns) == s.recent_returns.maxlen and self.moving_average() >= threshold):
            s.solved_train_episode = s.episode
            self.rd.save_snapshot("solved_train", self.agent.actor.state_dict())
        if s.episode > t.snapshot_after_episode and s.episode % t.snapshot_every_episodes == 0:
            self.rd.save_snapshot(f"ep{s.episode}", self.agent.actor.state_dict())
        clock.lap("episode end and reset")
        # Checkpoints are taken at episode boundaries: no env state is needed to continue exactly.
        if s.global_step >= s.next_checkpoint:
            s.next_checkpoint = (s.global_step // t.checkpoint_every + 1) * t.checkpoint_every
            self.checkpoint()
            clock.lap("checkpoint")
        else:
            self.write_status(schema.RUNNING)
        progress.update(s.global_step, s.episode, ep_return, self.moving_average(), s.last_eval, self.steps_per_s(),
                        len(s.recent_returns))
        self.rd.log_speed(s.global_step, self.steps_per_s())
        clock.lap("episode end and reset")

    def write_phase_times(self, clock) -> None:
        if self.cfg.train.time_phases:
            phases = clock.summary(self.loop.global_step - self.session_step0)
            self.rd.write_json(Path(schema.PHASE_TIMES).stem, {**phases, **self.rd.mirror_seconds})

    def finish(self, progress: Progress) -> dict:
        """The last evaluation (unless the last step had one), the final checkpoint and the completed status."""
        s = self.loop
        if s.last_eval_step != s.global_step:
            self.evaluate()
        # The final state keeps the networks; the replay buffer only where the run may be extended.
        self.rd.save_checkpoint(self.state_dict(with_buffer=self.cfg.train.keep_buffer))
        self.rd.drop_previous_checkpoint()
        progress.update(s.global_step, s.episode, None, self.moving_average(), s.last_eval, self.steps_per_s(),
                        len(s.recent_returns))
        return self.write_status(schema.COMPLETED, force=True)

    def end_launch(self) -> None:
        """This launch's CPU seconds and end time into its provenance record, however it ended (completed, stopped by
        a signal, failed): beside the wall time, which also counts the time a run sat stopped or shared its cores.
        A SIGKILL leaves the record without them; so does a disk that no longer takes the write."""
        if self.launch is None:
            return
        try:
            self.rd.end_launch(self.launch, {"cpu_s": round(time.process_time() - self.cpu0, 3),
                                             "ended_at": datetime.now(UTC).isoformat()})
        except OSError:
            pass
        self.launch = None

    def _fail_keeping_status(self, error: str) -> None:
        """status.json says failed with ``error``; the counters stay those of the last status written."""
        try:
            self.rd.write_status({**(self.rd.read_status() or {}), "state": schema.FAILED, "error": error,
                                  "updated_at": datetime.now(UTC).isoformat()})
        except OSError:
            pass

    def _try_status(self, state: str, error: str) -> None:
        """The final status where the disk still takes it (after ENOSPC it may not: the old one stays)."""
        try:
            self.write_status(state, force=True, error=error)
        except OSError:
            pass

    def evaluate(self) -> None:
        """The evaluation episodes (evaluation.py), their row, the best score, and the snapshot where it solves."""
        s, threshold = self.loop, self.cfg.env.solve_threshold
        result = self.evaluator(self.agent)
        self.rd.log("evals", {"global_step": s.global_step, "episode": s.episode, **result.columns(),
                              "wall_s": self.wall_s()})
        s.last_eval, s.last_eval_step = result.mean, s.global_step
        s.best_eval = result.mean if s.best_eval is None else max(s.best_eval, result.mean)
        if threshold is not None and s.solved_eval_step is None and result.mean >= threshold:
            s.solved_eval_step = s.global_step
            self.rd.save_snapshot("solved_eval", self.agent.actor.state_dict())

    # -- losses --------------------------------------------------------------------------
    def record_losses(self, out: dict[str, torch.Tensor]) -> None:
        """Sum the update's losses on the device; one host sync and one row every log_losses_every updates."""
        self.losses.add(out)
        n, every = self.agent.updates, self.cfg.train.log_losses_every
        if n % every:
            return
        means = self.losses.means()
        self.rd.log("losses", {"global_step": self.loop.global_step, "updates": n, **means})  # the row, then the check
        self.losses.check_finite(means, self.loop.global_step, n - every + 1, n)
        self.losses.reset()

    # -- status ----------------------------------------------------------------------------
    def moving_average(self) -> float | None:
        return float(np.mean(self.loop.recent_returns)) if self.loop.recent_returns else None

    def wall_s(self) -> float:
        return self.loop.wall_offset + time.monotonic() - self.t0

    def steps_per_s(self) -> float | None:
        elapsed = time.monotonic() - self.t0
        steps = self.loop.global_step - self.session_step0
        return steps / elapsed if elapsed > 0 and steps > 0 else None

    def write_status(self, state: str, force: bool = False, error: str | None = None) -> dict:
        now = time.monotonic()
        status = {
            "state": state,
            "name": self.cfg.name,
            "study": self.cfg.study,
            "seed": self.cfg.seed,
            "env_id": self.cfg.env.id,
            "global_step": self.loop.global_step,
            "total_steps": self.cfg.train.total_steps,
            "total_episodes": self.cfg.train.total_episodes,
            "episodes": self.loop.episode,
            "last_return": self.loop.recent_returns[-1] if self.loop.recent_returns else None,
            "moving_average": self.moving_average(),
            "last_eval": self.loop.last_eval,
            "best_eval": self.loop.best_eval,
            "solve_threshold": self.cfg.env.solve_threshold,
            "solved_train_episode": self.loop.solved_train_episode,
            "solved_eval_step": self.loop.solved_eval_step,
            "error": error,
            "wall_s": round(self.wall_s(), 3),
            "steps_per_s": self.steps_per_s(),
            "started_at": self.started_at,  # this launch's start (a resume starts anew)
            "updated_at": datetime.now(UTC).isoformat(),
        }
        if force or now - self._last_status >= STATUS_EVERY_S:
            self.rd.write_status(status)
            self._last_status = now
        return status

