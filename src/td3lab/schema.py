"""The run directory's schema: file names, CSV columns, states, and which config keys make a configuration.

The one contract between training (rundir.py writes it) and analysis (analysis/ reads it): both import
this module, so the two cannot drift. No torch, no pandas.
"""

from __future__ import annotations

from pathlib import Path

import yaml

CONFIG = "config.yaml"
STATUS = "status.json"
PROVENANCE = "provenance.json"
PHASE_TIMES = "phase_times.json"
CHECKPOINTS = "checkpoints"
LATEST = "latest.pt"  # in checkpoints/: everything needed to continue exactly
PREVIOUS = "previous.pt"  # in checkpoints/: the one before it, until the run completes
FINAL_ACTOR = "actor_final.pt"  # in a shipped run's checkpoints/: its final actor alone (no latest.pt)
LOCK = ".lock"
WANDB_RUN = "wandb.json"  # the W&B run's id, project and group, so that a resume continues the same W&B run
TB_PREFIX = "events.out.tfevents"  # TensorBoard's event files, in the run dir itself (one run = one logdir)
MULTIRUN = "multirun.yaml"  # Hydra's record of a sweep, in the study dir: its ablations, in the order it lists them

EPISODE_COLUMNS = ("episode", "global_step", "return", "length", "terminated", "wall_s")
# mc_return: the discounted return the evaluation episodes obtained, cut where an episode was truncated by the
# time limit; mc_return_tail: gamma^T * Q1(s_T, pi(s_T)) at those cuts (0 for terminated episodes), the critic's
# own estimate of what the cut left out, so mc_return + mc_return_tail is comparable with q_estimate.
# eval_at_bounds: the fraction of every action component of every evaluation step sent within 1e-6 of the env's
# low or high bound (after clipping to them), in [0, 1]. Columns added later come last: a run dir an older td3lab
# started keeps its header (rundir.CsvLog), and readers treat a missing column as not recorded.
EVAL_COLUMNS = ("global_step", "episode", "eval_mean", "eval_std", "eval_min", "eval_max",
                "eval_length_mean", "q_estimate", "mc_return", "wall_s", "mc_return_tail", "eval_at_bounds")
LOSS_COLUMNS = ("global_step", "updates", "critic_loss", "actor_loss", "q_mean")
CSV_FILES = {"episodes": EPISODE_COLUMNS, "evals": EVAL_COLUMNS, "losses": LOSS_COLUMNS}
EPISODES, EVALS, LOSSES = (f"{name}.csv" for name in CSV_FILES)


def run_dirs(path) -> list[Path]:
    """The one rule that finds runs: every directory under ``path`` (or ``path`` itself) holding a config.yaml,
    sorted. Readers decide what a run without logs or status yet means to them."""
    path = Path(path)
    if (path / CONFIG).is_file():
        return [path]
    return sorted(p.parent for p in path.rglob(CONFIG) if p.parent.name != ".hydra")

# status.json's state. "stopped" is never written: readers show a "running" run as stopped when its process is
# gone or its status has been silent for STALE_AFTER_S (stop_reason below, the one place that rule lives).
RUNNING, COMPLETED, FAILED, INTERRUPTED, STOPPED = "running", "completed", "failed", "interrupted", "stopped"
STALE_AFTER_S = 600
PROCESS_GONE, SILENT = "process gone", "silent"

# Keys that may change between the launches of one run: they do not change what is computed.
RESUMABLE_KEYS = frozenset({"threads", "flush_denormal", "train.progress_every_s", "train.checkpoint_every",
                            "train.keep_buffer", "train.time_phases", "train.tensorboard", "train.wandb"})
# A run's budgets: it stops at whichever it reaches first. A resume may raise either (nothing computed before the
# old budget depends on it); None (null) is no budget in that unit, larger than any number.
BUDGET_KEYS = ("train.total_steps", "train.total_episodes")
# Keys that are never part of a configuration's identity (a seed is a sample of a configuration).
NON_IDENTITY_KEYS = RESUMABLE_KEYS | {"name", "description", "study", "seed", "device",
                                     "train.snapshot_after_episode", "train.snapshot_every_episodes"}


def flatten(config: dict, hashable: bool = False, prefix: str = "") -> dict:
    """A config as dotted keys (``agent.tau``), the names identity keys are written in; ``hashable`` turns lists
    into tuples, so that values can be grouped and compared as identities."""
    out: dict = {}
    for k, v in config.items():
        if isinstance(v, dict):
            out.update(flatten(v, hashable, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = tuple(v) if hashable and isinstance(v, list) else v
    return out


def lock_holder_alive(run_dir) -> bool | None:
    """Whether the process named in a run dir's .lock still exists: None when that cannot be told (no lock
    file, another host, unreadable). Reading never takes the lock, so it cannot get in a launch's way."""
    import json
    import os
    import socket
    from pathlib import Path

    try:
        holder = json.loads((Path(run_dir) / LOCK).read_text())
        pid, host = int(holder["pid"]), holder["host"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if host != socket.gethostname():
        return None
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def status_age_s(status: dict, now: float | None = None) -> float | None:
    """Seconds since status.json was last written (its updated_at); None when it has no stamp."""
    import time
    from datetime import datetime

    stamp = status.get("updated_at")
    if not stamp:
        return None
    return (now if now is not None else time.time()) - datetime.fromisoformat(stamp).timestamp()


def stop_reason(status: dict, run_dir=None, now: float | None = None) -> str | None:
    """Why a run whose status says "running" has in fact stopped: PROCESS_GONE (its lock's holder no longer
    exists on this host) or SILENT (no status for STALE_AFTER_S); None when it has not, or is not running."""
    if status.get("state") != RUNNING:
        return None
    if run_dir and lock_holder_alive(run_dir) is False:
        return PROCESS_GONE
    age = status_age_s(status, now)
    if age is not None and age > STALE_AFTER_S:
        return SILENT
    return None


def sweep_ablations(multirun_yaml) -> list[str]:
    """The ablation names one sweep's multirun.yaml lists, in its order; [] where it lists none or cannot be read."""
    try:
        params = yaml.safe_load(Path(multirun_yaml).read_text())["hydra"]["sweeper"]["params"] or {}
    except (OSError, yaml.YAMLError, KeyError, TypeError):
        return []
    return [name.strip() for name in str(params.get("ablation", "")).split(",") if name.strip()]


# What TensorBoard and W&B mirror of each CSV row: tag -> column (train.tensorboard, train.wandb).
MIRROR_SCALARS = {
    "episodes": {"train/return": "return", "train/length": "length"},
    "evals": {"eval/mean": "eval_mean", "eval/std": "eval_std", "eval/min": "eval_min", "eval/max": "eval_max",
              "eval/length_mean": "eval_length_mean", "eval/q_estimate": "q_estimate", "eval/mc_return": "mc_return",
              "eval/at_bounds": "eval_at_bounds"},
    "losses": {"losses/critic_loss": "critic_loss", "losses/actor_loss": "actor_loss", "losses/q_mean": "q_mean"},
}


def mirror_tags(log: str, row: dict) -> dict[str, float]:
    """A CSV row of ``log`` as the mirrors' tags: its MIRROR_SCALARS with a value, and eval/bias where the tail of
    a time-limit cut is logged (the value bias: Q estimate - discounted return - the critic's tail)."""
    tags = {tag: row[col] for tag, col in MIRROR_SCALARS[log].items() if row.get(col) is not None}
    if log == "evals" and row.get("mc_return_tail") is not None:
        tags["eval/bias"] = row["q_estimate"] - row["mc_return"] - row["mc_return_tail"]
    return tags
