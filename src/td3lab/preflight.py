"""Every check of a launch's config, before anything is written: the one place a config is judged.

``preflight`` validates the config (config.validate), the device, the agent's switches against the update that
trains them, and the run dir: a run dir resumes or extends only the run it holds. It returns the ``Plan`` the
launch (train.py) follows; a bad config raises ConfigError and leaves the run dir as it was. (The raw Hydra keys
are checked earlier, in cli.py, where the config is still a mapping: config.check_keys.)
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch
import yaml
from omegaconf import OmegaConf

from td3lab import schema
from td3lab.budget import budget_order, budget_reached, grown_budgets
from td3lab.config import Config, ConfigError, validate, with_added_keys
from td3lab.rundir import RunDir
from td3lab.td3_fast import check_implements


@dataclass(frozen=True)
class Plan:
    """What a launch does: start the run (``stored_yaml`` None), resume it, or extend it to a larger budget
    (``extends``); ``done`` is the status of a completed run that the config asks nothing more of."""

    config_yaml: str
    stored_yaml: str | None
    extends: bool
    device: torch.device
    done: dict | None = None


def config_yaml(cfg: Config) -> str:
    return OmegaConf.to_yaml(OmegaConf.structured(cfg), resolve=True)


def check_device(device: str) -> torch.device:
    if device.startswith("cuda"):
        if not torch.cuda.is_available():
            raise ConfigError("device", device, "cpu (no CUDA device is visible to torch here)")
        index = torch.device(device).index or 0
        if index >= torch.cuda.device_count():
            raise ConfigError("device", device, f"cuda:0..cuda:{torch.cuda.device_count() - 1}")
    return torch.device(device)


def check_same_run(stored_yaml: str, new_yaml: str, run_dir: Path) -> bool:
    """A run dir resumes only the run it holds: any other differing key is a ConfigError.

    Returns whether the new config extends the run: a larger budget (schema.BUDGET_KEYS, the only keys that may
    grow; None, no budget in that unit, is larger than any number), neither budget smaller.
    """
    return bool(_grown_budgets(stored_yaml, new_yaml, run_dir))


def _grown_budgets(stored_yaml: str, new_yaml: str, run_dir: Path) -> list[str]:
    """check_same_run's comparison: the budget keys the new config raises (none: it resumes the run unchanged)."""
    # A key this td3lab version added, at its default, is the behaviour the run had before the key existed.
    old = with_added_keys(schema.flatten(yaml.safe_load(stored_yaml)))
    new = schema.flatten(yaml.safe_load(new_yaml))
    for key in sorted(set(old) | set(new)):
        if key in schema.BUDGET_KEYS and budget_order(new.get(key)) >= budget_order(old.get(key)):
            continue
        if key not in schema.RESUMABLE_KEYS and old.get(key) != new.get(key):
            raise ConfigError(key, new.get(key),
                              f"{old.get(key)!r}, the value of the run already in {run_dir} "
                              "(resume it unchanged, or choose another hydra.run.dir)")
    return grown_budgets(old, new)


def preflight(cfg: Config, rd: RunDir) -> Plan:
    """Check ``cfg`` against itself, this machine and the run already in ``rd``; return what to do."""
    validate(cfg)
    rd.check_readable()  # a damaged file is named, and nothing is written
    if cfg.agent.impl == "fast":
        check_implements(cfg.agent)  # a switch is never trained without
    device = check_device(cfg.device)
    new_yaml = config_yaml(cfg)
    stored = rd.stored_config()
    if stored is None:
        if any((rd.path / f).exists() for f in (schema.EPISODES, schema.EVALS, schema.STATUS, schema.CHECKPOINTS)):
            raise ConfigError("hydra.run.dir", str(rd.path),
                              "an empty directory or a td3lab run dir (this one has run files but no config.yaml)")
        return Plan(new_yaml, None, False, device)
    grown = _grown_budgets(stored, new_yaml, rd.path)
    extends = bool(grown)
    status = rd.read_status()
    completed = status is not None and status.get("state") == schema.COMPLETED
    if completed and (not extends or budget_reached(status.get("global_step", 0), status.get("episodes", 0),
                                                    cfg.train)):
        # Nothing to do, nothing written: a larger budget in one unit that the other still stops at the point the
        # run stopped trains nothing, so it is the same completed run.
        return Plan(new_yaml, stored, extends, device, done=status)
    if completed and not schema.flatten(yaml.safe_load(stored)).get("train.keep_buffer", False):
        key = grown[0]  # extends: a budget grew
        raise ConfigError(key, OmegaConf.select(OmegaConf.structured(cfg), key),
                          f"{status.get(key.split('.')[1])}, the budget of the completed run in {rd.path}: it "
                          "was not started with train.keep_buffer=true, so it kept no replay buffer to "
                          "continue from")
    return Plan(new_yaml, stored, extends, device)
