"""The training loop: the only place that knows the order of things in a run.

It owns the RNGs, the counters and the schedule (evaluations, loss rows,
checkpoints, policy snapshots). Per env step: act, step, store, one TD3 update; or, with
train.update_every=episode, an episode's updates in one block at its end.
"""

from __future__ import annotations

import math
import signal
import time
from collections import deque
from dataclasses import dataclass, fields
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import torch
import yaml
from omegaconf import OmegaConf

from td3lab import schema
from td3lab.buffer import ReplayBuffer
from td3lab.config import Config, ConfigError, validate, with_added_keys
from td3lab.envs import EpisodeEnv, action_bounds, dims, eval_reset_seed, train_reset_seed
from td3lab.progress import Progress
from td3lab.provenance import provenance
from td3lab.rundir import NoLoadableCheckpoint, RunDir, io_error_message
from td3lab.td3 import TD3
from td3lab.td3_fast import FastTD3, check_implements

CHECKPOINT_VERSION = 1
# Keys that may change between a run and its resume: they do not change what is computed on the CPU.
RESUMABLE_KEYS = schema.RESUMABLE_KEYS
STATUS_EVERY_S = 10.0
# agent.impl: the update that trains. Both give the same numbers (to float rounding; tests/test_td3_reference.py).
AGENTS = {"fast": FastTD3, "autograd": TD3}


class TrainingDiverged(RuntimeError):
    """A loss became non-finite."""


class Stopped(Exception):
    """The run checkpointed and stopped on a signal (SIGTERM, SIGUSR1, SIGUSR2)."""

    def __init__(self, signum: int, message: str, previous_handler) -> None:
        super().__init__(message)
        self.signum, self.previous_handler = signum, previous_handler

    def hand_over(self) -> None:
        """Call the handler that was installed before td3lab's (submitit's requeue), now that the state is saved."""
        h = self.previous_handler
        if callable(h) and h not in (signal.SIG_DFL, signal.SIG_IGN, signal.default_int_handler):
            h(self.signum, None)


class StopSignals:
    """SIGTERM, SIGUSR1 and SIGUSR2 ask the loop to stop at the end of the current episode, checkpointed.

    A second signal stops at once (from the last checkpoint). The handlers that were there (Slurm's
    submitit installs its own) are kept, restored on exit, and called once the state is saved.
    """

    SIGNALS = (signal.SIGTERM, signal.SIGUSR1, signal.SIGUSR2)

    def __init__(self) -> None:
        self.signum: int | None = None
        self.previous: dict[int, object] = {}
        try:
            for sig in self.SIGNALS:
                self.previous[sig] = signal.signal(sig, self._handle)
        except ValueError:  # not the main thread: no handlers, the process stops as it would have
            self.restore()

    def _handle(self, signum: int, frame) -> None:
        if self.signum is not None:
            raise KeyboardInterrupt
        self.signum = signum

    def restore(self) -> None:
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)


class PhaseClock:
    """Where the loop's time goes: ``lap(phase)`` charges the time since the previous lap to ``phase``.

    Laps are contiguous, so the phases add up to the loop's whole wall time; one lap costs a
    ``perf_counter`` call (well under a microsecond against a step of milliseconds).
    """

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self.start = self._last = time.perf_counter()

    def lap(self, phase: str) -> None:
        now = time.perf_counter()
        self.seconds[phase] = self.seconds.get(phase, 0.0) + now - self._last
        self._last = now

    def summary(self, steps: int) -> dict:
        wall = self._last - self.start
        return {"steps": steps, "wall_s": wall, "seconds": dict(self.seconds),
                "us_per_step": {k: v / steps * 1e6 for k, v in self.seconds.items()} if steps else {}}


class NoClock:
    """The clock when phases are not timed: every lap is a no-op."""

    def lap(self, phase: str) -> None:
        pass


def config_yaml(cfg: Config) -> str:
    return OmegaConf.to_yaml(OmegaConf.structured(cfg), resolve=True)


def check_same_run(stored_yaml: str, new_yaml: str, run_dir: Path) -> bool:
    """A run dir resumes only the run it holds: any other differing key is a ConfigError.

    Returns whether the new config extends the run: a larger budget (schema.BUDGET_KEYS, the only keys that may
    grow; None, no budget in that unit, is larger than any number), neither budget smaller.
    """
    # A key this td3lab version added, at its default, is the behaviour the run had before the key existed.
    old = with_added_keys(schema.flatten(yaml.safe_load(stored_yaml)))
    new = schema.flatten(yaml.safe_load(new_yaml))
    extends = False
    for key in sorted(set(old) | set(new)):
        if key in schema.BUDGET_KEYS and _budget_order(new.get(key)) >= _budget_order(old.get(key)):
            extends = extends or _budget_order(new.get(key)) > _budget_order(old.get(key))
            continue
        if key not in RESUMABLE_KEYS and old.get(key) != new.get(key):
            raise ConfigError(key, new.get(key),
                              f"{old.get(key)!r}, the value of the run already in {run_dir} "
                              "(resume it unchanged, or choose another hydra.run.dir)")
    return extends


def _budget_order(value) -> float:
    """A budget's value for comparing budgets: None (no budget in that unit) is larger than any number."""
    return math.inf if value is None else value


def grown_budget(stored_yaml: str, new_yaml: str) -> str:
    """The budget key (schema.BUDGET_KEYS) that the new config raises over the stored one; the step budget when
    neither does."""
    old, new = (with_added_keys(schema.flatten(yaml.safe_load(y))) for y in (stored_yaml, new_yaml))
    grown = [k for k in schema.BUDGET_KEYS if _budget_order(new.get(k)) > _budget_order(old.get(k))]
    return grown[0] if grown else schema.BUDGET_KEYS[0]


def budget_reached(global_step: int, episode: int, t) -> bool:
    """Whether a run at ``global_step`` steps and ``episode`` episodes has reached either of its budgets."""
    return global_step >= t.total_steps or (t.total_episodes is not None and episode >= t.total_episodes)


def check_device(device: str) -> torch.device:
    if device.startswith("cuda"):
        if not torch.cuda.is_available():
            raise ConfigError("device", device, "cpu (no CUDA device is visible to torch here)")
        index = torch.device(device).index or 0
        if index >= torch.cuda.device_count():
            raise ConfigError("device", device, f"cuda:0..cuda:{torch.cuda.device_count() - 1}")
    return torch.device(device)


def run(cfg: Config, run_dir: str | Path, hydra_files: dict[str, str] | None = None) -> tuple[dict, bool]:
    """Train (or resume) in ``run_dir``; return the final status and whether it had already completed.

    Every check runs before anything is written: a bad config leaves the run dir as it was. The run dir's
    lock is held from before the first write to the end: a second launch into it raises RunDirBusy.
    """
    validate(cfg)
    RunDir(run_dir).check_readable()  # a damaged file is named, and nothing is written
    if cfg.agent.impl == "fast":
        check_implements(cfg.agent)  # before anything is written: a switch is never trained without
    device = check_device(cfg.device)
    rd = RunDir(run_dir)
    new_yaml = config_yaml(cfg)
    stored = rd.stored_config()
    extends = False
    if stored is not None:
        extends = check_same_run(stored, new_yaml, rd.path)
        status = rd.read_status()
        completed = status is not None and status.get("state") == schema.COMPLETED
        done = completed and budget_reached(status.get("global_step", 0), status.get("episodes", 0), cfg.train)
        if completed and (not extends or done):
            # Nothing to do, nothing written (not even the lock's holder): a larger budget in one unit that the
            # other still stops at the point the run stopped trains nothing, so it is the same completed run.
            return status, True
        if completed and not schema.flatten(yaml.safe_load(stored)).get("train.keep_buffer", False):
            key = grown_budget(stored, new_yaml)
            raise ConfigError(key, OmegaConf.select(OmegaConf.structured(cfg), key),
                              f"{status.get(key.split('.')[1])}, the budget of the completed run in {rd.path}: it "
                              "was not started with train.keep_buffer=true, so it kept no replay buffer to "
                              "continue from")
    elif any((rd.path / f).exists() for f in (schema.EPISODES, schema.EVALS, schema.STATUS, schema.CHECKPOINTS)):
        raise ConfigError("hydra.run.dir", str(rd.path),
                          "an empty directory or a td3lab run dir (this one has run files but no config.yaml)")
    envs: list[EpisodeEnv] = []
    try:
        envs += [EpisodeEnv(cfg.env.id), EpisodeEnv(cfg.env.id)]
        rd.acquire()
        if stored is None and rd.stored_config() is not None:
            # Another launch created this run while we checked: decide again, now that we hold the lock.
            rd.release()
            return run(cfg, run_dir, hydra_files)
        if stored is not None:
            status = rd.read_status()  # again, under the lock: another launch may have completed it meanwhile
            if status is not None and status.get("state") == schema.COMPLETED and not extends:
                return status, True
        else:
            rd.create(new_yaml, hydra_files or {})
        torch.set_num_threads(cfg.threads)
        torch.set_flush_denormal(cfg.flush_denormal)
        # An extension's config.yaml is rewritten by the trainer once the checkpoint has loaded with its buffer.
        return Trainer(cfg, rd, envs[0], envs[1], device).train(new_yaml if extends else None), False
    finally:
        rd.close()
        rd.release()
        for env in envs:
            env.close()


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

        self.loop = LoopState(next_checkpoint=cfg.train.checkpoint_every,
                              recent_returns=deque(maxlen=cfg.env.solve_window))
        self._reset_loss_window()

        self.t0 = time.monotonic()
        self.started_at = datetime.now(UTC).isoformat()
        self.session_step0 = 0
        self._last_status = 0.0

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
                "loss_window": {k: v.clone() for k, v in self.loss_sums.items()},
                "loss_counts": dict(self.loss_counts),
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
        self.loss_sums = {k: v.to(self.device) for k, v in loop["loss_window"].items()}
        self.loss_counts = dict(loop["loss_counts"])

    def checkpoint(self) -> None:
        self.rd.save_checkpoint(self.state_dict(with_buffer=True))
        self.write_status(schema.RUNNING, force=True)

    # -- the loop ------------------------------------------------------------------------
    def train(self, extended_yaml: str | None = None) -> dict:
        """Run (or resume) to the budget (total_steps, or total_episodes if it comes first); ``extended_yaml``: the
        new config of a run being extended."""
        cfg, a, t = self.cfg, self.cfg.agent, self.cfg.train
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
        self.t0 = time.monotonic()
        self.started_at = datetime.now(UTC).isoformat()
        self.session_step0 = self.loop.global_step
        self.rd.record_launch({**provenance(), "from_step": self.loop.global_step})
        self.write_status(schema.RUNNING, force=True)
        progress = Progress(t.total_steps, self.loop.global_step, f"{cfg.name} seed {cfg.seed}", t.progress_every_s,
                            window=cfg.env.solve_window, total_episodes=t.total_episodes)
        if note is not None:
            progress.note(note)
        if state is not None:
            progress.note(f"resumed from {self.rd.latest_path if note is None else self.rd.previous_path} "
                          f"at step {self.loop.global_step}, episode {self.loop.episode}")
        low, high = self.bounds.low, self.bounds.high
        clock = PhaseClock() if t.time_phases else NoClock()
        stop = StopSignals()
        try:
            obs, _ = self.env.reset(seed=train_reset_seed(cfg.seed, self.loop.episode))
            ep_return, ep_length = 0.0, 0
            clock.lap("episode end and reset")
            while not budget_reached(self.loop.global_step, self.loop.episode, t):
                # The warm-up acts uniformly at random (train.warmup=uniform) or with the untrained policy; after
                # it, the policy plus Gaussian exploration noise.
                if self.loop.global_step < a.start_steps and t.warmup == "uniform":
                    action = self.rng.uniform(low, high).astype(np.float32)
                else:
                    noise = self.rng.normal(0.0, self.expl_std)
                    action = np.clip(self.agent.act(obs) + noise, low, high).astype(np.float32)
                clock.lap("acting")

                next_obs, reward, terminated, truncated, _ = self.env.step(action)
                clock.lap("env step")
                # Only termination stops the target: a time-limit cut bootstraps, unless it is stored as terminal
                # the way gym < 0.26's `done` was (train.truncation_as_terminal).
                self.buffer.add(obs, action, float(reward), next_obs,
                                terminated or (truncated and t.truncation_as_terminal))
                obs = next_obs
                ep_return += float(reward)
                ep_length += 1
                self.loop.global_step += 1
                clock.lap("buffer add")

                if t.update_every == "step":
                    # One gradient step per env step once the warm-up is over.
                    if self.loop.global_step > a.start_steps:
                        batch = self.buffer.sample(a.batch_size)
                        clock.lap("batch sampling")
                        out = self.agent.update(batch)
                        clock.lap("update: critic, actor, targets" if "actor_loss" in out else "update: critic only")
                        self.record_losses(out)
                        clock.lap("loss logging")
                elif terminated or truncated or self.loop.global_step == t.total_steps:
                    # The episode's updates in one block at its end: one for each of its steps past the warm-up.
                    # (train.warmup_updates: as many as all its steps, the warm-up's too, as the 2018 code.)
                    self.update_block(ep_length if t.warmup_updates else
                                      min(ep_length, self.loop.global_step - a.start_steps))
                    clock.lap("update block")

                if self.loop.global_step % t.eval_every == 0:
                    self.evaluate()
                    clock.lap("evaluation")
                if terminated or truncated:
                    self.end_episode(ep_return, ep_length, bool(terminated))
                    progress.update(self.loop.global_step, self.loop.episode, ep_return, self.moving_average(),
                                    self.loop.last_eval, self.steps_per_s(), len(self.loop.recent_returns))
                    self.rd.log_speed(self.loop.global_step, self.steps_per_s())
                    if stop.signum is not None:  # at an episode's end: resuming from here is exact
                        self.checkpoint()
                        message = (f"stopped by {signal.Signals(stop.signum).name} at step {self.loop.global_step} "
                                   f"(checkpoint saved); run the same command to resume")
                        self.write_status(schema.INTERRUPTED, force=True, error=message)
                        raise Stopped(stop.signum, message, stop.previous.get(stop.signum))
                    if budget_reached(self.loop.global_step, self.loop.episode, t):
                        break  # the episode budget: no reset for an episode that is not trained
                    obs, _ = self.env.reset(seed=train_reset_seed(cfg.seed, self.loop.episode))
                    ep_return, ep_length = 0.0, 0
                    clock.lap("episode end and reset")
            if t.time_phases:
                phases = clock.summary(self.loop.global_step - self.session_step0)
                self.rd.write_json(Path(schema.PHASE_TIMES).stem, {**phases, "tensorboard_s": self.rd.tb_seconds,
                                                                     **self.rd.wandb_seconds})

            if self.loop.last_eval_step != self.loop.global_step:
                self.evaluate()
            # The final state keeps the networks; the replay buffer only where the run may be extended.
            self.rd.save_checkpoint(self.state_dict(with_buffer=t.keep_buffer))
            self.rd.drop_previous_checkpoint()
            progress.update(self.loop.global_step, self.loop.episode, None, self.moving_average(), self.loop.last_eval,
                            self.steps_per_s(), len(self.loop.recent_returns))
            return self.write_status(schema.COMPLETED, force=True)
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
            stop.restore()
            progress.close()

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

    def end_episode(self, ep_return: float, ep_length: int, terminated: bool) -> None:
        cfg, t = self.cfg, self.cfg.train
        s = self.loop
        s.episode += 1
        s.recent_returns.append(ep_return)
        self.rd.log("episodes", {"episode": s.episode, "global_step": s.global_step, "return": ep_return,
                                 "length": ep_length, "terminated": int(terminated), "wall_s": self.wall_s()})
        threshold = cfg.env.solve_threshold
        if (threshold is not None and s.solved_train_episode is None
                and len(s.recent_returns) == s.recent_returns.maxlen and self.moving_average() >= threshold):
            self.loop.solved_train_episode = self.loop.episode
            self.rd.save_snapshot("solved_train", self.agent.actor.state_dict())
        if self.loop.episode > t.snapshot_after_episode and self.loop.episode % t.snapshot_every_episodes == 0:
            self.rd.save_snapshot(f"ep{self.loop.episode}", self.agent.actor.state_dict())
        # Checkpoints are taken at episode boundaries: no env state is needed to continue exactly.
        if self.loop.global_step >= self.loop.next_checkpoint:
            self.loop.next_checkpoint = (self.loop.global_step // t.checkpoint_every + 1) * t.checkpoint_every
            self.checkpoint()
        else:
            self.write_status(schema.RUNNING)

    def update_block(self, n: int) -> None:
        """``n`` TD3 updates in a row (the seed study's end-of-episode block), the policy delay counted from the
        block's start; the batches' indices are drawn in one call."""
        if n <= 0:
            return
        for i, batch in enumerate(self.buffer.sample_block(n, self.cfg.agent.batch_size)):
            self.record_losses(self.agent.update(batch, block_index=i))

    def evaluate(self) -> None:
        """Deterministic episodes on the eval env, each reset from the run's fixed eval seed sequence."""
        cfg = self.cfg
        returns, lengths, q_estimates, mc_returns, tails = [], [], [], [], []
        for i in range(cfg.train.eval_episodes):
            obs, _ = self.eval_env.reset(seed=eval_reset_seed(cfg.seed, i))
            action = self.agent.act(obs)
            q_estimates.append(self.agent.q_value(obs, action))
            total, discounted, discount, length, done, terminated = 0.0, 0.0, 1.0, 0, False, False
            while not done:
                obs, reward, terminated, truncated, _ = self.eval_env.step(action)
                total += float(reward)
                discounted += discount * float(reward)
                discount *= cfg.agent.gamma
                length += 1
                done = terminated or truncated
                if not done:
                    action = self.agent.act(obs)
            returns.append(total)
            lengths.append(length)
            mc_returns.append(discounted)
            # Cut by the time limit, the return misses what the critic bootstraps through: its own estimate of it.
            tails.append(0.0 if terminated else discount * self.agent.q_value(obs, self.agent.act(obs)))
        r = np.asarray(returns)
        mean = float(r.mean())
        self.rd.log("evals", {
            "global_step": self.loop.global_step, "episode": self.loop.episode, "eval_mean": mean,
            "eval_std": float(r.std()), "eval_min": float(r.min()), "eval_max": float(r.max()),
            "eval_length_mean": float(np.mean(lengths)), "q_estimate": float(np.mean(q_estimates)),
            "mc_return": float(np.mean(mc_returns)), "wall_s": self.wall_s(),
            "mc_return_tail": float(np.mean(tails)),
        })
        self.loop.last_eval, self.loop.last_eval_step = mean, self.loop.global_step
        self.loop.best_eval = mean if self.loop.best_eval is None else max(self.loop.best_eval, mean)
        threshold = cfg.env.solve_threshold
        if threshold is not None and self.loop.solved_eval_step is None and mean >= threshold:
            self.loop.solved_eval_step = self.loop.global_step
            self.rd.save_snapshot("solved_eval", self.agent.actor.state_dict())

    # -- losses --------------------------------------------------------------------------
    def _reset_loss_window(self) -> None:
        zero = torch.zeros((), device=self.device)
        self.loss_sums = {"critic_loss": zero.clone(), "actor_loss": zero.clone(), "q_mean": zero.clone()}
        self.loss_counts = {"critic_loss": 0, "actor_loss": 0, "q_mean": 0}

    def record_losses(self, out: dict[str, torch.Tensor]) -> None:
        """Sum the update's losses on the device; one host sync and one row every log_losses_every updates."""
        for key, value in out.items():
            self.loss_sums[key] += value
            self.loss_counts[key] += 1
        if self.agent.updates % self.cfg.train.log_losses_every:
            return
        means = {k: (float(self.loss_sums[k]) / n if n else None) for k, n in self.loss_counts.items()}
        self.rd.log("losses", {"global_step": self.loop.global_step, "updates": self.agent.updates, **means})
        for key, value in means.items():
            if value is not None and not np.isfinite(value):
                raise TrainingDiverged(
                    f"{key} became {value} at global_step {self.loop.global_step} (the mean over updates "
                    f"{self.agent.updates - self.cfg.train.log_losses_every + 1}..{self.agent.updates})")
        self._reset_loss_window()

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

