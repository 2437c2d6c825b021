"""A Hydra launcher over Ray (``hydra/launcher=ray``): one Ray task a run, on a Ray cluster that is running.

The engine is Ray itself: each job is a ``ray.remote`` task that composes its config and runs the task function,
as Hydra's own launchers do, on whichever node has a free CPU. What this launcher adds to that:
- it connects with ``ray.init(address=...)`` and nothing else (``auto``: the cluster this machine is part of, or
  ``RAY_ADDRESS``);
- the sweep dir is made absolute before a job leaves this process, so that runs land in the sweep dir wherever
  the worker starts (a Ray worker's working directory is not the driver's);
- a task is not retried by Ray (``max_retries: 0``): a run killed mid-run ends as a job without a result,
  which the sweep's end reports as a run that left no record, and the same command resumes it from its
  checkpoint.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hydra.core.singleton import Singleton
from hydra.core.utils import JobReturn, JobStatus, filter_overrides, run_job, setup_globals
from hydra.plugins.launcher import Launcher
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig, open_dict

log = logging.getLogger(__name__)


def _run(hydra_context: HydraContext, task_function: TaskFunction, sweep_config: DictConfig,
         singleton_state: dict) -> JobReturn:
    """One job, on a Ray worker, from its composed config: as Hydra's submitit launcher runs one on a Slurm node."""
    import ray

    Singleton.set_state(singleton_state)
    setup_globals()
    with open_dict(sweep_config.hydra.job):
        sweep_config.hydra.job.id = ray.get_runtime_context().get_task_id()
    return run_job(hydra_context=hydra_context, task_function=task_function, config=sweep_config,
                   job_dir_key="hydra.sweep.dir", job_subdir_key="hydra.sweep.subdir")


class RayLauncher(Launcher):
    def __init__(self, address: str = "auto", num_cpus: float = 1, max_retries: int = 0,
                 init: dict | None = None) -> None:
        self.address, self.num_cpus, self.max_retries = address, num_cpus, max_retries
        self.init = dict(init or {})
        self.config: DictConfig | None = None
        self.hydra_context: HydraContext | None = None
        self.task_function: TaskFunction | None = None

    def setup(self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig) -> None:
        self.config, self.hydra_context, self.task_function = config, hydra_context, task_function

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        import ray

        assert self.config is not None and self.hydra_context is not None and self.task_function is not None
        setup_globals()
        if not ray.is_initialized():
            ray.init(address=self.address, log_to_driver=True, **self.init)
        sweep_dir = Path(str(self.config.hydra.sweep.dir)).absolute()
        sweep_dir.mkdir(parents=True, exist_ok=True)
        log.info(f"Ray sweep output dir : {sweep_dir} (Ray at {ray.get_runtime_context().gcs_address})")
        task = ray.remote(_run).options(num_cpus=self.num_cpus, max_retries=self.max_retries)
        refs, labels = [], []
        for i, overrides in enumerate(job_overrides):
            num = initial_job_idx + i
            labels.append(f"#{num} ({' '.join(filter_overrides(overrides))})")
            log.info(f"\t{labels[-1]}")
            # Composed here, its sweep dir made absolute against this process's cwd: a worker starts elsewhere.
            sweep_config = self.hydra_context.config_loader.load_sweep_config(self.config, list(overrides))
            with open_dict(sweep_config.hydra):
                sweep_config.hydra.job.num = num
                sweep_config.hydra.sweep.dir = str(Path(str(sweep_config.hydra.sweep.dir)).absolute())
            refs.append(task.remote(self.hydra_context, self.task_function, sweep_config, Singleton.get_state()))
        return [self._get(ref, label, list(o)) for ref, label, o in zip(refs, labels, job_overrides, strict=True)]

    @staticmethod
    def _get(ref: Any, label: str, overrides: list[str]) -> JobReturn:
        import ray

        try:
            return ray.get(ref)
        except ray.exceptions.RayError as e:  # the worker died (killed, out of memory, its node lost)
            log.error(f"job {label} ended without a result: {type(e).__name__}: {str(e).splitlines()[0]}")
            return JobReturn(overrides=overrides, status=JobStatus.COMPLETED, _return_value=None)
