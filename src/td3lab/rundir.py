"""The run directory: the only place that writes into it, and the only contract with analysis.

Layout::

    config.yaml      the resolved config          .hydra/      Hydra's config, overrides, hydra.yaml
    episodes.csv     one row a training episode    evals.csv    one row an evaluation
    losses.csv       one row every N updates       status.json  state, counters, solved bookkeeping
    provenance.json  one record a launch: the td3lab commit (dirty or not), library versions, CPU, host
    phase_times.json where the last launch's loop time went (with train.time_phases=true)
    checkpoints/     latest.pt (resumable state), actor_*.pt (policy snapshots)

Every write that must survive a crash is atomic here, once: a temp file in the
same directory, fsync, rename, fsync of the directory. CSVs are appended; a
checkpoint records their byte lengths, and a resume cuts them back to those.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, Any

EPISODE_COLUMNS = ("episode", "global_step", "return", "length", "terminated", "wall_s")
EVAL_COLUMNS = ("global_step", "episode", "eval_mean", "eval_std", "eval_min", "eval_max",
                "eval_length_mean", "q_estimate", "mc_return", "wall_s")
LOSS_COLUMNS = ("global_step", "updates", "critic_loss", "actor_loss", "q_mean")
CSV_FILES = {"episodes": EPISODE_COLUMNS, "evals": EVAL_COLUMNS, "losses": LOSS_COLUMNS}


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write(path: Path, write: Callable[[IO[bytes]], None]) -> None:
    """Write ``path`` so that a crash at any point leaves either the old file or the new one."""
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    _fsync_dir(path.parent)


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    return str(value)


class CsvLog:
    """An append-only CSV with a fixed header; rows are flushed as written."""

    def __init__(self, path: Path, columns: Sequence[str]) -> None:
        self.path = path
        self.columns = tuple(columns)
        fresh = not path.exists() or path.stat().st_size == 0
        self._f = open(path, "a", encoding="utf-8", newline="")
        if fresh:
            self._f.write(",".join(self.columns) + "\n")
            self._f.flush()

    def append(self, row: dict[str, Any]) -> None:
        self._f.write(",".join(_cell(row.get(c)) for c in self.columns) + "\n")
        self._f.flush()

    def sync(self) -> int:
        """fsync and return the file's length in bytes."""
        self._f.flush()
        os.fsync(self._f.fileno())
        return self._f.tell()

    def close(self) -> None:
        self._f.close()


class RunDir:
    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.config_path = self.path / "config.yaml"
        self.status_path = self.path / "status.json"
        self.provenance_path = self.path / "provenance.json"
        self.checkpoint_dir = self.path / "checkpoints"
        self.latest_path = self.checkpoint_dir / "latest.pt"
        self.logs: dict[str, CsvLog] = {}

    # -- the config and the status -------------------------------------------------
    def stored_config(self) -> str | None:
        return self.config_path.read_text(encoding="utf-8") if self.config_path.exists() else None

    def create(self, config_yaml: str, hydra_files: dict[str, str]) -> None:
        """Start a new run here: the resolved config, Hydra's files, an empty checkpoints/."""
        self.path.mkdir(parents=True, exist_ok=True)
        self.checkpoint_dir.mkdir(exist_ok=True)
        if hydra_files:
            hydra_dir = self.path / ".hydra"
            hydra_dir.mkdir(exist_ok=True)
            for name, text in hydra_files.items():
                atomic_write(hydra_dir / name, lambda f, t=text: f.write(t.encode()))
        atomic_write(self.config_path, lambda f: f.write(config_yaml.encode()))

    def update_config(self, config_yaml: str) -> None:
        """The run's resolved config after an extension (a larger train.total_steps)."""
        atomic_write(self.config_path, lambda f: f.write(config_yaml.encode()))

    def record_launch(self, launch: dict) -> None:
        """Append this launch's provenance (code, libraries, machine) to provenance.json."""
        launches = []
        if self.provenance_path.exists():
            try:
                launches = json.loads(self.provenance_path.read_text(encoding="utf-8"))["launches"]
            except (json.JSONDecodeError, KeyError, TypeError):
                launches = []
        data = (json.dumps({"launches": [*launches, launch]}, indent=2) + "\n").encode()
        atomic_write(self.provenance_path, lambda f: f.write(data))

    def read_status(self) -> dict | None:
        try:
            return json.loads(self.status_path.read_text(encoding="utf-8"))
        except (FileNotFoundError, json.JSONDecodeError):
            return None

    def write_status(self, status: dict) -> None:
        self.write_json("status", status)

    def write_json(self, name: str, data: dict) -> None:
        """``<name>.json`` in the run dir, atomically."""
        text = (json.dumps(data, indent=2, sort_keys=True) + "\n").encode()
        atomic_write(self.path / f"{name}.json", lambda f: f.write(text))

    # -- the CSV logs ----------------------------------------------------------------
    def open_logs(self, offsets: dict[str, int] | None) -> None:
        """Open the CSVs for appending; with ``offsets``, first cut each back to its checkpointed length.

        Without offsets (a fresh start) any earlier rows are dropped.
        """
        for name, columns in CSV_FILES.items():
            path = self.path / f"{name}.csv"
            if path.exists():
                keep = 0 if offsets is None else offsets[name]
                if path.stat().st_size > keep:
                    os.truncate(path, keep)
            self.logs[name] = CsvLog(path, columns)

    def log(self, name: str, row: dict[str, Any]) -> None:
        self.logs[name].append(row)

    def sync_logs(self) -> dict[str, int]:
        return {name: log.sync() for name, log in self.logs.items()}

    def close(self) -> None:
        for log in self.logs.values():
            log.close()
        self.logs.clear()

    # -- checkpoints -----------------------------------------------------------------
    # torch is imported where checkpoints are written, so `td3lab status` and `td3lab report` start fast.
    def save_checkpoint(self, state: dict, path: Path | None = None) -> None:
        import torch

        self.checkpoint_dir.mkdir(exist_ok=True)
        atomic_write(path or self.latest_path, lambda f: torch.save(state, f))

    def load_checkpoint(self, path: Path | None = None) -> dict | None:
        import torch

        path = path or self.latest_path
        if not path.exists():
            return None
        return torch.load(path, map_location="cpu", weights_only=False)

    def remove_stale_temp_files(self) -> None:
        """Temp files a killed process left behind mid-write (the files they were replacing are intact)."""
        for folder in (self.path, self.checkpoint_dir):
            for p in folder.glob(".*.tmp*"):
                p.unlink()

    def save_snapshot(self, name: str, actor_state: dict) -> None:
        self.save_checkpoint({"actor": actor_state}, self.checkpoint_dir / f"actor_{name}.pt")

    def clear_snapshots(self) -> None:
        for p in self.checkpoint_dir.glob("actor_*.pt"):
            p.unlink()
