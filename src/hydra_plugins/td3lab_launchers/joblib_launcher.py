"""Hydra's joblib launcher, its pool's every worker keeping a stop signal for its job (``hydra/launcher=local``).

A signal to a sweep's process group (``kill -- -PGID``, a batch system ending the job) reaches every process of
joblib's (loky's) pool. A worker that has not had a job yet (one job on two workers leaves one idle from the start)
had Python's default handler and died of a SIGTERM; loky then broke the pool and killed the training workers with
it, their steps since the last checkpoint lost. Here each worker starts with ``td3lab.signals.defer_stops``: a stop
that reaches it outside a training loop is kept for the job it runs next, as it is between jobs, and the sweep's
own process passes the signal on to the running jobs (``td3lab.signals.ForwardStops``).
"""

from __future__ import annotations

from collections.abc import Sequence

from hydra.core.utils import JobReturn
from hydra_plugins.hydra_joblib_launcher import joblib_launcher

from td3lab.signals import defer_stops


class JoblibLauncher(joblib_launcher.JoblibLauncher):
    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        self.joblib["initializer"] = defer_stops  # joblib.Parallel hands it to loky's executor: run in each worker
        return super().launch(job_overrides, initial_job_idx)
