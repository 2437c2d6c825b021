"""Weights & Biases beside the CSVs (``train.wandb=true``, the wandb extra): the same rows as TensorBoard, plus the
resolved config, never read back by training or analysis.

- Offline, into ``<run dir>/wandb/``, unless the user is logged in (WANDB_API_KEY, or ``wandb login``'s entry in
  ~/.netrc) or WANDB_MODE says otherwise; ``wandb sync <run dir>/wandb/offline-run-*`` uploads it later.
- Project ``td3lab-<study>``, group the configuration's name, run name ``<name> seed <k>``.
- The W&B run id is kept in the run dir (``wandb.json``): a resume continues the same W&B run. Rows a killed launch
  already logged past the checkpoint come again, bit for bit, after the resume; each launch logs only the steps
  past the last one any earlier launch of the run wrote (read from their own .wandb files), so nothing is logged
  twice.
"""

from __future__ import annotations

import csv
import json
import os
import struct
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from td3lab import schema

WANDB_DIR = "wandb"


def mode() -> str:
    """offline unless the user is logged in; WANDB_MODE, where set, decides."""
    if os.environ.get("WANDB_MODE"):
        return os.environ["WANDB_MODE"]
    if os.environ.get("WANDB_API_KEY"):
        return "online"
    netrc = Path(os.environ.get("NETRC", Path.home() / ".netrc"))
    try:
        return "online" if "api.wandb.ai" in netrc.read_text() else "offline"
    except OSError:
        return "offline"


def records(path: str | Path) -> Iterator[bytes]:
    """The raw records of a .wandb file (W&B's transaction log: LevelDB's log format, 32 KiB blocks, after a
    7-byte header ":W&B" + magic + version); each a serialised wandb_internal_pb2.Record."""
    data = Path(path).read_bytes()
    if data[:4] != b":W&B":
        raise ValueError(f"{path}: not a .wandb file")
    pos, block, pending = 7, 32768, b""
    while pos + 7 <= len(data):
        left = block - pos % block
        if left < 7:  # a block's tail too short for a header is padding
            pos += left
            continue
        _crc, length, kind = struct.unpack("<IHB", data[pos:pos + 7])
        if kind == 0:  # zero padding to the block's end
            pos += left
            continue
        if pos + 7 + length > len(data):  # a record torn by a kill: the file ends before it does
            return
        chunk, pos = data[pos + 7:pos + 7 + length], pos + 7 + length
        if kind == 1:  # full
            yield chunk
        elif kind == 2:  # first
            pending = chunk
        elif kind == 3:  # middle
            pending += chunk
        elif kind == 4:  # last
            yield pending + chunk


def run_files(run_dir: str | Path, run_id: str | None = None) -> list[Path]:
    """The .wandb file of each launch (offline-run-<time>-<id>/, or run-<time>-<id>/ when online), oldest first;
    W&B's latest-run link to one of them is not counted again."""
    return sorted(p for p in Path(run_dir, WANDB_DIR).glob(f"*run-*-{run_id or '*'}/run-*.wandb")
                  if not p.parent.is_symlink())


def _records_of(run_dir: str | Path, run_id: str | None, kind: str) -> Iterator:
    """The parsed records of one kind (history, run, ...) in the run's W&B files, launch after launch."""
    from wandb.proto import wandb_internal_pb2

    for path in run_files(run_dir, run_id):
        for raw in records(path):
            rec = wandb_internal_pb2.Record()
            rec.ParseFromString(raw)
            if rec.WhichOneof("record_type") == kind:
                yield rec


def history(run_dir: str | Path, run_id: str | None = None) -> list[dict[str, Any]]:
    """Every history row the run's W&B files hold, launch after launch (``_step`` is td3lab's global step)."""
    return [{(i.key or "/".join(i.nested_key)): json.loads(i.value_json) for i in rec.history.item}
            for rec in _records_of(run_dir, run_id, "history")]


class WandbMirror:
    """One launch's W&B run: the rows of RunDir.log, by schema.MIRROR_SCALARS, at step = the row's global step (a
    mirror like tensorboard_mirror.TensorBoardMirror)."""

    def __init__(self, run_dir: Path, config: dict[str, Any], study: str, name: str, seed: int) -> None:
        import wandb

        self.seconds = 0.0  # wall time spent logging (its cost a step, measured); starting it apart
        t0 = time.perf_counter()
        record = run_dir / schema.WANDB_RUN
        if record.exists():
            meta = json.loads(record.read_text())
        else:
            meta = {"id": uuid.uuid4().hex[:12], "project": f"td3lab-{study}", "group": name}
            record.write_text(json.dumps(meta, indent=2) + "\n")
        self.id = meta["id"]
        done = [row["_step"] for row in history(run_dir, self.id) if "_step" in row]
        self.logged_to = max(done) if done else -1  # steps at or below it: an earlier launch logged them
        (run_dir / WANDB_DIR).mkdir(exist_ok=True)
        self.run = wandb.init(id=self.id, project=meta["project"], group=meta["group"], name=f"{name} seed {seed}",
                              dir=str(run_dir), mode=mode(), resume="allow", config=config,
                              settings=wandb.Settings(silent=True, console="off"))
        self.start_seconds = time.perf_counter() - t0

    def backfill(self, run_dir: Path) -> None:
        """On a resume, the CSV rows (cut at the checkpoint) that no earlier launch's W&B files hold, logged first:
        a killed launch can take W&B's unwritten records with it, and the CSVs are the record."""
        rows: dict[int, dict[str, float]] = {}
        for log in schema.MIRROR_SCALARS:
            path = run_dir / f"{log}.csv"
            if not path.exists():
                continue
            with open(path, newline="") as f:
                for row in csv.DictReader(f):
                    values = {k: (float(v) if v not in ("", None) else None) for k, v in row.items()}
                    rows.setdefault(int(values["global_step"]), {}).update(schema.mirror_tags(log, values))
        for step in sorted(rows):
            self.scalars(rows[step], step)

    def scalars(self, tags: dict[str, float], step: int) -> None:
        if step <= self.logged_to:
            return
        t0 = time.perf_counter()
        self.run.log(tags, step=step)
        self.seconds += time.perf_counter() - t0

    def flush(self) -> None:
        pass  # W&B writes its records itself; the CSVs are what a checkpoint covers

    def close(self) -> None:
        self.run.finish()

    def timing(self) -> dict[str, float]:
        """Wall time in W&B calls: logging (its cost a step) and starting the W&B run (once a launch)."""
        return {"wandb_s": self.seconds, "wandb_start_s": self.start_seconds}
