"""The launch of one run: every check first (preflight.py), then the run dir's lock, then the loop (loop.py).

``run`` is the one entry point: ``td3lab-train``, the sweeps and the tests train through it; a test that looks
inside the loop builds its Trainer with ``trainer_for``, as ``run`` does.
"""

from __future__ import annotations

from pathlib import Path

import torch

from td3lab.config import Config
from td3lab.envs import EpisodeEnv
from td3lab.loop import Trainer
from td3lab.preflight import preflight
from td3lab.rundir import RunDir


def trainer_for(cfg: Config, rd: RunDir, env: EpisodeEnv, eval_env: EpisodeEnv, device: torch.device) -> Trainer:
    """The process as training needs it (``cfg.threads`` torch threads, denormals flushed or not) and the Trainer of
    the run dir ``rd``, training in ``env`` and evaluating in ``eval_env``."""
    torch.set_num_threads(cfg.threads)
    torch.set_flush_denormal(cfg.flush_denormal)
    return Trainer(cfg, rd, env, eval_env, device)


def run(cfg: Config, run_dir: str | Path, hydra_files: dict[str, str] | None = None) -> tuple[dict, bool]:
    """Train (or resume) in ``run_dir``; return the final status and whether it had already completed.

    Every check runs before anything is written: a bad config leaves the run dir as it was. The run dir's
    lock is held from before the first write to the end: a second launch into it raises RunDirBusy.
    """
    rd = RunDir(run_dir)
    plan = preflight(cfg, rd)
    if plan.done is not None:
        return plan.done, True  # nothing to do, nothing written (not even the lock's holder)
    envs: list[EpisodeEnv] = []
    try:
        envs += [EpisodeEnv(cfg.env.id), EpisodeEnv(cfg.env.id)]
        rd.acquire()
        # Again under the lock: another launch may have created or completed this run while we checked.
        plan = preflight(cfg, rd)
        if plan.done is not None:
            return plan.done, True
        if plan.stored_yaml is None:
            rd.create(plan.config_yaml, hydra_files or {})
        # An extension's config.yaml is rewritten by the trainer once the checkpoint has loaded with its buffer.
        trainer = trainer_for(cfg, rd, envs[0], envs[1], plan.device)
        return trainer.train(plan.config_yaml if plan.extends else None), False
    finally:
        rd.close()
        rd.release()
        for env in envs:
            env.close()
