"""td3lab.analysis.load: run dirs written by hand into tables: the configurations (an override, a key sweep, a run
older than a switch), run states, errors, torn lines, a run read twice, configs of two versions, the sweep's
order."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import pytest
from helpers import fake_run, report_of

from td3lab.analysis import AnalysisError, load_runs


def test_a_run_made_before_a_switch_existed_pools_with_its_default_and_never_with_the_switch_on(tmp_path):
    """Stage 1's run dirs predate train.update_every: read beside the seed study's loop (update_every=episode) in
    one tree, they are per-step runs, labelled apart, and pool with a per-step run that names the key."""
    from td3lab.analysis.load import load_runs

    root = tmp_path / "s"
    fake_run(root / "stage1", "baseline", 0, evals=[(1200, 10.0)])  # its config has no train.update_every
    for seed, schedule in ((1, "step"), (0, "episode"), (1, "episode")):
        d = fake_run(root / f"new_{schedule}", "baseline", seed, evals=[(1200, 20.0 + seed)])
        d.joinpath("config.yaml").write_text(d.joinpath("config.yaml").read_text() + f"  update_every: {schedule}\n")
    runs = load_runs(root).runs.set_index("run_dir")["configuration"].to_dict()
    by_dir = {str(Path(k).relative_to(root)): v for k, v in runs.items()}
    assert by_dir == {"stage1/baseline/seed_0": "baseline · train.update_every=step",
                      "new_step/baseline/seed_1": "baseline · train.update_every=step",
                      "new_episode/baseline/seed_0": "baseline · train.update_every=episode",
                      "new_episode/baseline/seed_1": "baseline · train.update_every=episode"}
    # Without the per-step run naming the key, the older run is still told apart (it once pooled, as 'baseline').
    import shutil

    shutil.rmtree(root / "new_step")
    labels = load_runs(root).runs.groupby("configuration")["seed"].apply(sorted).to_dict()
    assert labels == {"baseline · train.update_every=step": [0], "baseline · train.update_every=episode": [0, 1]}


def test_an_override_and_a_key_sweep_are_configurations(tmp_path):
    root = tmp_path / "s"
    for seed in (0, 1):
        fake_run(root, "small_tau", seed, evals=[(1200, 10.0 + seed)], tau=0.0005)
    for tau, score in ((0.005, 60.0), (0.002, 40.0), (0.001, 20.0)):
        fake_run(root, "baseline", 0, evals=[(1200, score)], tau=tau, sub=f"agent.tau={tau}")
    runs = load_runs(root)
    assert runs.varying == ["agent.tau"]  # seed, threads, checkpoint_every never make a configuration
    assert runs.configurations == ["baseline · agent.tau=0.001", "baseline · agent.tau=0.002",
                                   "baseline · agent.tau=0.005", "small_tau"]
    summary, _, _, out = report_of(root, tmp_path, figures=True)
    s = summary.set_index("configuration")
    assert s.loc["small_tau", "n"] == 2 and s.loc["small_tau", "iqm"] == 10.5  # small_tau keeps its plain label
    assert s.loc["baseline · agent.tau=0.002", "iqm"] == 40.0
    assert (out / "dose_response_baseline_agent.tau.png").exists()
    # No configuration is named exactly "baseline": the first baseline-named one is the reference.
    assert np.isnan(s.loc["baseline · agent.tau=0.001", "p_improve_vs_baseline"])
    assert s.loc["small_tau", "iqm_diff_vs_baseline"] == pytest.approx(10.5 - 20.0)


def test_a_running_run_whose_status_went_silent_is_stopped(tmp_path):
    root = tmp_path / "s"
    d = fake_run(root, "baseline", 0, evals=[(600, 1.0)], state="running")
    status = json.loads((d / "status.json").read_text())
    status["updated_at"] = (datetime.now(UTC) - timedelta(hours=1)).isoformat()
    (d / "status.json").write_text(json.dumps(status))
    fake_run(root, "baseline", 1, evals=[(600, 1.0)], state="running")
    gone = fake_run(root, "baseline", 2, evals=[(600, 1.0)], state="running")  # fresh status, but its process ended
    proc = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    (gone / ".lock").write_text(json.dumps({"pid": int(proc.stdout), "host": socket.gethostname(),
                                            "started_at": "then"}))
    alive = fake_run(root, "baseline", 3, evals=[(600, 1.0)], state="running")
    (alive / ".lock").write_text(json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "started_at": "now"}))
    states = load_runs(root).runs.set_index("seed")["state"].to_dict()
    assert states == {0: "stopped", 1: "running", 2: "stopped", 3: "running"}


def test_load_errors(tmp_path):
    with pytest.raises(AnalysisError, match="no td3lab runs"):
        load_runs(tmp_path)
    with pytest.raises(AnalysisError, match="does not exist"):
        load_runs(tmp_path / "missing")
    bad = fake_run(tmp_path, "baseline", 0, evals=[(1, 1.0)])
    (bad / "episodes.csv").write_bytes(b'episode,global_step\n1,2\n"unterminated,3,4,5\n')
    with pytest.raises(AnalysisError, match="cannot read"):
        load_runs(tmp_path)


def test_a_torn_last_line_is_dropped(tmp_path):
    d = fake_run(tmp_path, "baseline", 0, evals=[(600, 1.0)], state="running")
    with open(d / "evals.csv", "a") as f:
        f.write("1200,2,-7")
    assert load_runs(tmp_path).evals["eval_mean"].tolist() == [1.0]


def test_the_same_run_read_twice_counts_once(tmp_path):
    fake_run(tmp_path / "runs", "baseline", 0, evals=[(1200, 5.0)])
    fake_run(tmp_path / "results", "baseline", 0, evals=[(1200, 5.0)])
    runs = load_runs(tmp_path)
    assert len(runs.runs) == 1 and len(runs.duplicates) == 1 and len(runs.evals) == 1


def test_configs_of_two_td3lab_versions_load_together(tmp_path):
    """An older run's config lacks keys a newer one has (NaN in the table): loading and deduplicating work."""
    fake_run(tmp_path, "baseline", 0, evals=[(1200, 5.0)])
    newer = fake_run(tmp_path, "baseline", 1, evals=[(1200, 7.0)])
    (newer / "config.yaml").write_text((newer / "config.yaml").read_text() + "  time_phases: false\n")
    runs = load_runs(tmp_path)
    assert len(runs.runs) == 2 and runs.configurations == ["baseline"]


def test_evals_of_two_td3lab_versions_load_together(tmp_path):
    """Every shipped run predates evals.csv's eval_at_bounds: read beside a run that has it, its rows have NaN
    there, and the report is written from both."""
    fake_run(tmp_path / "s", "baseline", 0, evals=[(600, 5.0), (1200, 6.0)])
    newer = fake_run(tmp_path / "s", "baseline", 1, evals=[(600, 7.0), (1200, 8.0)])
    lines = (newer / "evals.csv").read_text().splitlines()
    (newer / "evals.csv").write_text("\n".join([lines[0] + ",eval_at_bounds", lines[1] + ",0.25",
                                                 lines[2] + ",1.0"]) + "\n")
    evals = load_runs(tmp_path / "s").evals.set_index(["seed", "global_step"])["eval_at_bounds"]
    assert evals[(0, 600)] != evals[(0, 600)] and evals[(0, 1200)] != evals[(0, 1200)]  # NaN: not recorded
    assert evals[(1, 600)] == 0.25 and evals[(1, 1200)] == 1.0
    summary, _, _, _ = report_of(tmp_path / "s", tmp_path)
    assert summary["n"].tolist() == [2]

def test_configurations_no_sweep_lists_come_after_every_listed_one(tmp_path):
    """A study's order is its sweep's (baseline first); runs of names its multirun.yaml does not list, such as rows
    trained later by another sweep, follow all of them, by name (the sweep's own baseline is not counted twice)."""
    study = tmp_path / "s"
    for name in ("omega", "policy_delay_3", "alpha", "zeta", "baseline"):
        fake_run(study, name, 0, evals=[(600, -200.0), (1200, -150.0)])
    (study / "multirun.yaml").write_text(
        "hydra:\n  sweeper:\n    params:\n      ablation: baseline,zeta,policy_delay_3\n      seed: range(1)\n")
    assert load_runs(study).order == ["baseline", "zeta", "policy_delay_3", "alpha", "omega"]


def test_a_selection_of_runs_keeps_what_the_study_says_of_itself(tmp_path):
    """Runs.where (and env, which goes through it) selects runs and their logs; the study's own facts stay: its
    order, its sweep's list (swept, a name with no run here included) and the run dirs read twice."""
    study = tmp_path / "s"
    for name in ("baseline", "small_tau"):
        fake_run(study, name, 0, evals=[(600, -200.0), (1200, -150.0)])
    fake_run(study / "copy", "baseline", 0, evals=[(600, -200.0), (1200, -150.0)])
    (study / "multirun.yaml").write_text(
        "hydra:\n  sweeper:\n    params:\n      ablation: baseline,small_tau,no_target_noise\n      seed: range(1)\n")
    runs = load_runs(study)
    picked = runs.where(runs.runs["configuration"] == "small_tau")
    assert picked.runs["configuration"].tolist() == ["small_tau"]
    assert set(picked.evals["configuration"]) == {"small_tau"}
    assert picked.swept == runs.swept == ["baseline", "small_tau", "no_target_noise"]
    assert picked.duplicates == runs.duplicates and len(runs.duplicates) == 1
    assert runs.env("Pendulum-v1").swept == runs.swept
