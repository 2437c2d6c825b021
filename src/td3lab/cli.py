"""``td3lab-train``, the Hydra app over conf/ (the tools around the run dirs, ``td3lab``, are in tools.py):
compose, call train.run, turn known errors into one line and an exit code.

Exit codes: 0 done (or already completed), 1 the run failed (a non-finite loss,
a crash), 2 bad input (a config value, an override, an unknown group option),
130 interrupted.
"""

from __future__ import annotations

import os
import re
import sys
import traceback
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.errors import HydraException
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from td3lab import schema
from td3lab.config import ConfigError, check_keys, keys_allowed, register_configs
from td3lab.paths import CONF_DIR, SWEEPS_DIR
from td3lab.rundir import DamagedFile, NoLoadableCheckpoint, RunDir, RunDirBusy, io_error_message
from td3lab.sweep import JOBS_DIR, record_job, register_sweeps
from td3lab.text import num as _num


def _hydra_files(cfg: DictConfig) -> dict[str, str]:
    hc = HydraConfig.get()
    return {
        "config.yaml": OmegaConf.to_yaml(cfg),
        "hydra.yaml": OmegaConf.to_yaml({"hydra": hc}),
        "overrides.yaml": OmegaConf.to_yaml(hc.overrides.task),
    }


def _remove_if_empty(path: Path, stop: Path | None = None) -> None:
    """Remove ``path`` and then each parent while it is empty, never ``stop`` (the launch's cwd) or above it:
    the folders Hydra made for a launch that was refused (runs/<study>/<name>/seed_<k>)."""
    stop = (stop or Path.cwd()).resolve()
    path = path.resolve()
    while path != stop and stop in path.parents:
        try:
            path.rmdir()
        except OSError:
            return
        path = path.parent


def _with_status(record: dict, run_dir: Path, error: str) -> dict:
    """A sweep's record of a run that ended early: what its status.json says (where it has one), and the error."""
    return {**record, **(RunDir(run_dir).read_status() or {}), "error": error}


def _record(cfg: DictConfig, run_dir: Path, state: str) -> dict:
    """A sweep's record of one run before it has trained: its name, seed, run dir and ``state``."""
    return {"name": cfg.get("name"), "seed": cfg.get("seed"), "run_dir": str(run_dir), "state": state,
            "global_step": 0, "total_steps": cfg.train.total_steps,
            "overrides": HydraConfig.get().job.override_dirname if HydraConfig.initialized() else ""}


def _not_started(cfg: DictConfig, run_dir: Path, signal_name: str) -> dict:
    """The record of a sweep's job that began after the sweep was asked to stop: it did not train."""
    _remove_if_empty(run_dir)  # Hydra made it for this job; a run dir with a run in it stays as it is
    record = _with_status(_record(cfg, run_dir, schema.INTERRUPTED), run_dir,
                          f"not started: the sweep was stopped by {signal_name}; run the same command to resume")
    if record["state"] == schema.COMPLETED:  # completed before: the sweep's table counts it so
        return {**record, "error": None}
    return {**record, "state": schema.INTERRUPTED}  # never a stale "running" of a run killed earlier


def _train_one(cfg: DictConfig, run_dir: Path) -> tuple[int, dict]:
    """Train one run; return its exit code and the record a sweep's table shows."""
    from td3lab import train
    from td3lab.losses import TrainingDiverged
    from td3lab.signals import Stopped

    record = _record(cfg, run_dir, schema.FAILED)
    try:
        check_keys(OmegaConf.to_container(cfg, resolve=False))
        status, already = train.run(OmegaConf.to_object(cfg), run_dir, _hydra_files(cfg))
    except RunDirBusy as e:
        print(f"td3lab-train: {e}", file=sys.stderr)
        return 2, {**record, "state": "held elsewhere", "error": str(e)}
    except Stopped as e:
        print(f"td3lab-train: {run_dir}: {e}", file=sys.stderr, flush=True)
        e.hand_over()
        return 128 + e.signum, _with_status(record, run_dir, str(e))
    except DamagedFile as e:
        print(f"td3lab-train: {e}", file=sys.stderr)
        return 1, {**record, "error": str(e)}
    except NoLoadableCheckpoint as e:
        print(f"td3lab-train: run failed in {run_dir}: {e}", file=sys.stderr)
        return 1, _with_status(record, run_dir, str(e))
    except OSError as e:
        message = io_error_message(e, run_dir)
        print(f"td3lab-train: {message}", file=sys.stderr)
        return 1, _with_status(record, run_dir, message)
    except (ConfigError, OmegaConfBaseException) as e:
        print(f"td3lab-train: config error: {e}", file=sys.stderr)
        _remove_if_empty(run_dir)  # Hydra made it for this launch; leave nothing behind
        return 2, {**record, "error": f"config error: {e}"}
    except TrainingDiverged as e:
        print(f"td3lab-train: run failed in {run_dir}: {e}", file=sys.stderr)
        return 1, _with_status(record, run_dir, str(e))
    except KeyboardInterrupt:
        print(f"td3lab-train: interrupted; run the same command to resume {run_dir}", file=sys.stderr)
        raise SystemExit(130) from None
    except Exception as e:
        traceback.print_exc()
        recorded = (RunDir(run_dir).read_status() or {}).get("error")  # said only where it is true
        where = "status.json has the error" if recorded else "the traceback above is all there is"
        print(f"td3lab-train: run failed in {run_dir} ({where})", file=sys.stderr)
        return 1, _with_status(record, run_dir, f"{type(e).__name__}: {e}")

    state = "already completed" if already else status["state"]
    print(f"td3lab-train: {run_dir}: {state} at step {status['global_step']}, "
          f"{status['episodes']} episodes, last eval {_num(status['last_eval'])}, "
          f"best eval {_num(status['best_eval'])}, {status['wall_s']:.0f} s", flush=True)
    return 0, {**record, **status, "run_dir": str(run_dir), "overrides": record["overrides"]}


def _train_task(cfg: DictConfig) -> float | None:
    """One run; returns its final score (None unless it completed), which Hydra's tuning sweepers optimise."""
    hc = HydraConfig.get()
    run_dir = Path(hc.runtime.output_dir)
    if hc.mode != RunMode.MULTIRUN:
        code, record = _train_one(cfg, run_dir)
        if code:
            raise SystemExit(code)
    else:
        from contextlib import nullcontext

        from td3lab.signals import defer_stops, forwarded_here, job_running, stop_asked

        jobs = Path(hc.sweep.dir) / JOBS_DIR
        worker = forwarded_here(jobs)  # a joblib worker, which the sweep passes its stop signals on to
        if worker:
            defer_stops()  # a stop that reaches it before the loop: kept for the loop, not the worker's end
        with job_running(jobs, hc.job.num) if worker else nullcontext():
            asked = stop_asked(jobs)
            if asked:  # the sweep was stopped before this job began: it does not start
                record = _not_started(cfg, run_dir, asked)
            else:
                code, record = _train_one(cfg, run_dir)
        # One failing run must not stop the others: the sweep's end reports it.
        record_job(hc.sweep.dir, hc.job.num, record)
    from td3lab.analysis.stats import final_score_of

    return final_score_of(run_dir)


def _one_line(ex: BaseException) -> str:
    """Hydra's multi-line composition errors, condensed to the lines that name the key and the options."""
    noise = ("full_key:", "reference_type", "object_type", "Config search path", "provider=",
             "Set the environment variable", "To append to your config use")  # '+' refuses unknown keys too
    parts: list[str] = []
    for e in (ex, ex.__cause__):
        for line in str(e or "").splitlines():
            line = line.strip()
            if line and not line.startswith(noise) and line not in parts:
                parts.append(line)
    text = "; ".join(parts)
    unknown = re.search(r"Could not override '([\w.]+)'", text)
    if unknown and "not in" in text:  # a misspelt key: say what its section has
        text += f"; {keys_allowed(unknown.group(1))}"
    return text.replace(":;", ":").replace(".;", ";")


def train_main() -> None:
    """``td3lab-train``: the Hydra app over conf/."""
    if not CONF_DIR.is_dir():
        print(f"td3lab-train: no config directory at {CONF_DIR} (reinstall td3lab: pip install . or -e .)",
              file=sys.stderr)
        raise SystemExit(2)
    register_configs()
    register_sweeps(SWEEPS_DIR)
    app = hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="config")(_train_task)
    user_wants_trace = bool(os.environ.get("HYDRA_FULL_ERROR"))
    # Let Hydra's composition errors reach us as exceptions, to print them as one line.
    os.environ["HYDRA_FULL_ERROR"] = "1"
    try:
        app()
    except HydraException as ex:
        if user_wants_trace:
            raise
        print(f"td3lab-train: config error: {_one_line(ex)}", file=sys.stderr)
        raise SystemExit(2) from None
    except OSError as ex:  # Hydra's own mkdir of the run dir, before td3lab runs
        if user_wants_trace:
            raise
        print(f"td3lab-train: cannot create the run dir: {io_error_message(ex, Path(ex.filename or '.'))}",
              file=sys.stderr)
        raise SystemExit(1) from None
