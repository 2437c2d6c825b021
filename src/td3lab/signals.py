"""The stop signals: SIGTERM, SIGUSR1 and SIGUSR2 ask a run to checkpoint and stop at the end of its episode."""

from __future__ import annotations

import os
import signal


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
        try:
            for sig in self.SIGNALS:
                self.previous[sig] = signal.signal(sig, self._handle)
        except ValueError:  # not the main thread: no handlers, the process stops as it would have
            self.restore()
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
