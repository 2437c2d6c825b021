"""The loss rows (losses.py): sums on the device, means by hand, and a non-finite loss that stops the run."""

from __future__ import annotations

import csv
import json

import pytest
import torch
from helpers import TINY, compose_cfg

from td3lab import train
from td3lab.losses import LossWindow, TrainingDiverged
from td3lab.td3_fast import FastTD3


def test_the_window_averages_each_loss_over_the_updates_that_had_it():
    w = LossWindow(torch.device("cpu"))
    w.add({"critic_loss": torch.tensor(1.0), "q_mean": torch.tensor(4.0)})
    w.add({"critic_loss": torch.tensor(2.0), "q_mean": torch.tensor(5.0), "actor_loss": torch.tensor(-3.0)})
    w.add({"critic_loss": torch.tensor(6.0), "q_mean": torch.tensor(6.0)})
    assert w.means() == {"critic_loss": 3.0, "actor_loss": -3.0, "q_mean": 5.0}
    restored = LossWindow(torch.device("cpu"))
    restored.load_state_dict(w.state_dict())
    assert restored.means() == w.means()
    w.reset()
    assert w.means() == {"critic_loss": None, "actor_loss": None, "q_mean": None}


def test_a_non_finite_mean_is_named_with_its_updates():
    with pytest.raises(TrainingDiverged, match=r"actor_loss became nan at global_step 700 \(the mean over updates "
                                               r"101..200\)"):
        LossWindow.check_finite({"critic_loss": 1.0, "actor_loss": float("nan"), "q_mean": None}, 700, 101, 200)
    LossWindow.check_finite({"critic_loss": 1.0, "actor_loss": None, "q_mean": -2.0}, 700, 101, 200)


def test_a_diverged_run_writes_its_last_row_then_fails_naming_the_loss(tmp_path, monkeypatch):
    """From the 150th update on the critic loss is inf: the row of updates 101..200 is written with it, then the run
    stops failed, its status naming the loss."""
    real = FastTD3.update

    def update(self, batch, policy_due):
        out = real(self, batch, policy_due)
        if self.updates >= 150:
            out["critic_loss"] = torch.tensor(float("inf"))
        return out

    monkeypatch.setattr(FastTD3, "update", update)
    cfg = compose_cfg(["env=pendulum", *TINY, "train.total_steps=1000"])  # 200 warm-up steps, a row every 100
    with pytest.raises(TrainingDiverged, match="critic_loss became inf"):
        train.run(cfg, tmp_path)
    with open(tmp_path / "losses.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["updates"] for r in rows] == ["100", "200"] and rows[-1]["critic_loss"] == "inf"
    status = json.loads((tmp_path / "status.json").read_text())
    assert (status["state"], status["error"]) == (  # the error's type, then its message
        "failed", "TrainingDiverged: critic_loss became inf at global_step 400 (the mean over updates 101..200)")
