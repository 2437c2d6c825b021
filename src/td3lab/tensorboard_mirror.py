"""The TensorBoard mirror: a run's CSV rows as event files in its run dir (train.tensorboard), never read back.

A mirror (this one, and wandb_mirror.WandbMirror) takes each row RunDir.log writes, as the tags of
schema.mirror_tags at the row's global step, and says how long it took: ``scalars``, ``flush``, ``close``,
``timing``.
"""

from __future__ import annotations

import time
from pathlib import Path

from td3lab.schema import TB_PREFIX


class TensorBoardMirror:
    """Event files in the run dir; on a resume, every event past ``purge_after`` (the checkpoint's step, whose own
    rows were logged before it was taken) is purged, so the curves equal an uninterrupted run's."""

    def __init__(self, run_dir: Path, purge_after: int | None, label: str) -> None:
        from torch.utils.tensorboard import SummaryWriter

        self.seconds = 0.0  # wall time spent in TensorBoard calls (its cost, measured)
        t0 = time.perf_counter()
        self.writer = SummaryWriter(log_dir=str(run_dir), purge_step=None if purge_after is None else purge_after + 1,
                                    flush_secs=30)
        if purge_after is None:
            self.writer.add_text("run", label, 0)
        self.seconds += time.perf_counter() - t0

    def scalars(self, tags: dict[str, float], step: int) -> None:
        t0 = time.perf_counter()
        for tag, value in tags.items():
            self.writer.add_scalar(tag, value, step)
        self.seconds += time.perf_counter() - t0

    def flush(self) -> None:
        self.writer.flush()  # the events a checkpoint covers are on disk with it

    def close(self) -> None:
        self.writer.close()

    def timing(self) -> dict[str, float]:
        return {"tensorboard_s": self.seconds}


def clear(run_dir: Path) -> None:
    """A fresh start: events of an earlier launch that never checkpointed are derived data, removed."""
    for p in run_dir.glob(f"{TB_PREFIX}*"):
        p.unlink()
