"""td3lab end to end: real ``td3lab-train`` processes resumed from a run's state (a filled buffer, past the
warm-up, made by a real run), one or two at once, under either update schedule; a run's speed from its own
episodes.csv; and the cost a step of real runs on several env configs (``--envs``)."""

from __future__ import annotations

import csv
import json
import shutil
import tempfile
from pathlib import Path

import numpy as np

from td3lab import schema
from td3lab.bench.common import TRAIN, machine, run_all

# The update schedules timed side by side: td3lab's per-step loop, and the seed study's end-of-episode blocks.
SCHEDULES = {"step": [], "episode": ["train.update_every=episode"]}


def _shared(prefill: int, end: int, threads: int, schedule: str) -> list[str]:
    """The keys a state and the runs timed from it share (a resume changes no other): the warm-up ends at the
    state's step (``agent.start_steps=prefill - 1``), and no evaluation, checkpoint or policy snapshot falls before
    ``end`` (the timed runs' last step)."""
    return [f"agent.start_steps={prefill - 1}", f"train.eval_every={10 * end}", "train.eval_episodes=1",
            f"train.checkpoint_every={10 * end}", f"train.snapshot_after_episode={10 * end}", f"threads={threads}",
            *SCHEDULES[schedule]]


def overrides(prefill: int, train_steps: int, threads: int, schedule: str = "step") -> list[str]:
    """A timed run: ``train_steps`` steps on from a state at step ``prefill``, the loop timed phase by phase."""
    end = prefill + train_steps
    return [f"train.total_steps={end}", "train.time_phases=true", *_shared(prefill, end, threads, schedule)]


def make_states(states: dict[str, Path], prefill: int, train_steps: int, threads: int) -> None:
    """For each schedule in ``states``, a run dir in the state a BipedalWalker baseline run is in at step ``prefill``:
    a real ``td3lab-train`` run of ``prefill`` steps, completed with its replay buffer (train.keep_buffer=true), so
    that a timed run with a larger train.total_steps extends it. All its steps but the last are the warm-up
    (uniformly random actions, no update): the cheapest way to fill the buffer with ``prefill`` real transitions.
    The states are made at once, a process each."""
    run_all([[TRAIN, f"hydra.run.dir={d}", f"train.total_steps={prefill}", "train.keep_buffer=true",
              *_shared(prefill, prefill + train_steps, threads, schedule)] for schedule, d in states.items()])


def td3lab_end_to_end(state: Path, prefill: int, train_steps: int, copies: int, threads: int,
                      schedule: str = "step") -> list[dict]:
    """``copies`` real training processes at once, each resumed from a copy of ``state`` (made for ``schedule``);
    each one's phase times."""
    with tempfile.TemporaryDirectory(prefix="td3lab-bench-") as tmp:
        dirs = [Path(tmp) / f"run{i}" for i in range(copies)]
        for d in dirs:
            shutil.copytree(state, d)
        run_all([[TRAIN, f"hydra.run.dir={d}", *overrides(prefill, train_steps, threads, schedule)] for d in dirs])
        out = []
        for d in dirs:
            phases = json.loads((d / schema.PHASE_TIMES).read_text())
            phases["steps_per_s"] = phases["steps"] / phases["wall_s"]
            phases["episodes_csv_steps_per_s"] = episodes_steps_per_s(d, after_step=prefill)
            out.append(phases)
        return out


def episodes_steps_per_s(run_dir: Path, after_step: int = 0) -> float | None:
    """A run's training speed from its own episodes.csv: the median over pairs of consecutive episodes past
    ``after_step`` with no evaluation between them (so the evaluation's share is left out)."""
    with open(run_dir / schema.EPISODES) as f:
        rows = [(int(r["global_step"]), float(r["wall_s"])) for r in csv.DictReader(f)]
    evals = set()
    if (run_dir / schema.EVALS).exists():
        with open(run_dir / schema.EVALS) as f:
            evals = {int(r["global_step"]) for r in csv.DictReader(f)}
    rates = [(s1 - s0) / (t1 - t0) for (s0, t0), (s1, t1) in zip(rows, rows[1:], strict=False)
             if s0 > after_step and t1 > t0 and not any(s0 < e <= s1 for e in evals)]
    return float(np.median(rates)) if rates else None


def env_costs(envs: list[str], train_steps: int = 5000, threads: int = 1, start_steps: int = 1000) -> dict:
    """Env steps/s of a real baseline run on each env config (``env=NAME``), past its warm-up and between
    evaluations (``episodes_steps_per_s``), one run at a time; the first env is the reference, measured first and
    last, and every env's ratio is to the mean of those two."""
    order = [envs[0], *envs[1:], envs[0]]
    speeds: dict[str, list[float]] = {}
    with tempfile.TemporaryDirectory(prefix="td3lab-envs-") as tmp:
        for i, env in enumerate(order):
            d = Path(tmp) / f"{i}_{env}"
            total = start_steps + train_steps + 500  # the final evaluation off the 1,000-step episodes' ends
            run_all([[TRAIN, f"env={env}", f"hydra.run.dir={d}", f"train.total_steps={total}",
                      f"train.eval_every={10 * total}", "train.eval_episodes=1",
                      f"train.checkpoint_every={10 * total}", f"agent.start_steps={start_steps}",
                      f"threads={threads}"]])
            rate = episodes_steps_per_s(d, after_step=start_steps)
            if rate is None:
                raise RuntimeError(f"env={env}: fewer than two episodes past the warm-up in {train_steps} steps")
            speeds.setdefault(env, []).append(rate)
    ref = float(np.mean(speeds[envs[0]]))
    return {"reference": envs[0], "train_steps": train_steps, "threads": threads, **machine(),
            "envs": {e: {"steps_per_s": float(np.mean(v)), "ratio_to_reference": float(np.mean(v)) / ref,
                         "measurements": v} for e, v in speeds.items()}}
