"""Sweep glue: the sweep configs in ConfigStore, one record a job, the table of runs.

A multirun job never raises (a failing run must not stop the others): it writes
a small record into ``<sweep dir>/.td3lab_jobs/``, and the ``SweepReport``
callback prints the table of every run at the end and fails the sweep if any
run did not complete. ``td3lab status`` builds the same kind of table from the
runs' ``status.json`` at any time.
"""

from __future__ import annotations

import json
import shutil
import sys
from contextlib import ExitStack
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from td3lab import schema
from td3lab.atomic import atomic_write
from td3lab.progress import steps_left
from td3lab.schema import COMPLETED, PROCESS_GONE, RUNNING, SILENT, status_age_s, stop_reason
from td3lab.text import num as _num

JOBS_DIR = ".td3lab_jobs"


def register_sweeps(sweeps_dir: Path) -> None:
    """Every ``sweeps/*.yaml`` as option of the ``sweep`` group (``+sweep=NAME``), at the global package."""
    from hydra.core.config_store import ConfigStore

    cs = ConfigStore.instance()
    for path in sorted(sweeps_dir.glob("*.yaml")):
        cs.store(group="sweep", name=path.stem, node=OmegaConf.load(path), package="_global_")


def record_job(sweep_dir: str | Path, job_num: int, record: dict[str, Any]) -> None:
    jobs = Path(sweep_dir) / JOBS_DIR
    jobs.mkdir(parents=True, exist_ok=True)
    data = json.dumps(record, sort_keys=True).encode()
    atomic_write(jobs / f"{job_num:05d}.json", lambda f: f.write(data))


def read_jobs(sweep_dir: str | Path) -> list[dict[str, Any]]:
    """Every job's record, with its number (``job``) from the record's file name."""
    return [{**json.loads(p.read_text()), "job": int(p.stem)}
            for p in sorted((Path(sweep_dir) / JOBS_DIR).glob("*.json"))]


BASIC_SWEEPER = "hydra._internal.core_plugins.basic_sweeper.BasicSweeper"
NO_RECORD = "no record"


def expected_jobs(config: DictConfig) -> list[str] | None:
    """The overrides of every job a sweep launches, in the order its jobs are numbered, as Hydra's basic sweeper
    expands them (its params, then the command line's); None under another sweeper, or a sweep this cannot
    expand without Hydra's config loader (``glob``)."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    if OmegaConf.select(config, "hydra.sweeper._target_") != BASIC_SWEEPER:
        return None
    params = OmegaConf.select(config, "hydra.sweeper.params") or {}
    lines = [*(f"{k}={v}" for k, v in params.items()), *config.hydra.overrides.task]
    try:
        (batch,) = BasicSweeper.split_arguments(OverridesParser.create().parse_overrides(lines), None)
    except (HydraException, ValueError):
        return None
    return [" ".join(job) for job in batch]


def missing_records(jobs: list[dict[str, Any]], expected: list[str] | None,
                    study: str | None = None) -> list[dict[str, Any]]:
    """A record for each launched job that wrote none: its process ended before it could report (killed, out of
    memory, its node lost), or it ran where its sweep dir is not. Without ``expected``, a sweep with no record
    at all is one such job."""
    if expected is None:
        if jobs:
            return []
        expected = ["(the sweep's jobs)"]
    seen = {j["job"] for j in jobs}
    out = []
    for num, overrides in enumerate(expected):
        if num in seen:
            continue
        values = dict(kv.split("=", 1) for kv in overrides.split() if "=" in kv)
        seed = values.get("seed", "")
        out.append({"job": num, "study": study, "name": values.get("ablation", "-"),
                    "seed": int(seed) if seed.isdigit() else None, "state": NO_RECORD, "global_step": 0,
                    "total_steps": "?",
                    "error": f"job {num} ({overrides}) left no record: its process ended without reporting "
                             "(killed, out of memory, or its node lost; under a cluster launcher, also a sweep dir "
                             "the job could not reach); run the same command to resume it"})
    return out


class SweepReport(Callback):
    """Clears the job records when a sweep starts; prints the table at its end and gives the verdict.

    Hydra turns an exception in a callback into a warning, but lets SystemExit through: a sweep with a run
    that did not complete exits 1 from here, the last thing a multirun does. A launched job that wrote no
    record is such a run: the sweep is never read as complete from fewer records than it launched jobs. Under
    the joblib launcher, a SIGTERM, SIGUSR1 or SIGUSR2 to the sweep's process stops its runs (``ForwardStops``).
    """

    def __init__(self) -> None:
        self.expected: list[str] | None = None
        self.stops = ExitStack()  # holds ForwardStops while a joblib sweep runs: a stop signal reaches its jobs

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        refused = refused_sweep_keys(config)
        if refused:
            print(f"td3lab-train: config error: a sweep over {', '.join(refused)} would put every value into one run "
                  "dir: these keys are not part of a run's identity (conf/config.yaml, override_dirname's "
                  "exclude_keys); sweep keys that change what is computed, or launch each value with its own "
                  "study=", file=sys.stderr, flush=True)
            raise SystemExit(2)
        self.expected = expected_jobs(config)
        shutil.rmtree(Path(config.hydra.sweep.dir) / JOBS_DIR, ignore_errors=True)
        if "joblib" in str(OmegaConf.select(config, "hydra.launcher._target_")):  # the jobs run on this machine
            from td3lab.signals import ForwardStops

            self.stops.enter_context(ForwardStops(Path(config.hydra.sweep.dir) / JOBS_DIR))

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        self.stops.close()
        jobs = read_jobs(config.hydra.sweep.dir)
        jobs += missing_records(jobs, self.expected, config.get("study"))
        print(format_table(jobs, live=False), flush=True)
        if any(j["state"] != COMPLETED for j in jobs):
            print(f"td3lab-train: {failure_summary(jobs)}", file=sys.stderr, flush=True)
            raise SystemExit(1)


def failure_summary(jobs: list[dict[str, Any]]) -> str:
    """One line for the runs of a sweep that did not complete, one part an error: the runs that share an error
    (a bad override fails every run the same way) are named once, beside it."""
    bad = [j for j in jobs if j["state"] != COMPLETED]
    runs_of: dict[str, list[str]] = {}
    for j in bad:
        runs_of.setdefault(str(j.get("error")), []).append(f"{j['name']} seed {j['seed']}")
    parts = [f"{'every run' if len(runs) == len(jobs) > 1 else ', '.join(runs)}: {error}"
             for error, runs in runs_of.items()]
    return f"sweep failed: {len(bad)} of {len(jobs)} runs did not complete: " + "; ".join(parts)


# The keys a sweep may vary although override_dirname leaves them out: the run dir's path names them itself
# (runs/<study>/<name>/<overrides>/seed_<seed>; an ablation sets the name).
DIR_KEYS = frozenset({"seed", "ablation", "name"})


def refused_sweep_keys(config: DictConfig) -> list[str]:
    """Keys swept over several values (on the command line or in the sweep's params) that the run dir's path
    leaves out: every value of such a key would land in one run dir."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    excluded = set(config.hydra.job.config.override_dirname.exclude_keys) - DIR_KEYS
    params = OmegaConf.select(config, "hydra.sweeper.params") or {}
    lines = [*config.hydra.overrides.task, *(f"{k}={v}" for k, v in params.items() if isinstance(v, str))]
    parser = OverridesParser.create()
    refused = set()
    for line in lines:
        try:
            (override,) = parser.parse_overrides([line])
        except HydraException:
            continue  # not ours to judge: Hydra reports it
        if override.is_sweep_override() and override.key_or_group in excluded:
            refused.add(override.key_or_group)
    return sorted(refused)


def _duration(seconds: float | None) -> str:
    if seconds is None:
        return "-"
    m, s = divmod(int(seconds), 60)
    h, m = divmod(m, 60)
    return f"{h}:{m:02d}:{s:02d}"


def _final_score(row: dict[str, Any]) -> float | None:
    """A completed run's final score as the report defines it (the mean of its last <=10 evaluations within its last
    20% of steps), so that the table and the report name one figure alike; None before it completes."""
    if row.get("state") != COMPLETED or not row.get("run_dir"):
        return None
    from td3lab.analysis.stats import final_score_of

    try:
        return final_score_of(row["run_dir"])
    except (OSError, ValueError, KeyError):
        return None


def format_table(rows: list[dict[str, Any]], live: bool = True) -> str:
    """One line a run, sorted by ablation then seed; ``live`` adds steps/s and ETA of running runs. "last eval" is
    the last evaluation's mean, "final score" the report's (``_final_score``)."""
    with_study = len({r.get("study") for r in rows}) > 1
    with_overrides = any(r.get("overrides") for r in rows)
    header = (["study"] * with_study + ["ablation"] + ["overrides"] * with_overrides
              + ["seed", "state", "steps", "last eval", "final score", "best eval", "wall"])
    if live:
        header += ["steps/s", "ETA"]
    lines = [header]
    for r in sorted(rows, key=lambda r: (str(r.get("study")), str(r.get("name")), str(r.get("overrides")),
                                         r.get("seed") or 0)):
        state = r.get("state", "?")
        reason = stop_reason(r, r.get("run_dir")) if live else None
        if reason == PROCESS_GONE:
            state = "stopped (its process is gone)"
        elif reason == SILENT:
            state = f"stopped (silent {_duration(status_age_s(r))})"
        steps = f"{r.get('global_step', 0)}/{r.get('total_steps', '?')}"
        line = [str(r.get("study"))] * with_study + [str(r.get("name"))]
        line += [str(r.get("overrides") or "-")] * with_overrides
        line += [str(r.get("seed")), state, steps, _num(r.get("last_eval")), _num(_final_score(r)),
                 _num(r.get("best_eval")), _duration(r.get("wall_s"))]
        if live:
            rate = r.get("steps_per_s")
            running = r.get("state") == RUNNING and rate
            eta = steps_left(r["global_step"], r["total_steps"], r.get("episodes") or 0,
                             r.get("total_episodes")) / rate if running else None
            line += [_num(rate, 0) if running else "-", _duration(eta)]
        lines.append(line)
    widths = [max(len(row[i]) for row in lines) for i in range(len(header))]
    out = ["  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip() for row in lines]
    done = sum(r.get("state") == COMPLETED for r in rows)
    out.append(f"{done} of {len(rows)} runs completed")
    return "\n".join(out)


def find_statuses(path: str | Path) -> list[dict[str, Any]]:
    """The status.json of every run under ``path`` (a run dir, a study, or several studies)."""
    rows = []
    for p in (d / schema.STATUS for d in schema.run_dirs(path) if (d / schema.STATUS).is_file()):
        try:
            status = json.loads(p.read_text())
        except json.JSONDecodeError:
            continue
        rows.append({**status, "run_dir": str(p.parent)})
    return rows
