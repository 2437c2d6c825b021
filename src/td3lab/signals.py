"""The stop signals: SIGTERM, SIGUSR1 and SIGUSR2 ask a run to checkpoint and stop at the end of its episode, and
a sweep on this machine's cores to stop its runs the same way."""

from __future__ import annotations

import os
import signal
from collections.abc import Callable, Iterable
from pathlib import Path


class Stopped(Exception):
    """The run checkpointed and stopped on a signal (SIGTERM, SIGUSR1, SIGUSR2)."""

    def __init__(self, signum: int, message: str, previous_handler) -> None:
        super().__init__(message)
        self.signum, self.previous_handler = signum, previous_handler

    def hand_over(self) -> None:
        """Call the handler that was installed before td3lab's (submitit's requeue), now that the state is saved.

        Under submitit's Slurm executor, a SIGTERM is Slurm preempting or requeuing the job (``scontrol
        requeue``; ``scancel`` sends it too): the job ends without a result, as submitit's own preemption path
        does, so that the sweep waits for the requeued job rather than reading it as finished (a cancelled job
        is then reported as ended without a result).
        """
        h = self.previous_handler
        if callable(h) and h not in (signal.SIG_DFL, signal.SIG_IGN, signal.default_int_handler):
            h(self.signum, None)
        if self.signum == signal.SIGTERM and os.environ.get("SUBMITIT_EXECUTOR") == "slurm":
            raise SystemExit(128 + signal.SIGTERM)


class StopSignals:
    """While entered, SIGTERM, SIGUSR1 and SIGUSR2 set ``signum``: the loop stops at the end of the current episode.

    A second signal stops at once (from the last checkpoint). The handlers that were there (Slurm's
    submitit installs its own) are kept, restored on exit, and called once the state is saved.
    """

    SIGNALS = (signal.SIGTERM, signal.SIGUSR1, signal.SIGUSR2)

    def __init__(self) -> None:
        self.signum: int | None = None
        self.previous: dict[int, object] = {}

    def __enter__(self) -> StopSignals:
        global _pending
        try:
            for sig in self.SIGNALS:
                self.previous[sig] = signal.signal(sig, self._handle)
        except ValueError:  # not the main thread: no handlers, the process stops as it would have
            self.restore()
        self.signum, _pending = _pending, None  # one that reached a sweep's job before its loop began
        return self

    def __exit__(self, *exc) -> None:
        self.restore()

    def _handle(self, signum: int, frame) -> None:
        if self.signum is not None:
            raise KeyboardInterrupt
        self.signum = signum

    def stopped(self, global_step: int) -> Stopped:
        """The exception that ends the run, once its checkpoint is saved."""
        message = (f"stopped by {signal.Signals(self.signum).name} at step {global_step} (checkpoint saved); "
                   "run the same command to resume")
        return Stopped(self.signum, message, self.previous.get(self.signum))

    def restore(self) -> None:
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)
        self.previous = {}


_pending: int | None = None  # a stop signal a sweep's job received outside its loop (``defer_stops``)


def _remember(signum: int, frame) -> None:
    global _pending
    _pending = signum


def defer_stops() -> None:
    """In a sweep's worker process, before its job: a stop signal that comes outside the training loop (while the
    job sets up, or between jobs) is kept for the loop, which then stops at its first episode's end, instead of
    ending the worker, and with it the sweep's pool of workers."""
    for sig in StopSignals.SIGNALS:
        signal.signal(sig, _remember)


def loky_workers() -> set[int]:
    """The processes of joblib's (loky's) worker pool in this process, where Hydra's joblib launcher runs a sweep's
    jobs; empty before it has started one."""
    from joblib.externals.loky import reusable_executor

    executor = reusable_executor._executor
    return set(getattr(executor, "_processes", None) or {}) if executor is not None else set()


class ForwardStops:
    """While entered (in a sweep's own process), SIGTERM, SIGUSR1 and SIGUSR2 leave a mark in ``jobs`` and are
    passed on to each worker process running a job (the pids its jobs wrote there, among ``workers()``): the runs
    checkpoint and stop at their episode's end, as one run does on the signal, and a job that begins after the
    mark does not train (``stop_asked``). The sweep then ends as usual, its table reading "interrupted" for those
    runs, and the same command resumes them. Without it the workers, which the signal does not reach, trained on
    after their sweep had gone.
    """

    def __init__(self, jobs: Path, workers: Callable[[], Iterable[int]] = loky_workers) -> None:
        self.jobs, self.workers = jobs, workers
        self.previous: dict[int, object] = {}

    def __enter__(self) -> ForwardStops:
        try:
            for sig in StopSignals.SIGNALS:
                self.previous[sig] = signal.signal(sig, self._handle)
        except ValueError:  # not the main thread: nothing to forward from
            self.__exit__()
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)
        self.previous = {}

    def _handle(self, signum: int, frame) -> None:
        self.jobs.mkdir(parents=True, exist_ok=True)
        (self.jobs / STOP_MARK).write_text(signal.Signals(signum).name + "\n")
        ours = set(self.workers())
        for pid in running_jobs(self.jobs) & ours:
            try:
                os.kill(pid, signum)
            except ProcessLookupError:  # a job that has just ended
                pass


STOP_MARK = "stop"  # in a sweep's jobs dir: the signal that asked the sweep to stop
JOB_PID = ".pid"    # in a sweep's jobs dir: <job number>.pid, the process running that job, while it runs


def running_jobs(jobs: Path) -> set[int]:
    """The pids of the jobs running now, from the files each job writes while it runs (``job_running``)."""
    pids = set()
    for path in jobs.glob(f"*{JOB_PID}"):
        try:
            pids.add(int(path.read_text()))
        except (OSError, ValueError):  # ended (removed) as it was read, or half written
            pass
    return pids


class job_running:
    """While entered, ``<jobs>/<num>.pid`` names this process: the sweep's ``ForwardStops`` signals it."""

    def __init__(self, jobs: Path, num: int) -> None:
        self.path = jobs / f"{num:05d}{JOB_PID}"

    def __enter__(self) -> job_running:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.path.write_text(str(os.getpid()))
        return self

    def __exit__(self, *exc) -> None:
        self.path.unlink(missing_ok=True)


def stop_asked(jobs: Path) -> str | None:
    """The signal's name, where the sweep was asked to stop (``ForwardStops``' mark); None where it was not."""
    try:
        return (jobs / STOP_MARK).read_text().strip() or None
    except FileNotFoundError:
        return None
