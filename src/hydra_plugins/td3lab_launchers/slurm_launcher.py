"""Hydra's submitit Slurm launcher, waiting on its jobs the way a study needs (``hydra/launcher=slurm``).

Hydra's launcher waits on each job in turn through submitit, which asks ``sacct`` for a job's state: on a
cluster without accounting (no slurmdbd) every state reads UNKNOWN, and a job that died without a result
(``kill -9``, out of memory, a lost node) is waited for forever; and the first job that ended without a
result raises out of the wait for all the others. This launcher submits the same way and then waits on all
of its jobs at once, reading their states with ``scontrol`` (which knows a job until MinJobAge after its end,
with or without accounting): a job that ended without a result is logged and handed back empty, and the
sweep's end (td3lab.sweep.SweepReport) reports it as a run that left no record and fails the sweep.
"""

from __future__ import annotations

import logging
import subprocess
import time
from collections.abc import Sequence
from typing import Any

from hydra.core.utils import JobReturn, JobStatus
from hydra_plugins.hydra_submitit_launcher import submitit_launcher

log = logging.getLogger(__name__)

# The states of a job that will not run again by itself (a PREEMPTED or REQUEUED one is pending again).
ENDED = frozenset({"COMPLETED", "FAILED", "CANCELLED", "TIMEOUT", "NODE_FAIL", "OUT_OF_MEMORY", "BOOT_FAIL",
                   "DEADLINE", "SPECIAL_EXIT"})
GONE = "GONE"  # not known to scontrol any more: it ended more than MinJobAge ago


def _task_ids(spec: str) -> list[str]:
    """'3' -> ['3'], '0-2%64' -> ['0', '1', '2'], '1,4-5' -> ['1', '4', '5']."""
    out = []
    for part in spec.split("%")[0].split(","):
        lo, _, hi = part.partition("-")
        out += [str(i) for i in range(int(lo), int(hi or lo) + 1)]
    return out


def parse_scontrol(text: str) -> dict[str, str]:
    """``scontrol show job -o``'s lines as {submitit's job id: state}: '12' for a job, '12_3' for an array's task."""
    states = {}
    for line in text.splitlines():
        fields = dict(f.split("=", 1) for f in line.split() if "=" in f)
        if "JobId" not in fields or "JobState" not in fields:
            continue
        array, task = fields.get("ArrayJobId"), fields.get("ArrayTaskId")
        if array and task:
            states.update({f"{array}_{t}": fields["JobState"] for t in _task_ids(task)})
        else:
            states[fields["JobId"]] = fields["JobState"]
    return states


def slurm_states() -> dict[str, str] | None:
    """Every job's state, or None where scontrol did not answer (a controller restarting): nothing is read as
    ended from a failed call."""
    try:
        out = subprocess.run(["scontrol", "show", "job", "-o"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as e:
        log.warning(f"scontrol show job: {e}; the jobs' states are read again in a moment")
        return None
    if out.returncode != 0:
        log.warning(f"scontrol show job failed ({out.stderr.strip()}); the jobs' states are read again in a moment")
        return None
    return parse_scontrol(out.stdout)


class SlurmLauncher(submitit_launcher.SlurmLauncher):
    """Submits like Hydra's; waits on every job, polling their states every ``poll_s`` seconds (not a setting of
    Slurm: 10 s is a light load on a controller), and hands back an empty result for a job that ended without
    one, after ``result_grace_s`` for a slow shared filesystem."""

    poll_s = 10.0
    result_grace_s = 30.0

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        import submitit

        captured: list = []
        real = submitit.AutoExecutor.map_array

        def submit_only(executor, fn, *iterables):  # Hydra's launch submits, then waits: keep the jobs, skip the wait
            captured.extend(real(executor, fn, *iterables))
            return []

        submitit.AutoExecutor.map_array = submit_only
        try:
            super().launch(job_overrides, initial_job_idx)
        finally:
            submitit.AutoExecutor.map_array = real
        labels = [f"#{initial_job_idx + i} ({' '.join(o)})" for i, o in enumerate(job_overrides)]
        return self.wait(captured, labels, [list(o) for o in job_overrides])

    def wait(self, jobs: list, labels: list[str], overrides: list[list[str]]) -> list[JobReturn]:
        returns: list[JobReturn | None] = [None] * len(jobs)
        ended_at: dict[int, float] = {}
        while any(r is None for r in returns):
            states = slurm_states()
            for i, job in enumerate(jobs):
                if returns[i] is not None:
                    continue
                if job.paths.result_pickle.exists():
                    returns[i] = self._result(job, labels[i], overrides[i])
                    continue
                if states is None:
                    continue
                state = states.get(job.job_id, GONE).split("+")[0]
                if state not in ENDED and state != GONE:
                    ended_at.pop(i, None)  # requeued: running again
                    continue
                first = ended_at.setdefault(i, time.time())
                if time.time() - first >= self.result_grace_s:
                    log.error(f"job {labels[i]}: Slurm job {job.job_id} ended {state} without a result "
                              f"(its log: {job.paths.stderr})")
                    returns[i] = _empty(overrides[i])
            if any(r is None for r in returns):
                time.sleep(self.poll_s)
        return returns  # type: ignore[return-value]

    @staticmethod
    def _result(job: Any, label: str, overrides: list[str]) -> JobReturn:
        try:
            return job.results()[0]
        except Exception as e:  # submitit's error result: the job raised outside td3lab's own handling
            log.error(f"job {label}: {type(e).__name__}: {e}")
            return _empty(overrides)


def _empty(overrides: list[str]) -> JobReturn:
    """A job that ran no task function to its end: completed with no value, so that Hydra's sweeper goes on to
    the sweep's end, where the missing job record fails the sweep."""
    return JobReturn(overrides=overrides, status=JobStatus.COMPLETED, _return_value=None)
