"""The stop signals: SIGTERM, SIGUSR1 and SIGUSR2 ask a run to checkpoint and stop at the end of its episode, and
a sweep on this machine's cores to stop its runs the same way."""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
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
        if callable(h) and h not in (signal.SIG_DFL, signal.SIG_IGN, signal.default_int_handler, _remember):
            h(self.signum, None)
        if self.signum == signal.SIGTERM and os.environ.get("SUBMITIT_EXECUTOR") == "slurm":
            raise SystemExit(128 + signal.SIGTERM)


class StopSignals:
    """While entered, SIGTERM, SIGUSR1 and SIGUSR2 set ``signum``: the loop stops at the end of the current episode.

    A second signal stops at once (from the last checkpoint), unless it is the same signal within ``REPEAT_S`` of the
    first: a signal to a process group reaches a sweep's worker twice, directly and passed on by the sweep
    (``ForwardStops``). The handlers that were there (Slurm's submitit installs its own) are kept, restored on exit,
    and called once the state is saved.
    """

    REPEAT_S = 1.0

    SIGNALS = (signal.SIGTERM, signal.SIGUSR1, signal.SIGUSR2)

    def __init__(self) -> None:
        self.signum: int | None = None
        self.at = 0.0  # time.monotonic() of the first signal
        self.previous: dict[int, object] = {}

    def __enter__(self) -> StopSignals:
        global _pending
        self.previous = _install(self._handle)  # off the main thread none: the process stops as it would have
        if self.signum is None and _pending is not None:  # one that reached a sweep's job before its loop began
            self.signum, self.at = _pending, time.monotonic()
        _pending = None
        return self

    def __exit__(self, *exc) -> None:
        self.restore()

    def _handle(self, signum: int, frame) -> None:
        if self.signum is None:
            self.signum, self.at = signum, time.monotonic()
        elif signum != self.signum or time.monotonic() - self.at >= self.REPEAT_S:
            raise KeyboardInterrupt

    def stopped(self, global_step: int) -> Stopped:
        """The exception that ends the run, once its checkpoint is saved."""
        message = (f"stopped by {signal.Signals(self.signum).name} at step {global_step} (checkpoint saved); "
                   "run the same command to resume")
        return Stopped(self.signum, message, self.previous.get(self.signum))

    def restore(self) -> None:
        _restore(self.previous)
        self.previous = {}


def _install(handler: Callable) -> dict[int, object]:
    """``handler`` for each stop signal; the handlers it replaced, to give back to ``_restore``. Off the main thread,
    where Python allows no handler, it installs none and returns {}."""
    previous: dict[int, object] = {}
    try:
        for sig in StopSignals.SIGNALS:
            previous[sig] = signal.signal(sig, handler)
    except ValueError:
        _restore(previous)
        return {}
    return previous


def _restore(previous: dict[int, object]) -> None:
    for sig, handler in previous.items():
        signal.signal(sig, handler)


_pending: int | None = None  # a stop signal a sweep's job received outside its loop (``defer_stops``)


def _remember(signum: int, frame) -> None:
    global _pending
    _pending = signum


def defer_stops() -> None:
    """In a sweep's worker process, before its job: a stop signal that comes outside the training loop (while the
    job sets up, or between jobs) is kept for the loop, which then stops at its first episode's end, instead of
    ending the worker, and with it the sweep's pool of workers. Only in the workers of a sweep that passes its
    signals on (``forwarded_here``): under submitit the handlers it installs to requeue must stay."""
    _install(_remember)  # off the main thread (a threading backend) none: the job runs as it would have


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
        self.previous = _install(self._handle)
        if not self.previous:  # not the main thread: nothing to forward from
            return self
        self.jobs.mkdir(parents=True, exist_ok=True)
        (self.jobs / FORWARDER).write_text(str(os.getpid()))
        return self

    def __exit__(self, *exc) -> None:
        _restore(self.previous)
        self.previous = {}
        (self.jobs / FORWARDER).unlink(missing_ok=True)

    def _handle(self, signum: int, frame) -> None:
        self.jobs.mkdir(parents=True, exist_ok=True)
        (self.jobs / STOP_MARK).write_text(signal.Signals(signum).name + "\n")
        ours = set(self.workers())
        for pid in running_jobs(self.jobs) & ours:
            try:
                os.kill(pid, signum)
            except ProcessLookupError:  # a job that has just ended
                pass


STOP_MARK = "stop"        # in a sweep's jobs dir: the signal that asked the sweep to stop
FORWARDER = "forwarder"   # in a sweep's jobs dir: the pid of the sweep's process, while it passes signals on
JOB_PID = ".pid"          # in a sweep's jobs dir: <job number>.pid, the process running that job, while it runs


def forwarded_here(jobs: Path) -> bool:
    """This process is a worker of a sweep that passes its stop signals on (``ForwardStops``): the sweep's own
    process, where ``n_jobs=1`` runs the jobs, is not, nor is a job under submitit or Ray."""
    try:
        return int((jobs / FORWARDER).read_text()) != os.getpid()
    except (OSError, ValueError):
        return False


def running_jobs(jobs: Path) -> set[int]:
    """The pids of the jobs running now, from the files each job writes while it runs (``job_running``)."""
    pids = set()
    for path in jobs.glob(f"*{JOB_PID}"):
        try:
            pids.add(int(path.read_text()))
        except (OSError, ValueError):  # ended (removed) as it was read, or half written
            pass
    return pids


@contextmanager
def job_running(jobs: Path, num: int) -> Iterator[None]:
    """While entered, ``<jobs>/<num>.pid`` names this process, which the sweep's ``ForwardStops`` signals; on exit a
    stop kept for the loop and not used (``defer_stops``) is dropped, so that it cannot stop a later job."""
    global _pending
    path = jobs / f"{num:05d}{JOB_PID}"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(str(os.getpid()))
    try:
        yield
    finally:
        path.unlink(missing_ok=True)
        _pending = None


def stop_asked(jobs: Path) -> str | None:
    """The signal's name, where the sweep was asked to stop (``ForwardStops``' mark); None where it was not."""
    try:
        return (jobs / STOP_MARK).read_text().strip() or None
    except FileNotFoundError:
        return None
