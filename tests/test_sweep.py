"""Sweeps: Hydra multirun over joblib (2 jobs) and submitit_local, resumable after a SIGKILL of the whole group."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import time
from datetime import datetime
from pathlib import Path

import pytest
from helpers import (
    TINY,
    TRAIN,
    attribution_switches,
    compose_cfg,
    fake_run,
    kill_when,
    logs_of,
    own_group,
    run_cli,
    wait_until,
)

from td3lab.config import ConfigError
from td3lab.paths import SWEEPS_DIR
from td3lab.rundir import RunDir

SWEEPS = sorted(p.stem for p in SWEEPS_DIR.glob("*.yaml"))
TINY_SWEEP = ["+sweep=quick", "ablation=baseline,policy_delay_3", "seed=0,1", "hydra.launcher.n_jobs=2",
              "agent.hidden_sizes=[32,32]", "agent.start_steps=200", "agent.batch_size=32",
              "train.eval_episodes=2", "train.log_losses_every=100"]
RUNS = [("baseline", 0), ("baseline", 1), ("policy_delay_3", 0), ("policy_delay_3", 1)]


def _run_dir(root: Path, name: str, seed: int) -> Path:
    """runs/<study>/<name>/<overrides>/seed_<k>: the one run dir of that name and seed (the expected path before
    it exists)."""
    hits = sorted(root.glob(f"{name}/*/seed_{seed}")) + sorted(root.glob(f"{name}/seed_{seed}"))
    assert len(hits) <= 1, hits
    return hits[0] if hits else root / name / f"seed_{seed}"


def _status(run_dir: Path) -> dict:
    return json.loads((run_dir / "status.json").read_text())


def _interval(run_dir: Path) -> tuple[float, float]:
    s = _status(run_dir)
    return datetime.fromisoformat(s["started_at"]).timestamp(), datetime.fromisoformat(s["updated_at"]).timestamp()


@pytest.mark.parametrize("sweep", SWEEPS)
def test_every_sweep_composes(sweep):
    from hydra import compose, initialize_config_dir

    from td3lab.config import register_configs
    from td3lab.paths import CONF_DIR
    from td3lab.sweep import register_sweeps

    register_configs()
    register_sweeps(SWEEPS_DIR)
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=[f"+sweep={sweep}"], return_hydra_config=True)
    assert str(cfg.hydra.mode) == "RunMode.MULTIRUN"
    assert cfg.hydra.launcher._target_.endswith("JoblibLauncher")
    if sweep == "tune":  # one configuration at a time, its search space instead of a list of ablations
        assert cfg.study == "tune_baseline" and cfg.hydra.sweeper._target_.endswith("TD3labOptunaSweeper")
        assert set(cfg.hydra.sweeper.params) == {"agent.actor_lr", "agent.critic_lr", "agent.tau"}
        assert all(p.log for p in cfg.hydra.sweeper.params.values())
        return
    assert cfg.study == {"ablation_300k": "ablation", "ablation_stage2": "ablation"}.get(sweep, sweep)
    ablations = cfg.hydra.sweeper.params.ablation.split(",")
    expected = {"ablation": 6, "ablation_300k": 6, "ablation_stage2": 1, "td3_paper": 5, "quick": 6,
                "quick_walker": 6, "attribution": 2, "ablation_seed_budget": 2, "ablation_per_step_budget": 1,
                "td3_paper_tasks": 1}[sweep]
    assert len(ablations) == expected
    for ablation in ablations:  # every named ablation exists and the sweep's budget composes with it
        compose_cfg([f"+sweep={sweep}", f"ablation={ablation}"])
    if sweep == "ablation_seed_budget":  # Stage 4: the seed study's loop to 1,000 episodes, capped at 1.6M steps
        cfg4 = compose_cfg(["+sweep=ablation_seed_budget", "ablation=baseline"])
        assert (cfg4.train.total_episodes, cfg4.train.total_steps, cfg4.train.keep_buffer) == (1000, 1_600_000, True)
        assert (cfg4.train.update_every, cfg4.train.truncation_as_terminal, cfg4.train.warmup) == \
            ("episode", True, "policy")
    if sweep == "ablation_per_step_budget":  # Stage 5: td3lab's loop to 1,000 episodes, capped at 1.6M steps
        cfg5 = compose_cfg(["+sweep=ablation_per_step_budget", "ablation=small_tau"])
        assert (cfg5.train.total_episodes, cfg5.train.total_steps, cfg5.train.keep_buffer) == (1000, 1_600_000, True)
        per_step = compose_cfg(["ablation=small_tau"]).train
        assert (cfg5.train.update_every, cfg5.train.truncation_as_terminal, cfg5.train.warmup) == \
            (per_step.update_every, per_step.truncation_as_terminal, per_step.warmup) != ("episode", True, "policy")
    if sweep == "ablation_stage2":  # it extends Stage 1's own runs: their config but for the budget
        from td3lab.preflight import check_same_run, config_yaml

        stage1 = compose_cfg(["+sweep=ablation_300k", "ablation=baseline", "seed=1"])
        stage2 = compose_cfg(["+sweep=ablation_stage2", "ablation=baseline", "seed=1"])
        assert stage1.train.keep_buffer and stage2.train.total_steps == 1_000_000
        assert check_same_run(config_yaml(stage1), config_yaml(stage2), Path("runs/ablation/baseline/seed_1"))
        # ...and of the study's own sweep at any other key it would be another run, refused:
        other = compose_cfg(["+sweep=ablation_stage2", "ablation=baseline", "seed=1", "agent.tau=0.001"])
        with pytest.raises(ConfigError, match="agent.tau"):
            check_same_run(config_yaml(stage1), config_yaml(other), Path("runs/ablation/baseline/seed_1"))


def test_tiny_sweep_runs_two_at_a_time(tmp_cwd):
    result = run_cli([*TINY_SWEEP, "train.total_steps=1000"], cwd=tmp_cwd)
    assert result.returncode == 0, result.stderr
    study = tmp_cwd / "runs" / "quick"
    for name, seed in RUNS:
        status = _status(_run_dir(study, name, seed))
        assert status["state"] == "completed" and status["global_step"] == 1000
    assert "4 of 4 runs completed" in result.stdout
    # Two workers: the first two runs ran at the same time.
    (a0, a1), (b0, b1) = _interval(_run_dir(study, "baseline", 0)), _interval(_run_dir(study, "baseline", 1))
    assert a0 < b1 and b0 < a1, "runs did not overlap"

    again = run_cli([*TINY_SWEEP, "train.total_steps=1000"], cwd=tmp_cwd)  # everything done: nothing rerun
    assert again.returncode == 0 and again.stderr.count("already completed") == 0
    assert again.stdout.count("already completed") == 4


def test_sigkill_of_the_whole_sweep_then_rerun_equals_uninterrupted(tmp_path):
    args = [*TINY_SWEEP, "train.total_steps=3000", "train.checkpoint_every=600"]
    reference, killed = tmp_path / "reference", tmp_path / "killed"
    reference.mkdir(), killed.mkdir()
    assert run_cli(args, cwd=reference).returncode == 0

    study = killed / "runs" / "quick"
    def one_done_one_checkpointed() -> bool:
        states = [RunDir(_run_dir(study, n, s)).read_status() for n, s in RUNS]
        done = sum(s is not None and s["state"] == "completed" for s in states)
        mid = sum(s is not None and s["state"] == "running" and s["global_step"] >= 1300 for s in states)
        return done >= 1 and mid >= 1

    kill_when(args, killed, one_done_one_checkpointed)
    before = {(n, s): RunDir(_run_dir(study, n, s)).read_status() for n, s in RUNS}
    completed = [k for k, st in before.items() if st and st["state"] == "completed"]
    unfinished = [k for k, st in before.items() if st and st["state"] == "running"]
    # A run killed before its first checkpoint starts again from zero; one past it must resume.
    checkpointed = [(n, s) for n, s in unfinished if (_run_dir(study, n, s) / "checkpoints" / "latest.pt").exists()]
    assert completed and checkpointed

    result = run_cli(args, cwd=killed)
    assert result.returncode == 0, result.stderr
    for name, seed in completed:  # not rerun: its status is the one written before the kill
        assert _status(_run_dir(study, name, seed)) == before[(name, seed)]
    for name, seed in checkpointed:  # resumed from its checkpoint, not from zero
        assert f"resumed from {_run_dir(study, name, seed) / 'checkpoints' / 'latest.pt'}" in result.stderr
    for name, seed in RUNS:
        assert logs_of(_run_dir(study, name, seed)) == logs_of(_run_dir(reference / "runs" / "quick", name, seed))


@pytest.mark.parametrize("n_jobs", [2, 1])
def test_sigterm_to_the_sweeps_process_stops_its_runs_checkpointed_and_a_later_job_does_not_start(tmp_path, n_jobs):
    """Under the joblib launcher the runs train in worker processes that a signal to the sweep's own process does
    not reach: `kill <pid>` of td3lab-train left them training on, orphaned. Now the sweep passes the SIGTERM on:
    the running runs (two workers; with n_jobs=1 the one run, in the sweep's own process) checkpoint at an
    episode's end (Pendulum: 200 steps) and read "interrupted", the jobs that would begin after do not train (no
    run dir), the sweep exits 1 naming all three, and no worker is left running. The same command then resumes
    the stopped runs from their checkpoints and completes all three."""
    runs = [("baseline", 0), ("baseline", 1), ("baseline", 2)]
    args = [*TINY_SWEEP[:1], "ablation=baseline", "seed=0,1,2", f"hydra.launcher.n_jobs={n_jobs}", *TINY_SWEEP[4:],
            "train.total_steps=6000", "train.checkpoint_every=400"]
    running, later = runs[:n_jobs], runs[n_jobs:]
    study = tmp_path / "runs" / "quick"
    def running_past_a_checkpoint() -> bool:
        states = [RunDir(_run_dir(study, n, s)).read_status() for n, s in running]
        return all(st is not None and st["global_step"] >= 700 for st in states)

    with (open(tmp_path / "out.txt", "w") as out, open(tmp_path / "err.txt", "w") as err,
          own_group(args, tmp_path, out, err) as proc):
        wait_until(running_past_a_checkpoint, proc)
        workers = [json.loads((_run_dir(study, n, s) / ".lock").read_text())["pid"] for n, s in running]
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=120)
        deadline = time.monotonic() + 30
        while any(Path(f"/proc/{pid}").exists() for pid in workers):  # the pool ends with its sweep
            assert time.monotonic() < deadline, f"a worker of the stopped sweep still runs: {workers}"
            time.sleep(0.1)
    err = (tmp_path / "err.txt").read_text()
    assert proc.returncode == 1, err
    for name, seed in running:
        status = _status(_run_dir(study, name, seed))
        assert status["state"] == "interrupted" and "SIGTERM" in status["error"]
        assert status["global_step"] % 200 == 0 and 700 <= status["global_step"] < 6000
        assert (_run_dir(study, name, seed) / "checkpoints" / "latest.pt").exists()
    for name, seed in later:
        assert not _run_dir(study, name, seed).exists()
    assert "3 of 3 runs did not complete" in err and "not started: the sweep was stopped by SIGTERM" in err

    result = run_cli(args, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    for name, seed in running:
        assert f"resumed from {_run_dir(study, name, seed) / 'checkpoints' / 'latest.pt'}" in result.stderr
    for name, seed in runs:
        assert _status(_run_dir(study, name, seed))["state"] == "completed"


def test_sigterm_to_the_process_group_of_a_sweep_with_an_idle_worker_stops_its_run_checkpointed(tmp_path):
    """A signal to a sweep's process group (`kill -- -PGID`, a batch system ending the job) reaches every process of
    joblib's pool, also a worker that has no job: one job on two workers leaves one idle from the start. Such a
    worker had no handler: it died of the SIGTERM, loky broke the pool ("A worker process managed by the executor
    was unexpectedly terminated", exit codes {SIGTERM(-15)}) and killed the training worker with it, its steps since
    the last checkpoint lost. Now every worker of the pool keeps a stop for the job it may get: the one run
    checkpoints at an episode's end and reads "interrupted", the sweep exits 1 with its table, and the same command
    resumes it to completion."""
    args = [*TINY_SWEEP[:1], "ablation=baseline", "seed=0", "hydra.launcher.n_jobs=2", *TINY_SWEEP[4:],
            "train.total_steps=1600", "train.checkpoint_every=400"]
    study = tmp_path / "runs" / "quick"
    def past_a_checkpoint() -> bool:
        status = RunDir(_run_dir(study, "baseline", 0)).read_status()
        return status is not None and status["global_step"] >= 700

    with (open(tmp_path / "out.txt", "w") as out, open(tmp_path / "err.txt", "w") as err,
          own_group(args, tmp_path, out, err) as proc):
        wait_until(past_a_checkpoint, proc)
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=120)
    err = (tmp_path / "err.txt").read_text()
    assert proc.returncode == 1, err
    assert "TerminatedWorkerError" not in err
    run_dir = _run_dir(study, "baseline", 0)
    status = _status(run_dir)
    assert status["state"] == "interrupted" and "SIGTERM" in status["error"], status
    assert status["global_step"] % 200 == 0 and 700 <= status["global_step"] < 1600
    assert "1 of 1 runs did not complete" in err

    result = run_cli(args, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert f"resumed from {run_dir / 'checkpoints' / 'latest.pt'}" in result.stderr
    assert _status(run_dir)["state"] == "completed"


def test_a_failing_run_does_not_stop_the_others(tmp_cwd):
    result = run_cli(["+sweep=quick", "ablation=baseline", "seed=0,-1,1", "hydra.launcher.n_jobs=2",
                      "agent.hidden_sizes=[16]", "agent.start_steps=100", "train.total_steps=300",
                      "train.eval_episodes=1"], cwd=tmp_cwd)
    assert result.returncode == 1
    study = tmp_cwd / "runs" / "quick"
    assert _status(_run_dir(study, "baseline", 0))["state"] == "completed"
    assert _status(_run_dir(study, "baseline", 1))["state"] == "completed"
    assert not list(study.rglob("seed_-1"))
    table = result.stdout[result.stdout.index("ablation "):]
    assert re.search(r"baseline  \S+  -1    failed", table) and "2 of 3 runs completed" in table
    assert "sweep failed: 1 of 3 runs did not complete: baseline seed -1: config error: seed=-1" in result.stderr


def test_the_sweeps_failure_line_names_an_error_shared_by_runs_once():
    from td3lab.sweep import failure_summary

    def job(name, seed, error=None):
        return {"name": name, "seed": seed, "state": "failed" if error else "completed", "error": error}

    tau = "config error: agent.tau=5.0 is not allowed: a number in (0, 1]"
    every = [job("baseline", 0, tau), job("baseline", 1, tau), job("small_tau", 0, tau)]
    assert failure_summary(every) == f"sweep failed: 3 of 3 runs did not complete: every run: {tau}"
    mixed = [job("baseline", 0, tau), job("baseline", 1), job("small_tau", 0, "diverged"), job("small_tau", 1, tau)]
    assert failure_summary(mixed) == ("sweep failed: 3 of 4 runs did not complete: "
                                      f"baseline seed 0, small_tau seed 1: {tau}; small_tau seed 0: diverged")
    assert failure_summary([job("baseline", 0, tau)]).endswith(f"did not complete: baseline seed 0: {tau}")


@pytest.mark.parametrize("state", ["failed", "interrupted", "held elsewhere", "running", "stopped"])
def test_the_sweeps_failure_line_counts_every_state_but_completed(state):
    """Every state a job can end in other than completed is a run that did not complete, counted and named; where
    one run of the sweep completed, the others that share an error are named, never 'every run'."""
    from td3lab.sweep import failure_summary

    jobs = [{"name": "baseline", "seed": s, "state": state, "error": "why"} for s in (0, 1)]
    assert failure_summary(jobs) == "sweep failed: 2 of 2 runs did not complete: every run: why"
    done = {"name": "baseline", "seed": 2, "state": "completed", "error": None}
    assert failure_summary([*jobs, done]) == ("sweep failed: 2 of 3 runs did not complete: baseline seed 0, "
                                              "baseline seed 1: why")


def test_submitit_local_sweep_completes_and_a_killed_run_resumes(tmp_cwd):
    args = ["+sweep=quick", "hydra/launcher=submitit_local", "ablation=baseline", "seed=0,1",
            "agent.hidden_sizes=[32,32]", "agent.start_steps=200", "agent.batch_size=32", "train.eval_episodes=2",
            "train.total_steps=3000", "train.checkpoint_every=600"]
    study = tmp_cwd / "runs" / "quick"
    def past_its_checkpoint() -> bool:
        s = RunDir(_run_dir(study, "baseline", 0)).read_status()
        return s is not None and s["global_step"] >= 1300

    kill_when(args, tmp_cwd, past_its_checkpoint)
    # submitit's job processes run in their own sessions: make sure none survived, each stopped by its PID.
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            words = cmdline.read_bytes().decode(errors="replace").split("\0")
        except OSError:
            continue
        if any("submitit" in w for w in words) and any(str(tmp_cwd) in w for w in words):
            try:
                os.kill(int(cmdline.parent.name), signal.SIGKILL)
            except ProcessLookupError:
                pass
    time.sleep(0.5)

    result = run_cli(args, cwd=tmp_cwd)
    assert result.returncode == 0, result.stdout + result.stderr
    for seed in (0, 1):
        status = _status(_run_dir(study, "baseline", seed))
        assert status["state"] == "completed" and status["global_step"] == 3000
    assert "2 of 2 runs completed" in result.stdout
    log = "".join(p.read_text() for p in (tmp_cwd / "runs" / "quick" / ".submitit").rglob("*.err"))
    assert "resumed from" in log and f"seed_0{os.sep}checkpoints{os.sep}latest.pt" in log


def test_status_command_prints_the_table(tmp_cwd):
    assert run_cli([*TINY_SWEEP, "seed=0", "train.total_steps=400"], cwd=tmp_cwd).returncode == 0
    status = subprocess.run([str(Path(TRAIN).with_name("td3lab")), "status", "runs/quick"], cwd=tmp_cwd,
                            capture_output=True, text=True)
    assert status.returncode == 0
    lines = status.stdout.splitlines()
    assert lines[0].split() == ["ablation", "seed", "state", "steps", "last", "eval", "final", "score", "best", "eval",
                                "wall", "steps/s", "ETA"]
    assert lines[1].split()[:4] == ["baseline", "0", "completed", "400/400"]
    assert lines[-1] == "2 of 2 runs completed"
    empty = subprocess.run([str(Path(TRAIN).with_name("td3lab")), "status", "nowhere"], cwd=tmp_cwd,
                           capture_output=True, text=True)
    assert empty.returncode == 2 and "no runs" in empty.stderr


def test_a_run_held_elsewhere_is_reported_never_run_twice(tmp_cwd):
    """One run dir of the sweep is being trained by another process (here: its lock is held by the test)."""
    overrides = ("agent.batch_size=32,agent.hidden_sizes=[32,32],agent.start_steps=200,train.eval_episodes=2,"
                 "train.log_losses_every=100,train.total_steps=400")
    held = tmp_cwd / "runs" / "quick" / "baseline" / overrides / "seed_1"
    owner = RunDir(held)
    owner.acquire()
    try:
        result = run_cli([*TINY_SWEEP, "ablation=baseline", "train.total_steps=400"], cwd=tmp_cwd)
    finally:
        owner.release()
    assert result.returncode == 1
    table = result.stdout
    assert "held elsewhere" in table and "1 of 2 runs completed" in table
    assert f"pid {os.getpid()}" in result.stderr
    assert sorted(p.name for p in held.iterdir()) == [".lock"]  # nothing written into the held run dir
    assert _status(held.with_name("seed_0"))["state"] == "completed"


def test_status_table_shows_a_silent_run_and_a_run_whose_process_is_gone_as_stopped(tmp_path):
    import socket
    from datetime import UTC, timedelta

    from td3lab.sweep import format_table

    def row(seed, age_s=0.0, holder=None):
        run_dir = tmp_path / f"seed_{seed}"
        run_dir.mkdir()
        if holder is not None:
            (run_dir / ".lock").write_text(json.dumps({"pid": holder, "host": socket.gethostname(),
                                                       "started_at": "then"}))
        return {"name": "baseline", "seed": seed, "state": "running", "global_step": 10, "total_steps": 20,
                "run_dir": str(run_dir), "steps_per_s": 5.0,
                "updated_at": (datetime.now(UTC) - timedelta(seconds=age_s)).isoformat()}

    ended = int(subprocess.run(["python3", "-c", "import os; print(os.getpid())"], capture_output=True,
                               text=True).stdout)  # a pid whose process has exited
    table = format_table([row(0, age_s=3600), row(1), row(2, holder=ended), row(3, holder=os.getpid())])
    states = {int(line.split()[1]): line for line in table.splitlines()[1:-1]}
    assert "stopped (silent 1:00:00)" in states[0]
    assert "running" in states[1] and "stopped" not in states[1]
    assert "stopped (its process is gone)" in states[2]
    assert "running" in states[3] and "stopped" not in states[3]
    # Not live (the sweep's own end-of-run table): the status is shown as written.
    assert "stopped" not in format_table([row(4, age_s=3600)], live=False)


def test_status_table_names_the_last_eval_and_the_reports_final_score(tmp_path):
    """The last evaluation and the final score (the mean of the last <=10 evaluations in the last 20% of steps)
    are two columns, named as the report names them; the final score only once a run has completed."""
    from td3lab.sweep import format_table

    d = fake_run(tmp_path, "baseline", 0, evals=[(200, -300.0), (1000, -120.0), (1200, -100.0)])
    row = {**json.loads((d / "status.json").read_text()), "run_dir": str(d), "seed": 0}
    head, line = format_table([row], live=False).splitlines()[:2]
    assert head.split()[3:8] == ["steps", "last", "eval", "final", "score"]
    # The evaluations at 1,000 and 1,200 are in the last 20% of 1,200 steps: (-120 - 100) / 2 = -110.
    assert line.split()[4:6] == ["-100.0", "-110.0"]
    running = format_table([{**row, "state": "running"}], live=False).splitlines()[1]
    assert running.split()[4:6] == ["-100.0", "-"]


@pytest.mark.parametrize("sweep_over", ["device=cpu,cuda", "train.snapshot_every_episodes=10,20", "threads=1,2"])
def test_a_sweep_over_a_key_outside_the_run_identity_is_refused_up_front(tmp_cwd, sweep_over):
    """Such a key is left out of the run dir's path: every value would land in one dir. One line, exit 2, nothing
    written."""
    result = run_cli(["+sweep=quick", "env=pendulum", *TINY, "train.total_steps=400", "seed=0", sweep_over],
                     cwd=tmp_cwd)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("td3lab-train: config error: a sweep over "
                                                   f"{sweep_over.split('=')[0]} would put every value into one")
    assert not (tmp_cwd / "runs").exists()


def test_the_run_dirs_path_leaves_out_exactly_the_schemas_non_identity_keys():
    """conf/config.yaml's override_dirname exclusions and schema.NON_IDENTITY_KEYS are one list: were they to drift,
    a resumed sweep would write into new dirs (or two configurations into one)."""
    import yaml

    from td3lab import schema
    from td3lab.paths import CONF_DIR
    from td3lab.sweep import DIR_KEYS

    hydra = yaml.safe_load((CONF_DIR / "config.yaml").read_text())["hydra"]
    excluded = set(hydra["job"]["config"]["override_dirname"]["exclude_keys"])
    # The path names the seed and the name (an ablation sets it) itself; a sweep file is a group, not a key.
    assert excluded == set(schema.NON_IDENTITY_KEYS) | DIR_KEYS | {"sweep"}


def test_each_attribution_run_is_stage_1s_run_with_one_switch_of_the_seed_loop_on():
    from dataclasses import asdict

    from hydra import compose, initialize_config_dir

    from td3lab.config import register_configs
    from td3lab.paths import CONF_DIR
    from td3lab.sweep import register_sweeps

    switches = attribution_switches()
    seed_loop = compose_cfg(["protocol=seed_study"]).train
    register_configs()
    register_sweeps(SWEEPS_DIR)
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        hydra_of = {s: compose(config_name="config", overrides=[f"+sweep={s}"], return_hydra_config=True).hydra
                    for s in ("attribution", "ablation_300k")}
    mine, stage1 = (hydra_of[s].sweeper.params for s in ("attribution", "ablation_300k"))
    assert mine.ablation == "no_exploration_noise,small_tau" and set(mine.ablation.split(",")) < set(
        stage1.ablation.split(","))
    assert mine.seed == stage1.seed == "range(3)"  # Stage 1's three seeds
    assert hydra_of["attribution"].launcher == hydra_of["ablation_300k"].launcher
    makefile = (SWEEPS_DIR.parent / "Makefile").read_text().replace("\\\n", " ")
    runs = next(line for line in makefile.splitlines() if line.startswith("ATTRIBUTION_RUNS ?="))
    # The Makefile's runs: every switch at each of the sweep's seeds, once each (a fresh clone runs all nine).
    pairs = [r.split(":") for r in runs.split("=", 1)[1].split()]
    assert sorted((s, int(k)) for s, k in pairs) == sorted((s, k) for s in switches for k in range(3))
    assert {o.split("=")[0] for o in switches.values()} == {"train.update_every", "train.truncation_as_terminal",
                                                            "train.warmup"}
    for suffix, override in switches.items():
        name = override.split("=")[0].split(".")[1]
        for ablation in ("no_exploration_noise", "small_tau"):
            stage1 = asdict(compose_cfg(["+sweep=ablation_300k", f"ablation={ablation}"]))
            mine = asdict(compose_cfg(["+sweep=attribution", f"study=attribution_{suffix}", override,
                                       f"ablation={ablation}"]))
            assert mine.pop("study") == f"attribution_{suffix}" and stage1.pop("study") == "ablation"
            assert stage1["train"].pop("keep_buffer") and not mine["train"].pop("keep_buffer")
            assert mine["train"].pop(name) == getattr(seed_loop, name) != stage1["train"].pop(name)
            assert mine == stage1


def _sweep_config(tmp_path: Path, task: list[str], sweeper: str | None = None):
    """The config Hydra hands the sweep's callbacks: the quick sweep, launched with ``task`` on the command line."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf, open_dict

    from td3lab.config import register_configs
    from td3lab.paths import CONF_DIR
    from td3lab.sweep import register_sweeps

    register_configs()
    register_sweeps(SWEEPS_DIR)
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=["+sweep=quick"], return_hydra_config=True)
    with open_dict(cfg):
        cfg.hydra.overrides.task = task
        cfg.hydra.sweep.dir = str(tmp_path / "sweep")
        if sweeper:
            cfg.hydra.sweeper = OmegaConf.create({"_target_": sweeper})
    return cfg


def test_a_sweep_that_finds_fewer_records_than_it_launched_jobs_fails_naming_them(tmp_path, capsys):
    """Two jobs launched (baseline x seeds 0, 1), one record found: the sweep fails and names job 1, where it
    printed "1 of 1 runs completed" and exited 0 before (a job killed with its node, or one whose run dir
    landed where the sweep dir is not: "0 of 0 runs completed", exit 0, under Ray)."""
    from td3lab.sweep import SweepReport, record_job

    cfg = _sweep_config(tmp_path, ["ablation=baseline", "seed=0,1", "train.total_steps=400"])
    report = SweepReport()
    report.on_multirun_start(cfg)
    assert report.expected == ["ablation=baseline seed=0 train.total_steps=400",
                               "ablation=baseline seed=1 train.total_steps=400"]
    record_job(cfg.hydra.sweep.dir, 0, {"name": "baseline", "seed": 0, "state": "completed", "global_step": 400,
                                        "total_steps": 400})
    with pytest.raises(SystemExit) as info:
        report.on_multirun_end(cfg)
    assert info.value.code == 1
    out, err = capsys.readouterr()
    assert "1 of 2 runs completed" in out
    assert "sweep failed: 1 of 2 runs did not complete: baseline seed 1: job 1 (ablation=baseline seed=1 " \
           "train.total_steps=400) left no record" in err

    record_job(cfg.hydra.sweep.dir, 1, {"name": "baseline", "seed": 1, "state": "completed", "global_step": 400,
                                        "total_steps": 400})
    report.on_multirun_end(cfg)  # both records: no exit
    assert "2 of 2 runs completed" in capsys.readouterr().out


def test_a_sweep_with_no_record_fails_under_any_sweeper(tmp_path, capsys):
    """Under a sweeper whose jobs td3lab cannot list in advance, a sweep that finds no record at all fails."""
    from td3lab.sweep import SweepReport

    cfg = _sweep_config(tmp_path, ["seed=0,1"], sweeper="some.other.Sweeper")
    report = SweepReport()
    report.on_multirun_start(cfg)
    assert report.expected is None
    with pytest.raises(SystemExit) as info:
        report.on_multirun_end(cfg)
    assert info.value.code == 1
    out, err = capsys.readouterr()
    assert "0 of 1 runs completed" in out and "left no record" in err


def test_scontrol_lines_become_submitits_job_ids():
    """One job, an array's running task, and an array's pending tasks (a range with a throttle), as `scontrol
    show job -o` prints them."""
    from hydra_plugins.td3lab_launchers.slurm_launcher import parse_scontrol

    text = "\n".join([
        "JobId=7 JobName=cli UserId=root(0) JobState=RUNNING Reason=None",
        "JobId=9 ArrayJobId=8 ArrayTaskId=1 JobName=cli JobState=FAILED Reason=NonZeroExitCode",
        "JobId=8 ArrayJobId=8 ArrayTaskId=2-4%2 JobName=cli JobState=PENDING Reason=JobArrayTaskLimit",
        "JobId=12 ArrayJobId=12 ArrayTaskId=0,3 JobState=REQUEUED",
        "",
    ])
    assert parse_scontrol(text) == {"7": "RUNNING", "8_1": "FAILED", "8_2": "PENDING", "8_3": "PENDING",
                                    "8_4": "PENDING", "12_0": "REQUEUED", "12_3": "REQUEUED"}


def test_the_slurm_launcher_waits_on_every_job_and_hands_back_the_dead_ones_empty(tmp_path, monkeypatch):
    """Four jobs, read by scontrol poll by poll (the first poll fails, as a restarting controller does): one writes
    its result; one dies (FAILED, no result); one is requeued (PENDING) and writes its result on its second run;
    one ends COMPLETED but its result only appears on the shared filesystem a poll later. The wait ends with the
    three results and one empty return, never raising out of the wait for the others."""
    from types import SimpleNamespace

    from hydra_plugins.td3lab_launchers import slurm_launcher
    from hydra_plugins.td3lab_launchers.slurm_launcher import SlurmLauncher

    def job(job_id):
        result = tmp_path / f"{job_id}_result.pkl"
        return SimpleNamespace(job_id=job_id, paths=SimpleNamespace(result_pickle=result, stderr=tmp_path / "err"),
                               results=lambda: [f"return of {job_id}"])

    jobs = [job("5_0"), job("5_1"), job("5_2"), job("5_3")]
    polls = iter([None,
                  {"5_0": "RUNNING", "5_1": "RUNNING", "5_2": "RUNNING", "5_3": "RUNNING"},
                  {"5_0": "COMPLETED", "5_1": "FAILED", "5_2": "COMPLETED", "5_3": "COMPLETED"},
                  {"5_0": "COMPLETED", "5_1": "FAILED", "5_2": "PENDING", "5_3": "COMPLETED"},
                  {"5_0": "COMPLETED", "5_1": "FAILED", "5_2": "RUNNING", "5_3": "COMPLETED"}])
    moments = {2: ["5_0"], 3: ["5_3"], 4: ["5_2"]}  # poll number: the results that exist from then on
    calls = []

    def states():
        calls.append(1)
        for job_id in moments.get(len(calls), []):
            (tmp_path / f"{job_id}_result.pkl").touch()
        return next(polls, {"5_0": "COMPLETED", "5_1": "FAILED", "5_2": "COMPLETED", "5_3": "COMPLETED"})

    monkeypatch.setattr(slurm_launcher, "slurm_states", states)
    launcher = SlurmLauncher.__new__(SlurmLauncher)
    launcher.poll_s, launcher.result_grace_s = 0.01, 1.0
    returns = launcher.wait(jobs, ["#0", "#1", "#2", "#3"], [["seed=0"], ["seed=1"], ["seed=2"], ["seed=3"]])
    assert returns[0] == "return of 5_0" and returns[2] == "return of 5_2" and returns[3] == "return of 5_3"
    assert returns[1].overrides == ["seed=1"] and returns[1].return_value is None
