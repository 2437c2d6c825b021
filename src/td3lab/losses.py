"""The loss rows: the updates' losses summed on the device between two rows of losses.csv, one host sync a row."""

from __future__ import annotations

import numpy as np
import torch


class TrainingDiverged(RuntimeError):
    """A loss became non-finite."""


class LossWindow:
    """Sums and counts of ``critic_loss``, ``actor_loss`` and ``q_mean`` since the last loss row."""

    KEYS = ("critic_loss", "actor_loss", "q_mean")

    def __init__(self, device: torch.device) -> None:
        self.device = device
        self.reset()

    def reset(self) -> None:
        zero = torch.zeros((), device=self.device)
        self.sums = {k: zero.clone() for k in self.KEYS}
        self.counts = dict.fromkeys(self.KEYS, 0)

    def add(self, out: dict[str, torch.Tensor]) -> None:
        """One update's losses (``actor_loss`` only on the updates that moved the actor), without a host sync."""
        for key, value in out.items():
            self.sums[key] += value
            self.counts[key] += 1

    def means(self) -> dict[str, float | None]:
        """Each loss's mean over the window (None where no update had it): one host sync."""
        return {k: (float(self.sums[k]) / n if n else None) for k, n in self.counts.items()}

    @staticmethod
    def check_finite(means: dict[str, float | None], global_step: int, first: int, last: int) -> None:
        """TrainingDiverged naming the first loss whose mean over updates ``first``..``last`` is not finite."""
        for key, value in means.items():
            if value is not None and not np.isfinite(value):
                raise TrainingDiverged(f"{key} became {value} at global_step {global_step} (the mean over updates "
                                       f"{first}..{last})")

    def state_dict(self) -> dict:
        """The checkpoint's loss_window and loss_counts: a resume goes on with the row it was summing."""
        return {"loss_window": {k: v.clone() for k, v in self.sums.items()}, "loss_counts": dict(self.counts)}

    def load_state_dict(self, loop: dict) -> None:
        self.sums = {k: v.to(self.device) for k, v in loop["loss_window"].items()}
        self.counts = dict(loop["loss_counts"])
