"""A Hydra sweeper that tunes a td3lab configuration with current Optuna, its study kept in SQLite.

Why not ``hydra-optuna-sweeper``: its 1.3.0 pins Optuna 2.10, whose SQLite storage fails under SQLAlchemy 2,
and it asks for ``n_trials`` more trials at every launch. Here:

- the search is persistent: the study lives in ``<sweep dir>/optuna.db``; the same command again brings it to
  ``n_trials`` trials in all (finished trials are never repeated);
- a trial killed mid-run (the search was stopped) is asked again with the same parameters: the same run dir,
  so the run resumes from its checkpoint;
- each trial is a normal td3lab run through the configured launcher (joblib here, submitit on Slurm), its
  sampled values in its run dir's name; its value is the run's final score (td3lab's definition);
- the sampler is Optuna's TPE, seeded (``seed`` plus the trials already in the study, so that a continued
  search does not draw its first values again); the best trial is printed at the end and written to best.yaml.
"""

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Optional  # noqa: UP035  (OmegaConf reads these annotations at runtime)

from hydra.core.config_store import ConfigStore
from hydra.core.plugins import Plugins
from hydra.plugins.sweeper import Sweeper
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig, OmegaConf


@dataclass
class TD3labOptunaSweeperConf:
    _target_: str = "hydra_plugins.td3lab_optuna_sweeper.sweeper.TD3labOptunaSweeper"
    n_trials: int = 20
    n_jobs: int = 2  # trials launched at once (one batch)
    seed: int = 0  # the TPE sampler's seed
    study_name: str = "tune"
    storage: Optional[str] = None  # noqa: UP045  default: sqlite:///<sweep dir>/optuna.db
    direction: str = "maximize"
    # key -> {low, high, log}: the search space (log-uniform where log is true)
    params: Dict[str, Any] = field(default_factory=dict)  # noqa: UP006


ConfigStore.instance().store(group="hydra/sweeper", name="td3lab_optuna", node=TD3labOptunaSweeperConf,
                             provider="td3lab")


def _fmt(value: float) -> str:
    return f"{value:.6g}"


class TD3labOptunaSweeper(Sweeper):
    def __init__(self, n_trials: int, n_jobs: int, seed: int, study_name: str, storage: str | None, direction: str,
                 params: dict[str, Any]) -> None:
        self.n_trials, self.n_jobs, self.seed = int(n_trials), int(n_jobs), int(seed)
        self.study_name, self.storage, self.direction = study_name, storage, direction
        self.params = {k: dict(v) for k, v in (params or {}).items()}

    def setup(self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig) -> None:
        self.config = config
        self.hydra_context = hydra_context
        self.launcher = Plugins.instance().instantiate_launcher(hydra_context=hydra_context,
                                                               task_function=task_function, config=config)

    def _distributions(self) -> dict:
        import optuna

        out = {}
        for key, spec in self.params.items():
            low, high = float(spec["low"]), float(spec["high"])
            out[key] = optuna.distributions.FloatDistribution(low, high, log=bool(spec.get("log", False)))
        return out

    def sweep(self, arguments: list[str]) -> Any:
        import optuna
        from optuna.trial import TrialState

        optuna.logging.set_verbosity(optuna.logging.WARNING)
        sweep_dir = Path(self.config.hydra.sweep.dir)
        sweep_dir.mkdir(parents=True, exist_ok=True)
        OmegaConf.save(self.config, sweep_dir / "multirun.yaml")
        storage = self.storage or f"sqlite:///{(sweep_dir / 'optuna.db').resolve()}"
        study = optuna.create_study(study_name=self.study_name, storage=storage, direction=self.direction,
                                    load_if_exists=True)
        # Seeded, and reseeded past the trials already in the study: a restarted search would otherwise draw
        # its first random trials again, the very values (and run dirs) it finished before.
        study.sampler = optuna.samplers.TPESampler(seed=self.seed + len(study.trials))
        # Trials left running by a killed search: asked again with the same values (the same run dir resumes).
        # A trial asked again is marked by its successor's "resumes" attribute, through Optuna's public API only.
        for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
            study.tell(t.number, state=TrialState.FAIL)
            study.enqueue_trial(t.params, user_attrs={"resumes": t.number})
        distributions = self._distributions()

        def counted() -> int:
            trials = study.get_trials(deepcopy=False)
            asked_again = {t.user_attrs.get("resumes") for t in trials}
            return sum(t.state == TrialState.COMPLETE or (t.state == TrialState.FAIL and t.number not in asked_again)
                       for t in trials)

        job_idx, returns, unfinished = len(study.trials), [], 0
        while counted() < self.n_trials and not unfinished:
            trials = [study.ask(distributions) for _ in range(min(self.n_jobs, self.n_trials - counted()))]
            batch = [[*arguments, *(f"{k}={_fmt(v)}" for k, v in t.params.items())] for t in trials]
            results = self.launcher.launch(batch, initial_job_idx=job_idx)
            job_idx += len(batch)
            for trial, result in zip(trials, results, strict=True):
                try:
                    value = result.return_value
                except Exception:  # the job raised: a failed trial, the search goes on
                    value = float("nan")
                if value is None:  # not finished (stopped, or its run dir held elsewhere): asked again next time
                    study.tell(trial, state=TrialState.FAIL)
                    study.enqueue_trial(trial.params, user_attrs={"resumes": trial.number})
                    unfinished += 1
                elif not math.isfinite(float(value)):
                    study.tell(trial, state=TrialState.FAIL)
                else:
                    study.tell(trial, float(value))
            returns.append(results)
        if unfinished:
            print(f"td3lab tune: {unfinished} trial(s) did not finish (stopped, or held by another process); "
                  "run the same command to continue the search", file=sys.stderr, flush=True)
        done = [t for t in study.trials if t.state == TrialState.COMPLETE]
        if done:
            best = study.best_trial
            ran_with = {k: float(_fmt(v)) for k, v in best.params.items()}
            OmegaConf.save(OmegaConf.create({"value": best.value, "params": ran_with, "trial": best.number,
                                             "trials_complete": len(done)}), sweep_dir / "best.yaml")
            print(f"td3lab tune: best of {len(done)} trials: final score {best.value:.2f} with "
                  + " ".join(f"{k}={_fmt(v)}" for k, v in best.params.items()) + f" (trial {best.number}); "
                  f"{sweep_dir / 'best.yaml'}", flush=True)
        else:
            print("td3lab tune: no trial completed", file=sys.stderr, flush=True)
        return returns
