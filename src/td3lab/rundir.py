"""The run directory: the only place that writes into it, and the only contract with analysis.

Layout::

    config.yaml      the resolved config          .hydra/      Hydra's config, overrides, hydra.yaml
    episodes.csv     one row a training episode    evals.csv    one row an evaluation
    losses.csv       one row every N updates       status.json  state, counters, solved bookkeeping
    provenance.json  one record a launch: the td3lab commit (dirty or not), library versions, CPU, host, threads,
                     and once it ends its CPU seconds
    phase_times.json where the last launch's loop time went (with train.time_phases=true)
    checkpoints/     latest.pt (resumable state), previous.pt (the one before), actor_*.pt (policy snapshots)
    .lock            held (flock) by the one process training here; names it (pid, host, start)

Every write that must survive a crash is atomic here, once: a temp file in the
same directory, fsync, rename, fsync of the directory. CSVs are appended; a
checkpoint records their byte lengths, and a resume cuts them back to those.
"""

from __future__ import annotations

import errno
import fcntl
import io
import json
import math
import os
import shutil
import socket
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from td3lab.atomic import atomic_write, name_path
from td3lab.schema import (
    CHECKPOINTS,
    CONFIG,
    CSV_FILES,
    LATEST,
    LOCK,
    PREVIOUS,
    PROVENANCE,
    STATUS,
    WANDB_RUN,
    mirror_tags,
)


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    return str(value)


class CsvLog:
    """An append-only CSV with a fixed header; rows are flushed as written.

    A file that exists keeps its own header: a run started by an older td3lab (fewer columns) goes on
    writing the columns it has.
    """

    def __init__(self, path: Path, columns: Sequence[str]) -> None:
        self.path = path
        self.columns = tuple(columns)
        fresh = not path.exists() or path.stat().st_size == 0
        if not fresh:
            with open(path, encoding="utf-8") as f:
                header = f.readline().rstrip("\n")
            if header:
                self.columns = tuple(header.split(","))
        self._f = open(path, "a", encoding="utf-8", newline="")
        if fresh:
            self._f.write(",".join(self.columns) + "\n")
            self._f.flush()

    def append(self, row: dict[str, Any]) -> None:
        try:
            self._f.write(",".join(_cell(row.get(c)) for c in self.columns) + "\n")
            self._f.flush()
        except OSError as e:
            raise name_path(e, self.path) from None

    def sync(self) -> int:
        """fsync and return the file's length in bytes."""
        self._f.flush()
        os.fsync(self._f.fileno())
        return self._f.tell()

    def close(self) -> None:
        self._f.close()


class RunDirBusy(RuntimeError):
    """Another process holds the run dir's lock: it is training this run now."""


class NoLoadableCheckpoint(RuntimeError):
    """Checkpoints exist but none of them loads."""


class DamagedFile(ValueError):
    """A file of the run dir that td3lab reads back does not parse: one line naming it and what to do."""

    def __init__(self, path: Path, detail: str, todo: str) -> None:
        detail = " ".join(str(detail).split())  # parsers' messages span lines
        super().__init__(f"{path} does not parse ({detail}); {todo}; nothing in the run dir was changed")
        self.path = path


def io_error_message(e: OSError, run_dir: Path) -> str:
    """An OS error as one line: the path, the error and what to do."""
    path = e.filename or run_dir
    what = {
        errno.ENOSPC: f"free space on the filesystem of {run_dir} and run the same command to resume",
        errno.EDQUOT: f"free space within your quota for {run_dir} and run the same command to resume",
        errno.EACCES: "make it writable for this user (or choose another hydra.run.dir) and run the same command",
        errno.EPERM: "make it writable for this user (or choose another hydra.run.dir) and run the same command",
        errno.EROFS: "the filesystem is read-only: choose another hydra.run.dir (or remount it) and run again",
        errno.ENOTDIR: "a part of that path is a file, not a directory: choose another hydra.run.dir",
        errno.EEXIST: "a file is in the way: choose another hydra.run.dir",
    }.get(e.errno, "fix the cause and run the same command to resume")
    return f"{path}: {e.strerror or e}; {what}"


class RunDir:
    """One run directory, the only contract between training and analysis: every file a run writes is written here
    (atomically, or as CSV rows cut back to the checkpoint on a resume) and read back here.

    Its jobs, in the order of its sections: the lock (one owner at a time), the config and the status, the CSV logs
    and their mirrors (TensorBoard, W&B), the checkpoints (latest and previous, rotated), and the policy snapshots.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.config_path = self.path / CONFIG
        self.status_path = self.path / STATUS
        self.provenance_path = self.path / PROVENANCE
        self.checkpoint_dir = self.path / CHECKPOINTS
        self.latest_path = self.checkpoint_dir / LATEST
        self.previous_path = self.checkpoint_dir / PREVIOUS
        self.lock_path = self.path / LOCK
        self.logs: dict[str, CsvLog] = {}
        self._lock_fd: int | None = None
        self.mirrors: list = []  # TensorBoardMirror, WandbMirror: each takes every row RunDir.log writes

    # -- one owner ---------------------------------------------------------------------
    def acquire(self) -> None:
        """Take the run dir's lock (flock: the kernel drops it when the process dies, even by SIGKILL).

        Raises RunDirBusy naming the holder if another process has it. Creates the run dir if needed.
        """
        self.path.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 4096).decode(errors="replace").strip()
            os.close(fd)
            try:
                h = json.loads(holder)
                who = f"pid {h['pid']} on {h['host']}, started {h['started_at']}"
            except (json.JSONDecodeError, KeyError, TypeError):
                who = "another process"
            raise RunDirBusy(f"{self.path} is being trained by {who}; wait for it or stop it "
                             "(a run dir has one owner at a time)") from None
        holder = json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                             "started_at": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
        os.ftruncate(fd, 0)
        os.pwrite(fd, holder.encode() + b"\n", 0)
        self._lock_fd = fd

    def release(self) -> None:
        if self._lock_fd is not None:
            os.close(self._lock_fd)  # closing the descriptor drops the flock
            self._lock_fd = None

    # -- the config and the status -------------------------------------------------
    def stored_config(self) -> str | None:
        return self.config_path.read_text(encoding="utf-8") if self.config_path.exists() else None

    def check_readable(self) -> None:
        """Raise DamagedFile for the first file a launch reads back (config.yaml, status.json, provenance.json)
        that exists but does not parse, before anything is written."""
        import yaml

        checks = [
            (self.config_path, lambda t: isinstance(yaml.safe_load(t), dict),
             "restore it (the run's .hydra/config.yaml holds Hydra's copy) or move the run dir aside to start anew"),
            (self.status_path, lambda t: isinstance(json.loads(t), dict),
             "move it aside: the run then resumes from its checkpoint and writes a new one"),
            (self.provenance_path, lambda t: isinstance(json.loads(t).get("launches"), list),
             "restore it, or move it aside to record the launches from now on only"),
        ]
        for path, parses, todo in checks:
            if not path.exists():
                continue
            try:
                ok = parses(path.read_text(encoding="utf-8"))
                detail = "not the structure td3lab writes"
            except (ValueError, UnicodeDecodeError, AttributeError, yaml.YAMLError) as e:
                ok, detail = False, str(e)
            if not ok:
                raise DamagedFile(path, detail, todo)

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

    def _launches(self) -> list:
        if self.provenance_path.exists():
            try:
                return json.loads(self.provenance_path.read_text(encoding="utf-8"))["launches"]
            except (json.JSONDecodeError, KeyError, TypeError):
                pass
        return []

    def _write_launches(self, launches: list) -> None:
        data = (json.dumps({"launches": launches}, indent=2) + "\n").encode()
        atomic_write(self.provenance_path, lambda f: f.write(data))

    def record_launch(self, launch: dict) -> int:
        """Append this launch's provenance (code, libraries, machine) to provenance.json; returns its index there,
        for ``end_launch``."""
        launches = self._launches()
        self._write_launches([*launches, launch])
        return len(launches)

    def end_launch(self, index: int, ended: dict) -> None:
        """Add ``ended`` (what is known once a launch ends: its CPU seconds) to launch ``index``'s record. The lock
        holder alone appends launches, so the record at ``index`` is still this launch's."""
        launches = self._launches()
        if 0 <= index < len(launches) and isinstance(launches[index], dict):
            launches[index] = {**launches[index], **ended}
            self._write_launches(launches)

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
        for mirror in self.mirrors:
            mirror.scalars(mirror_tags(name, row), int(row["global_step"]))

    # -- TensorBoard and W&B: mirrors of the CSV rows (schema.mirror_tags), never read back by td3lab ---------

    def open_tensorboard(self, purge_after: int | None, label: str) -> None:
        from td3lab.tensorboard_mirror import TensorBoardMirror

        self.mirrors.append(TensorBoardMirror(self.path, purge_after, label))

    def clear_tensorboard(self) -> None:
        from td3lab import tensorboard_mirror

        tensorboard_mirror.clear(self.path)

    def open_wandb(self, config: dict[str, Any], study: str, name: str, seed: int) -> None:
        """A W&B run mirroring the rows from here on (td3lab.wandb_mirror: the same W&B run on a resume), the rows
        an earlier launch's W&B files miss logged first."""
        from td3lab.wandb_mirror import WandbMirror

        mirror = WandbMirror(self.path, config, study, name, seed)
        mirror.backfill(self.path)
        self.mirrors.append(mirror)

    def clear_wandb(self) -> None:
        """A fresh start: an earlier launch's W&B files (and its run id) never checkpointed, removed."""
        from td3lab.wandb_mirror import WANDB_DIR

        shutil.rmtree(self.path / WANDB_DIR, ignore_errors=True)
        (self.path / WANDB_RUN).unlink(missing_ok=True)

    @property
    def mirror_seconds(self) -> dict[str, float]:
        """Wall time in each mirror's calls (phase_times.json): tensorboard_s, wandb_s (and wandb_start_s)."""
        out = {"tensorboard_s": 0.0, "wandb_s": 0.0}
        for mirror in self.mirrors:
            out.update(mirror.timing())
        return out

    def log_speed(self, step: int, steps_per_s: float | None) -> None:
        if steps_per_s is not None:
            for mirror in self.mirrors:
                mirror.scalars({"time/steps_per_s": steps_per_s}, step)

    def sync_logs(self) -> dict[str, int]:
        for mirror in self.mirrors:
            mirror.flush()  # the events a checkpoint covers are on disk with it
        return {name: log.sync() for name, log in self.logs.items()}

    def close(self) -> None:
        for log in self.logs.values():
            try:
                log.close()
            except OSError:
                pass  # the rows that could not be flushed are past the checkpoint: a resume cuts them anyway
        self.logs.clear()
        for mirror in self.mirrors:
            try:
                mirror.close()
            except Exception:  # noqa: BLE001 - a mirror's failure to finish never fails the run it mirrors
                pass
        self.mirrors = []

    # -- checkpoints -----------------------------------------------------------------
    # torch is imported where checkpoints are written, so `td3lab status` and `td3lab report` start fast.
    # The state is serialized in memory first, so a full disk raises OSError (ENOSPC) from our own write,
    # not an opaque error from inside torch's writer; the file it would replace is untouched.
    def save_checkpoint(self, state: dict, path: Path | None = None) -> None:
        """Write a checkpoint atomically; the latest one rotates: the old latest becomes previous.pt."""
        import torch

        buf = io.BytesIO()
        torch.save(state, buf)
        data = buf.getbuffer()
        self.checkpoint_dir.mkdir(exist_ok=True)
        target = path or self.latest_path
        atomic_write(target, lambda f: f.write(data),
                     keep_old_as=self.previous_path if target == self.latest_path else None)

    def drop_previous_checkpoint(self) -> None:
        """A completed run keeps only its final checkpoint (the previous one holds a replay buffer)."""
        if self.previous_path.exists():
            self.previous_path.unlink()

    def load_checkpoint(self, path: Path | None = None) -> dict | None:
        import torch

        path = path or self.latest_path
        if not path.exists():
            return None
        return torch.load(path, map_location="cpu", weights_only=False)

    def load_resumable(self, check) -> tuple[dict | None, str | None]:
        """The newest checkpoint that loads and passes ``check``: latest.pt, else previous.pt.

        A latest.pt that does not load is set aside (renamed ``latest.pt.bad-<time>``, never deleted)
        and the returned note names both files. No checkpoint at all: (None, None). Checkpoints that all
        fail: NoLoadableCheckpoint with one line naming every file tried.
        """
        tried: list[str] = []
        note = None
        if not self.latest_path.exists() and self.previous_path.exists():
            aside = sorted(self.checkpoint_dir.glob(f"{self.latest_path.name}.bad-*"))
            note = (f"{aside[-1].name} was set aside earlier" if aside
                    else f"no {self.latest_path.name} (stopped between two renames)")
        for path in (self.latest_path, self.previous_path):
            if not path.exists():
                continue
            try:
                state = self.load_checkpoint(path)
                check(state)
            except Exception as e:  # torch raises many kinds for a torn or foreign file
                tried.append(f"{path} ({type(e).__name__}: {str(e).splitlines()[0][:120] if str(e) else ''})")
                if path == self.latest_path:
                    aside = path.with_name(f"{path.name}.bad-{time.strftime('%Y%m%dT%H%M%S')}")
                    os.replace(path, aside)
                    note = f"{path} does not load ({type(e).__name__}); set aside as {aside.name}"
                    tried[-1] += f", set aside as {aside.name}"
                continue
            if note is not None:
                note += f"; resumed from {path}"
            return state, note
        set_aside = sorted(self.checkpoint_dir.glob(f"{self.latest_path.name}.bad-*"))
        if not tried and set_aside:
            tried = [f"{p} (set aside earlier)" for p in set_aside]
        if tried:
            raise NoLoadableCheckpoint(
                "no checkpoint loads: tried " + "; ".join(tried) + ". Copy a good checkpoint to "
                f"{self.latest_path}, or remove {self.checkpoint_dir} and the CSVs to start the run again")
        return None, None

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
