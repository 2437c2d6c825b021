"""Sweeps on the real engines: a single-node Slurm cluster and a Ray head, brought up on 127.0.0.1 by
``make test-cluster`` (tests/cluster.py). Without them (``make test`` on a laptop) every test here skips.

Each sweep is two Pendulum runs of 4,000 steps; every one is compared with the same two runs under the joblib
launcher: the same run dirs, and CSVs equal apart from ``wall_s``.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import TINY, TRAIN, logs_of, run_cli, wait_until

SLURM = os.environ.get("TD3LAB_CLUSTER_SLURM") == "1"
RAY = os.environ.get("TD3LAB_CLUSTER_RAY") == "1"
needs_slurm = pytest.mark.skipif(not SLURM, reason="no Slurm cluster: make test-cluster brings one up on 127.0.0.1 "
                                                   "(Debian's slurm-wlm and munge, installed as root)")
needs_ray = pytest.mark.skipif(not RAY, reason="no Ray head: make test-cluster brings one up on 127.0.0.1 "
                                               "(pip install -e '.[ray]')")

SWEEP = ["+sweep=quick", "ablation=baseline", "seed=0,1", *TINY, "train.total_steps=4000",
         "train.checkpoint_every=600"]
SLURM_ARGS = [*SWEEP, "hydra/launcher=slurm", "hydra.launcher.partition=debug", "hydra.launcher.mem_gb=1"]
RAY_ARGS = [*SWEEP, "hydra/launcher=ray"]


def run_dir(cwd: Path, seed: int) -> Path:
    """runs/quick/baseline/<overrides>/seed_<seed>, once Hydra has made it (a path that does not exist before)."""
    return next((cwd / "runs" / "quick").glob(f"baseline/*/seed_{seed}"), cwd / "not yet")


def run_dirs(cwd: Path) -> dict[int, Path]:
    return {seed: run_dir(cwd, seed) for seed in (0, 1)}


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> dict:
    """The two runs under the joblib launcher: their run dirs' files and their CSVs."""
    cwd = tmp_path_factory.mktemp("joblib")
    result = run_cli([*SWEEP, "hydra.launcher.n_jobs=2"], cwd=cwd)
    assert result.returncode == 0, result.stdout + result.stderr
    return snapshot(cwd)


def snapshot(cwd: Path) -> dict:
    return {seed: {"files": sorted(str(p.relative_to(d)) for p in d.rglob("*") if p.is_file() and
                                   p.suffix in (".csv", ".json", ".yaml")),
                   "logs": logs_of(d), "path": d.relative_to(cwd)} for seed, d in run_dirs(cwd).items()}


def assert_same_as(reference: dict, cwd: Path) -> None:
    got = snapshot(cwd)
    for seed in (0, 1):
        assert got[seed]["path"] == reference[seed]["path"]
        assert got[seed]["files"] == reference[seed]["files"]
        for name, rows in reference[seed]["logs"].items():
            assert got[seed]["logs"][name] == rows, f"seed {seed}: {name}.csv differs from the joblib launcher's"


def status(run_dir: Path) -> dict:
    try:
        return json.loads((run_dir / "status.json").read_text())
    except (OSError, json.JSONDecodeError):
        return {}


def mid_run(cwd: Path, seed: int) -> bool:
    """Past its first checkpoint (600 of 4,000 steps) and still training: the moment a cluster interrupts it here."""
    d = run_dir(cwd, seed)
    return (d / "checkpoints" / "latest.pt").exists() and status(d).get("state") == "running"


def training_pid(run_dir: Path) -> int:
    """The process training in ``run_dir``: the holder its lock names (docs/rundir.md)."""
    return int(json.loads((run_dir / ".lock").read_text())["pid"])


def launch(args: list[str], cwd: Path) -> subprocess.Popen:
    return subprocess.Popen([TRAIN, *args], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)


def finish(proc: subprocess.Popen, timeout: float = 300) -> tuple[int, str]:
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate()
        pytest.fail(f"the sweep did not end within {timeout:.0f} s:\n{out}")
    return proc.returncode, out


def slurm_job_of(run_dir: Path) -> str:
    """The Slurm job id (``<array>_<task>``) of the job training in ``run_dir``, from its environment."""
    environ = Path(f"/proc/{training_pid(run_dir)}/environ").read_bytes().split(b"\0")
    env = dict(kv.decode().split("=", 1) for kv in environ if b"=" in kv)
    return f"{env['SLURM_ARRAY_JOB_ID']}_{env['SLURM_ARRAY_TASK_ID']}"


def job_logs(cwd: Path) -> str:
    """Every Slurm job's stdout and stderr of the quick sweep under ``cwd`` (submitit's log files), one text."""
    return "".join(p.read_text(errors="replace") for p in (cwd / "runs" / "quick" / ".submitit").rglob("*_log.*"))


def resumed(cwd: Path, seed: int) -> bool:
    return f"seed_{seed}{os.sep}checkpoints{os.sep}latest.pt at step" in job_logs(cwd)


def preempt_seed_1_mid_run(cwd: Path, reference: dict, command: list[str]) -> None:
    """Launch the Slurm sweep, run ``command`` + seed 1's job id once seed 1 is mid-run, and check the sweep
    ends with exit 0, both runs completed, seed 1 resumed from its checkpoint, and CSVs equal to joblib's."""
    proc = launch(SLURM_ARGS, cwd)
    wait_until(lambda: mid_run(cwd, 1), proc, timeout=240, poll_s=0.1)
    subprocess.run([*command, slurm_job_of(run_dir(cwd, 1))], check=True)
    code, out = finish(proc)
    assert code == 0, out
    assert "2 of 2 runs completed" in out
    assert resumed(cwd, 1), "the run resumed from its checkpoint"
    assert_same_as(reference, cwd)


# --- Slurm -----------------------------------------------------------------------------------------------------


@needs_slurm
def test_slurm_time_limit_signal_requeues_and_resumes_then_a_rerun_skips(tmp_path, reference):
    """Seed 1 gets the time-limit signal mid-run (USR2, what ``--signal=USR2@N`` sends before the limit): the run
    checkpoints, submitit requeues the job, and it resumes from its checkpoint. The sweep ends with exit 0, its run
    dirs and CSVs equal to joblib's. A rerun skips both runs and rewrites nothing."""
    preempt_seed_1_mid_run(tmp_path, reference, ["scancel", "--signal=USR2"])

    before = {p: p.stat().st_mtime_ns for d in run_dirs(tmp_path).values() for p in d.glob("*.csv")}
    again = run_cli(SLURM_ARGS, cwd=tmp_path)
    assert again.returncode == 0, again.stdout + again.stderr
    assert job_logs(tmp_path).count("already completed") == 2  # printed by the jobs, on the cluster
    assert {p: p.stat().st_mtime_ns for p in before} == before


@needs_slurm
def test_slurm_scontrol_requeue_is_a_preemption_the_sweep_waits_for(tmp_path, reference):
    """``scontrol requeue`` mid-run: Slurm sends SIGTERM, then requeues the job. The run checkpoints and its job
    ends without a result, so the sweep waits for the requeued job, which resumes: exit 0, CSVs equal to joblib's.
    (When the job returned instead, the sweep read it as finished, ended with the other run and exited 1, "1 of 2
    runs completed", while Slurm finished the requeued job on its own.)"""
    preempt_seed_1_mid_run(tmp_path, reference, ["scontrol", "requeue"])


@needs_slurm
def test_slurm_a_hard_killed_job_fails_the_sweep_in_bounded_time_and_resumes(tmp_path, reference):
    """``kill -9`` of a job's process: no result file, and without accounting ``sacct`` knows nothing. The sweep
    ends within a bounded time (the launcher's poll and grace, not forever), names the run, exits 1; the same
    command then resumes it from its checkpoint."""
    proc = launch(SLURM_ARGS, tmp_path)
    wait_until(lambda: mid_run(tmp_path, 1), proc, timeout=240, poll_s=0.1)
    os.kill(training_pid(run_dir(tmp_path, 1)), signal.SIGKILL)
    killed_at = time.monotonic()
    code, out = finish(proc, timeout=240)
    assert code == 1, out
    assert time.monotonic() - killed_at < 180
    assert "ended FAILED without a result" in out
    assert "1 of 2 runs completed" in out
    assert "left no record" in out and "seed=1" in out.split("sweep failed:")[1]

    again = run_cli(SLURM_ARGS, cwd=tmp_path)
    assert again.returncode == 0, again.stdout + again.stderr
    assert resumed(tmp_path, 1)
    assert_same_as(reference, tmp_path)


# --- Ray -------------------------------------------------------------------------------------------------------


@needs_ray
def test_ray_sweep_lands_in_the_sweep_dir_and_a_killed_worker_fails_it_then_resumes(tmp_path, reference):
    """``hydra/launcher=ray`` on the running cluster (``address: auto``, here through RAY_ADDRESS). The runs land in
    the sweep dir although Ray's workers start in their own directory. A worker killed mid-run fails the sweep
    (exit 1, the run named); the same command skips the completed run and resumes the other: CSVs equal to
    joblib's."""
    proc = launch(RAY_ARGS, tmp_path)
    wait_until(lambda: mid_run(tmp_path, 1), proc, timeout=240, poll_s=0.1)
    os.kill(training_pid(run_dir(tmp_path, 1)), signal.SIGKILL)
    code, out = finish(proc, timeout=240)
    assert code == 1, out
    assert "ended without a result" in out and "1 of 2 runs completed" in out
    assert "left no record" in out

    again = run_cli(RAY_ARGS, cwd=tmp_path)
    assert again.returncode == 0, again.stdout + again.stderr
    assert "already completed" in again.stdout
    assert f"seed_1{os.sep}checkpoints{os.sep}latest.pt at step" in again.stdout + again.stderr
    assert_same_as(reference, tmp_path)


@needs_ray
def test_ray_extra_installs_cleanly():
    """``pip install -e '.[ray]'`` beside the other extras leaves pip's dependency check clean."""
    check = subprocess.run([sys.executable, "-m", "pip", "check"], capture_output=True, text=True)
    assert check.returncode == 0, check.stdout + check.stderr
    assert shutil.which("ray", path=str(Path(sys.executable).parent))


def test_the_docs_give_the_command_these_tests_run():
    """docs/studies.md's "From two cores to a cluster" shows the sweep these tests launch, word for word."""
    from helpers import REPO

    assert " ".join(["td3lab-train", *SLURM_ARGS]) in (REPO / "docs" / "studies.md").read_text()
