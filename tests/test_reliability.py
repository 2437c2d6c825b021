"""Faults a run dir must survive: a second launch, a torn or unloadable checkpoint, a full disk, SIGTERM,
and a run dir that cannot be created. Each ends in one line, an exit code, and a run that resumes exactly."""

from __future__ import annotations

import errno
import json
import os
import re
import shutil
import signal
import subprocess
import uuid
from datetime import datetime, timedelta
from pathlib import Path

import pytest
from helpers import TINY, TRAIN, compose_cfg, logs_of, run_cli, wait_until

from td3lab import train
from td3lab.config import ConfigError
from td3lab.loop import Trainer
from td3lab.rundir import NoLoadableCheckpoint, RunDir, io_error_message
from td3lab.signals import Stopped

ARGS = ["env=pendulum", *TINY, "train.total_steps=3000"]


def _status(run_dir: Path) -> dict:
    return json.loads((run_dir / "status.json").read_text())


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """The uninterrupted run every faulted run must equal, with the checkpoint schedule the faulted ones use."""
    run_dir = tmp_path_factory.mktemp("reference") / "run"
    assert run_cli([*ARGS, "train.checkpoint_every=400", f"hydra.run.dir={run_dir}"], cwd=run_dir.parent,
                   ).returncode == 0
    return run_dir


def test_a_second_launch_into_a_running_run_dir_is_refused(tmp_cwd, reference):
    run_dir = tmp_cwd / "run"
    args = [*ARGS, "train.checkpoint_every=400", f"hydra.run.dir={run_dir}"]
    first = subprocess.Popen([TRAIN, *args], cwd=tmp_cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_until(lambda: (run_dir / "status.json").exists(), first)
    first.send_signal(signal.SIGSTOP)  # frozen mid-run, its lock held: the second launch cannot race past it
    try:
        second = run_cli(args, cwd=tmp_cwd)
    finally:
        first.send_signal(signal.SIGCONT)
    assert second.returncode == 2
    (line,) = second.stderr.strip().splitlines()
    assert str(run_dir) in line and f"pid {first.pid}" in line and "started" in line
    first.communicate(timeout=300)
    assert first.returncode == 0
    assert logs_of(run_dir) == logs_of(reference)  # the first run's files are its own, untouched
    assert _status(run_dir)["state"] == "completed"


def test_a_sigkilled_owner_leaves_no_stale_lock(tmp_cwd, reference):
    run_dir = tmp_cwd / "run"
    args = [*ARGS, "train.checkpoint_every=400", f"hydra.run.dir={run_dir}"]
    proc = subprocess.Popen([TRAIN, *args], cwd=tmp_cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wait_until(lambda: (run_dir / "checkpoints" / "latest.pt").exists(), proc)
    proc.kill()
    proc.wait()
    result = run_cli(args, cwd=tmp_cwd)
    assert result.returncode == 0, result.stderr
    assert logs_of(run_dir) == logs_of(reference)


def test_a_torn_latest_checkpoint_resumes_from_the_previous_one(tmp_cwd, reference):
    run_dir = tmp_cwd / "run"
    args = [*ARGS, "train.checkpoint_every=400", f"hydra.run.dir={run_dir}"]
    proc = subprocess.Popen([TRAIN, *args], cwd=tmp_cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ckpt = run_dir / "checkpoints"
    wait_until(lambda: (ckpt / "previous.pt").exists() and _status(run_dir)["global_step"] >= 1300, proc)
    proc.kill()
    proc.wait()
    with open(ckpt / "latest.pt", "r+b") as f:
        f.truncate(1000)
    result = run_cli(args, cwd=tmp_cwd)
    assert result.returncode == 0, result.stderr
    assert "latest.pt does not load" in result.stderr and "resumed from" in result.stderr
    assert f"resumed from {ckpt / 'previous.pt'}" in result.stderr
    aside = list(ckpt.glob("latest.pt.bad-*"))
    assert len(aside) == 1 and aside[0].stat().st_size == 1000  # set aside, not deleted
    assert logs_of(run_dir) == logs_of(reference)
    assert not (ckpt / "previous.pt").exists()  # completed: no second copy of a buffer left behind


def test_no_loadable_checkpoint_is_one_line_exit_1_and_status_failed(tmp_cwd):
    run_dir = tmp_cwd / "run"
    args = [*ARGS, "train.total_steps=1000", "train.checkpoint_every=400", f"hydra.run.dir={run_dir}"]
    proc = subprocess.Popen([TRAIN, *args], cwd=tmp_cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wait_until(lambda: (run_dir / "checkpoints" / "previous.pt").exists(), proc)
    proc.kill()
    proc.wait()
    for name in ("latest.pt", "previous.pt"):
        (run_dir / "checkpoints" / name).write_bytes(b"not a checkpoint")
    result = run_cli(args, cwd=tmp_cwd)
    assert result.returncode == 1
    assert "Traceback" not in result.stderr
    (line,) = [ln for ln in result.stderr.splitlines() if "td3lab-train" in ln]
    assert "latest.pt" in line and "previous.pt" in line and "Copy a good checkpoint" in line
    status = _status(run_dir)
    assert status["state"] == "failed" and "no checkpoint loads" in status["error"]


def test_a_full_disk_is_one_line_and_the_run_resumes_when_space_returns(tmp_path, monkeypatch, reference):
    """ENOSPC on the third checkpoint (simulated at the write, where a full disk raises it)."""
    run_dir = tmp_path / "run"
    cfg = compose_cfg([*ARGS, "train.checkpoint_every=400"])
    real_save = RunDir.save_checkpoint
    calls = []

    def save_until_full(self, state, path=None):
        if path is None:
            calls.append(state["loop"]["global_step"])
            if len(calls) == 3:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self.latest_path))
        return real_save(self, state, path)

    monkeypatch.setattr(RunDir, "save_checkpoint", save_until_full)
    with pytest.raises(OSError) as info:
        train.run(cfg, run_dir)
    message = _status(run_dir)["error"]
    assert message == io_error_message(info.value, run_dir)
    assert "No space left on device" in message and "free space" in message and str(run_dir) in message
    monkeypatch.setattr(RunDir, "save_checkpoint", real_save)
    status, _ = train.run(cfg, run_dir)
    assert status["state"] == "completed"
    assert logs_of(run_dir) == logs_of(reference)


def test_a_real_full_disk_through_the_cli(tmp_path):
    """A 2 MB tmpfs as the run dir's filesystem, where the machine lets the test mount one (root)."""
    mnt = tmp_path / "small"
    mnt.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mnt)],
                                           capture_output=True).returncode != 0:
        pytest.skip("mounting a tmpfs needs root")
    try:
        run_dir = mnt / "run"
        result = run_cli(["env=pendulum", "train.total_steps=1000", "agent.start_steps=200",
                          "train.checkpoint_every=400", "train.eval_every=500", "train.eval_episodes=1",
                          f"hydra.run.dir={run_dir}"], cwd=tmp_path)
        assert result.returncode == 1
        assert "Traceback" not in result.stderr
        (line,) = [ln for ln in result.stderr.splitlines() if ln.startswith("td3lab-train")]
        assert "No space left on device" in line and "free space" in line and str(run_dir) in line
        assert json.loads((run_dir / "config.yaml").with_name("status.json").read_text())["state"] in (
            "failed", "running")
        # Space returns (the run dir moves to a roomy disk): the same command resumes and completes.
        roomy = tmp_path / "roomy"
        shutil.copytree(run_dir, roomy)
        result = run_cli(["env=pendulum", "train.total_steps=1000", "agent.start_steps=200",
                          "train.checkpoint_every=400", "train.eval_every=500", "train.eval_episodes=1",
                          f"hydra.run.dir={roomy}"], cwd=tmp_path)
        assert result.returncode == 0, result.stderr
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


def test_sigterm_checkpoints_at_the_episode_end_and_the_resume_repeats_nothing(tmp_cwd, reference):
    run_dir = tmp_cwd / "run"
    args = [*ARGS, "train.checkpoint_every=400", f"hydra.run.dir={run_dir}"]
    proc = subprocess.Popen([TRAIN, *args], cwd=tmp_cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_until(lambda: (run_dir / "status.json").exists() and _status(run_dir)["global_step"] >= 700, proc)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM
    status = _status(run_dir)
    assert status["state"] == "interrupted" and "SIGTERM" in status["error"]
    stopped_at = status["global_step"]
    assert stopped_at % 200 == 0  # an episode's end (Pendulum: 200 steps)
    assert f"stopped by SIGTERM at step {stopped_at}" in err
    result = run_cli(args, cwd=tmp_cwd)
    assert result.returncode == 0, result.stderr
    # Resumed from the very step it stopped at: no step is trained twice (a SIGKILL loses back to the checkpoint).
    assert f"at step {stopped_at}," in result.stderr
    assert logs_of(run_dir) == logs_of(reference)


def test_a_run_dir_that_cannot_be_created_is_one_line(tmp_cwd):
    result = run_cli(["env=pendulum", f"hydra.run.dir=/dev/null/{uuid.uuid4().hex}"], cwd=tmp_cwd)
    assert result.returncode == 1
    assert "Traceback" not in result.stderr
    (line,) = result.stderr.strip().splitlines()
    assert "/dev/null" in line and "Not a directory" in line and "choose another hydra.run.dir" in line


def test_a_signal_checkpoints_then_hands_over_to_the_handler_that_was_there(tmp_path, monkeypatch):
    """As under submitit, which installs its own USR2/TERM handlers to requeue: td3lab saves first, then calls it."""
    from td3lab.envs import EpisodeEnv

    calls: list[int] = []

    def submitit_like(signum, frame):
        calls.append(signum)

    previous = signal.signal(signal.SIGUSR1, submitit_like)
    real_step, steps = EpisodeEnv.step, []

    def step_then_signal(self, action):
        steps.append(1)
        if len(steps) == 450:  # mid-episode (Pendulum's episodes are 200 steps)
            os.kill(os.getpid(), signal.SIGUSR1)
        return real_step(self, action)

    monkeypatch.setattr(EpisodeEnv, "step", step_then_signal)
    try:
        with pytest.raises(Stopped) as info:
            train.run(compose_cfg([*ARGS, "train.total_steps=2000"]), tmp_path)
        assert calls == []  # not yet: the state is saved first
        status = _status(tmp_path)
        assert status["state"] == "interrupted" and status["global_step"] == 600  # the episode's end
        assert status["error"] == str(info.value) == ("stopped by SIGUSR1 at step 600 (checkpoint saved); run the "
                                                      "same command to resume")
        assert RunDir(tmp_path).load_checkpoint()["loop"]["global_step"] == 600
        info.value.hand_over()
        assert calls == [signal.SIGUSR1]
        assert signal.getsignal(signal.SIGUSR1) is submitit_like  # td3lab's own handler is gone again
    finally:
        signal.signal(signal.SIGUSR1, previous)


def test_a_damaged_only_checkpoint_keeps_failing_it_never_restarts_silently(tmp_path):
    run_dir = tmp_path / "run"
    cfg = compose_cfg([*ARGS, "train.total_steps=1000"])
    train.run(cfg, run_dir)  # completed: latest.pt alone (no previous.pt)
    before = {n: (run_dir / f"{n}.csv").read_bytes() for n in ("episodes", "evals", "losses")}
    status = _status(run_dir)
    (run_dir / "status.json").write_text(json.dumps({**status, "state": "running"}))  # as if killed at the end
    (run_dir / "checkpoints" / "latest.pt").write_bytes(b"torn")
    for _ in range(2):  # the second launch finds only the set-aside file: it must fail again, not start over
        with pytest.raises(NoLoadableCheckpoint, match="no checkpoint loads"):
            train.run(cfg, run_dir)
        after = _status(run_dir)
        assert after["state"] == "failed" and after["global_step"] == 1000  # the counters the run had
        assert "no checkpoint loads" in after["error"]  # the reason, in the status a reader sees
        stamped = datetime.fromisoformat(after["updated_at"])
        assert stamped.utcoffset() == timedelta(0) and stamped > datetime.fromisoformat(status["updated_at"])
        status = after  # the second failure stamps its own time
    assert {n: (run_dir / f"{n}.csv").read_bytes() for n in before} == before


def test_a_checkpoint_writes_its_status_at_once_inside_the_throttle(tmp_path, monkeypatch):
    """status.json is throttled (STATUS_EVERY_S) except where a checkpoint is written: a run killed right after one
    reads "running" at the checkpoint's step, the step it resumes from, and its latest.pt holds the replay buffer
    so far. Pendulum's episodes are 200 steps, so with checkpoint_every=200 a checkpoint falls at each episode's end
    (steps 200, 400 and 600 of 600; the final checkpoint after the last is written without the buffer)."""
    import torch

    import td3lab.loop

    monkeypatch.setattr(td3lab.loop, "STATUS_EVERY_S", float("inf"))  # only forced writes reach the file
    run_dir, seen = tmp_path / "run", []
    real = Trainer.checkpoint

    def checkpoint_then_read(self):
        real(self)
        buffer = torch.load(run_dir / "checkpoints" / "latest.pt", weights_only=False)["buffer"]
        seen.append((_status(run_dir)["state"], _status(run_dir)["global_step"], buffer["size"]))

    monkeypatch.setattr(Trainer, "checkpoint", checkpoint_then_read)
    status, _ = train.run(compose_cfg(["env=pendulum", *TINY, "train.total_steps=600",
                                       "train.checkpoint_every=200"]), run_dir)
    assert seen == [("running", 200, 200), ("running", 400, 400), ("running", 600, 600)]
    assert status["state"] == "completed" and _status(run_dir)["global_step"] == 600
    assert torch.load(run_dir / "checkpoints" / "latest.pt", weights_only=False)["buffer"] is None


def _killed_before_its_completed_status(cfg, run_dir, monkeypatch) -> None:
    """train.run killed (a KeyboardInterrupt) right after its final, buffer-less checkpoint, before it writes
    "completed"; the status writer restored after."""
    real = Trainer.write_status

    def die_on_completed(self, state, force=False, error=None):
        if state == "completed":
            raise KeyboardInterrupt
        return real(self, state, force, error)

    monkeypatch.setattr(Trainer, "write_status", die_on_completed)
    with pytest.raises(KeyboardInterrupt):
        train.run(cfg, run_dir)
    monkeypatch.setattr(Trainer, "write_status", real)


def test_a_run_killed_between_its_final_checkpoint_and_its_status_completes(tmp_path, monkeypatch, reference):
    run_dir = tmp_path / "run"
    cfg = compose_cfg([*ARGS, "train.checkpoint_every=400"])
    _killed_before_its_completed_status(cfg, run_dir, monkeypatch)
    assert RunDir(run_dir).load_checkpoint()["buffer"] is None
    status, already = train.run(cfg, run_dir)
    assert status["state"] == "completed" and not already and status["global_step"] == 3000
    assert logs_of(run_dir) == logs_of(reference)


def test_a_relaunch_after_a_final_checkpoint_without_its_status_completes_and_trains_nothing(tmp_path, monkeypatch):
    """The cheap twin of the test above (one 200-step episode, 50 updates, no reference run): the final
    checkpoint holds no replay buffer, and that is no error where its step budget is reached; the relaunch restores
    the loop's state from it, writes "completed" and no log row."""
    run_dir = tmp_path / "run"
    cfg = compose_cfg(["env=pendulum", *TINY, "agent.start_steps=150", "train.total_steps=200"])
    _killed_before_its_completed_status(cfg, run_dir, monkeypatch)
    assert RunDir(run_dir).load_checkpoint()["buffer"] is None
    assert (_status(run_dir)["state"], _status(run_dir)["error"]) == ("interrupted", "interrupted (resume by running "
                                                                      "the same command)")
    before = logs_of(run_dir)
    status, already = train.run(cfg, run_dir)
    assert (status["state"], status["global_step"], already) == ("completed", 200, False)
    assert logs_of(run_dir) == before


def test_the_final_checkpoint_keeps_the_replay_buffer_only_where_train_keep_buffer_asks(tmp_path):
    """A completed run's latest.pt: its 200 rows of replay buffer with train.keep_buffer=true (it may be extended),
    none without (the default): one 200-step episode each."""
    for keep, rows in ((True, 200), (False, None)):
        run_dir = tmp_path / str(keep)
        train.run(compose_cfg(["env=pendulum", *TINY, "agent.start_steps=150", "train.total_steps=200",
                               f"train.keep_buffer={str(keep).lower()}"]), run_dir)
        buffer = RunDir(run_dir).load_checkpoint()["buffer"]
        assert (buffer["size"] if buffer is not None else None) == rows, keep


def test_a_disk_error_in_the_loop_fails_the_run_with_one_line_naming_the_path_and_what_to_do(tmp_path, monkeypatch):
    """An OSError from the run dir (here ENOSPC writing the step-200 checkpoint, one 200-step episode in) ends the
    run: status.json reads failed, and its error is io_error_message's line, the file, the error and what to do."""
    run_dir = tmp_path / "run"

    def full(self, state, path=None):
        raise OSError(errno.ENOSPC, "No space left on device", str(self.latest_path))

    monkeypatch.setattr(RunDir, "save_checkpoint", full)
    with pytest.raises(OSError):
        train.run(compose_cfg(["env=pendulum", *TINY, "agent.start_steps=150", "train.total_steps=400",
                               "train.checkpoint_every=200"]), run_dir)
    latest = run_dir / "checkpoints" / "latest.pt"
    assert (_status(run_dir)["state"], _status(run_dir)["error"]) == (
        "failed", f"{latest}: No space left on device; free space on the filesystem of {run_dir} and run the same "
        "command to resume")


def test_an_extension_that_cannot_load_a_buffer_changes_nothing(tmp_path):
    run_dir = tmp_path / "run"
    train.run(compose_cfg([*ARGS, "train.total_steps=1000", "train.keep_buffer=true"]), run_dir)
    ckpt = run_dir / "checkpoints" / "latest.pt"
    state = RunDir(run_dir).load_checkpoint()
    RunDir(run_dir).save_checkpoint({**state, "buffer": None})  # as if resumed with keep_buffer=false at the end
    (run_dir / "checkpoints" / "previous.pt").unlink()
    files = {p.name: p.read_bytes() for p in run_dir.iterdir() if p.is_file() and p.name != ".lock"}
    with pytest.raises(ConfigError, match=re.escape(
            f"train.total_steps=2000 is not allowed: at most 1000: the run in {run_dir} completed without its "
            "replay buffer (only a run started with train.keep_buffer=true can be extended)")):
        train.run(compose_cfg([*ARGS, "train.total_steps=2000", "train.keep_buffer=true"]), run_dir)
    assert {p.name: p.read_bytes() for p in run_dir.iterdir() if p.is_file() and p.name != ".lock"} == files
    assert ckpt.exists()



def test_a_checkpoint_of_another_version_or_missing_a_part_is_named_and_nothing_resumes(tmp_path):
    """Trainer.check_checkpoint, through a resume: a latest.pt that is not a dict, one of another version and a
    previous.pt lacking parts each fail with what is wrong, in the one line that names every file tried."""
    import torch

    from td3lab.loop import CHECKPOINT_VERSION

    run_dir = tmp_path / "run"
    cfg = compose_cfg([*ARGS, "train.total_steps=1000"])
    train.run(cfg, run_dir)
    (run_dir / "status.json").write_text(json.dumps({**_status(run_dir), "state": "running"}))
    ckpt = run_dir / "checkpoints"
    for latest, reason in (([1, 2], f"not a td3lab checkpoint of version {CHECKPOINT_VERSION}"),
                           ({"version": CHECKPOINT_VERSION + 1}, f"not a td3lab checkpoint of version "
                                                                  f"{CHECKPOINT_VERSION}")):
        torch.save(latest, ckpt / "latest.pt")
        torch.save({"version": CHECKPOINT_VERSION, "agent": {}, "loop": {}}, ckpt / "previous.pt")
        with pytest.raises(NoLoadableCheckpoint) as e:
            train.run(cfg, run_dir)
        assert f"latest.pt (ValueError: {reason})" in str(e.value)
        assert "previous.pt (ValueError: checkpoint lacks ['buffer', 'csv_offsets', 'rng'])" in str(e.value)
        for aside in ckpt.glob("latest.pt.bad-*"):
            aside.unlink()

DAMAGE = {  # a file td3lab reads back, broken, and what its one line must say to do
    "config.yaml": (b"agent: [unclosed\n", "restore it (the run's .hydra/config.yaml"),
    "status.json": (b'{"state": "runn', "move it aside: the run then resumes from its checkpoint"),
    "provenance.json": (b"{not json", "restore it, or move it aside"),
}


@pytest.mark.parametrize("name", list(DAMAGE))
def test_a_damaged_file_is_named_in_one_line_and_nothing_is_overwritten(tmp_cwd, name):
    """A run, then one of its files damaged: the same command again exits 1 with one line naming the file and what
    to do; every file of the run dir keeps its bytes. The analysis names the file too."""
    run_dir = tmp_cwd / "run"
    args = ["env=pendulum", *TINY, "train.total_steps=800", "train.checkpoint_every=200", f"hydra.run.dir={run_dir}"]
    assert run_cli(args, cwd=tmp_cwd).returncode == 0
    data, todo = DAMAGE[name]
    (run_dir / name).write_bytes(data)
    before = {p: p.read_bytes() for p in run_dir.rglob("*") if p.is_file() and p.name != ".lock"}
    result = run_cli(args, cwd=tmp_cwd)
    assert result.returncode == 1, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"td3lab-train: {run_dir / name} does not parse (")
    assert todo in lines[0] and lines[0].endswith("nothing in the run dir was changed")
    assert {p: p.read_bytes() for p in run_dir.rglob("*") if p.is_file() and p.name != ".lock"} == before
    if name != "provenance.json":  # the analysis reads a damaged provenance as none (it is metadata only)
        from td3lab.analysis.load import AnalysisError, load_runs

        with pytest.raises(AnalysisError, match=f"cannot read {re.escape(str(run_dir / name))}: .*; ") as info:
            load_runs(run_dir)
        assert "\n" not in str(info.value)


@pytest.mark.parametrize(("executor", "signum", "ends_without_result"), [
    ("slurm", signal.SIGTERM, True),    # Slurm preempts or requeues (scontrol requeue): the job must leave no result
    ("slurm", signal.SIGUSR2, False),   # the time-limit signal: submitit's own handler requeues (called first)
    ("local", signal.SIGTERM, False),   # submitit_local: a SIGTERM is a stop like any other
    ("", signal.SIGTERM, False),        # no submitit at all
])
def test_sigterm_under_submitits_slurm_executor_ends_the_job_without_a_result(monkeypatch, executor, signum,
                                                                               ends_without_result):
    """A job that returned after Slurm's SIGTERM would be read by submitit as finished while Slurm requeues it; a
    SystemExit leaves no result file, so the sweep waits for the requeued job. The previous handler runs first."""
    monkeypatch.setenv("SUBMITIT_EXECUTOR", executor)
    calls: list[int] = []
    stopped = Stopped(signum, "stopped", lambda s, f: calls.append(s))
    if ends_without_result:
        with pytest.raises(SystemExit) as info:
            stopped.hand_over()
        assert info.value.code == 128 + signal.SIGTERM
    else:
        stopped.hand_over()
    assert calls == [signum]


def test_a_signal_repeated_within_a_second_is_one_stop_and_another_stops_at_once():
    """A SIGTERM to a sweep's process group reaches a worker twice (directly and passed on by the sweep): the same
    signal again within StopSignals.REPEAT_S is the same stop; a different one, or the same a second later, stops
    at once (KeyboardInterrupt)."""
    from td3lab.signals import StopSignals

    with StopSignals() as stop:
        os.kill(os.getpid(), signal.SIGTERM)
        os.kill(os.getpid(), signal.SIGTERM)
        assert stop.signum == signal.SIGTERM
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGUSR1)
        stop.at -= StopSignals.REPEAT_S
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGTERM)


def test_a_stop_that_reaches_a_sweeps_worker_before_its_loop_is_kept_for_that_job_only(tmp_path):
    """defer_stops (a joblib worker, before its job): a SIGTERM while the job sets up does not end the worker; the
    loop's StopSignals starts with it (the run stops at its first episode's end), and hand_over does not call the
    deferring handler back. A kept stop the job never used is dropped when the job ends, so the next job in that
    worker trains."""
    from td3lab import signals

    before = {sig: signal.getsignal(sig) for sig in signals.StopSignals.SIGNALS}
    try:
        with signals.job_running(tmp_path, 7):
            assert signals.running_jobs(tmp_path) == {os.getpid()}  # what the sweep's ForwardStops signals
            signals.defer_stops()
            os.kill(os.getpid(), signal.SIGTERM)  # the default action would end this process
            with signals.StopSignals() as stop:
                assert stop.signum == signal.SIGTERM
            assert signals._pending is None
            stopped = stop.stopped(global_step=200)
            stopped.hand_over()  # previous handler: the deferring one, not called back
            assert signals._pending is None
            os.kill(os.getpid(), signal.SIGUSR1)  # kept, never used by a loop
            assert signals._pending == signal.SIGUSR1
        assert signals._pending is None and signals.running_jobs(tmp_path) == set()
        with signals.StopSignals() as stop:
            assert stop.signum is None
    finally:
        for sig, handler in before.items():
            signal.signal(sig, handler)
        signals._pending = None
