"""Run-directory writes that must survive a crash."""

from __future__ import annotations

import pytest
import torch

from td3lab import schema
from td3lab.rundir import RunDir


def test_crash_during_checkpoint_save_keeps_the_previous_one(tmp_path, monkeypatch):
    rd = RunDir(tmp_path)
    rd.save_checkpoint({"global_step": 100, "weights": torch.arange(5.0)})

    def torn_save(obj, f):
        f.write(b"half a checkpoint")
        raise OSError("disk full")

    monkeypatch.setattr(torch, "save", torn_save)
    with pytest.raises(OSError, match="disk full"):
        rd.save_checkpoint({"global_step": 200})
    monkeypatch.undo()
    state = rd.load_checkpoint()
    assert state["global_step"] == 100 and torch.equal(state["weights"], torch.arange(5.0))
    assert [p.name for p in rd.checkpoint_dir.iterdir()] == ["latest.pt"]  # no temp file left


def test_open_logs_cuts_back_to_the_checkpointed_length_and_drops_a_torn_line(tmp_path):
    rd = RunDir(tmp_path)
    rd.open_logs(None)
    rd.log("episodes", {"episode": 1, "global_step": 10, "return": 1.5, "length": 10, "terminated": 0})
    offsets = rd.sync_logs()
    rd.log("episodes", {"episode": 2, "global_step": 20, "return": 2.5, "length": 10, "terminated": 1})
    rd.close()
    with open(tmp_path / "episodes.csv", "a") as f:
        f.write("3,2")  # torn
    rd.open_logs(offsets)
    rd.log("episodes", {"episode": 2, "global_step": 21, "return": 0.5, "length": 11, "terminated": 0})
    rd.close()
    assert (tmp_path / "episodes.csv").read_text().splitlines() == [
        "episode,global_step,return,length,terminated,wall_s",
        "1,10,1.5,10,0,",
        "2,21,0.5,11,0,",
    ]


def test_status_is_replaced_whole(tmp_path):
    rd = RunDir(tmp_path)
    rd.write_status({"state": "running", "global_step": 1})
    rd.write_status({"state": "completed", "global_step": 2})
    assert rd.read_status() == {"state": "completed", "global_step": 2}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["status.json"]


def test_sweep_ablations_reads_a_sweeps_order_and_nothing_else(tmp_path):
    """One reader of multirun.yaml serves both `td3lab ship` and the analysis: the names in order, spaces dropped;
    [] for a sweep over seeds only, a file that is not YAML, or none at all."""
    path = tmp_path / schema.MULTIRUN
    path.write_text("hydra:\n  sweeper:\n    params:\n      ablation: baseline, small_tau,policy_delay_1\n"
                    "      seed: range(3)\n")
    assert schema.sweep_ablations(path) == ["baseline", "small_tau", "policy_delay_1"]
    path.write_text("hydra:\n  sweeper:\n    params:\n      seed: range(3)\n")
    assert schema.sweep_ablations(path) == []
    path.write_text("hydra: [unclosed\n")
    assert schema.sweep_ablations(path) == []
    assert schema.sweep_ablations(tmp_path / "missing.yaml") == []
