"""Thin entry points: parse, call one function, turn known errors into one line and an exit code.

Exit codes: 0 done (or already completed), 1 the run failed (a non-finite loss,
a crash), 2 bad input (a config value, an override, an unknown group option),
130 interrupted.
"""

from __future__ import annotations

import os
import sys
import traceback
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.errors import HydraException
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from td3lab.config import ConfigError, register_configs

# conf/ sits at the repository root beside src/; an editable install finds it from any working directory.
CONF_DIR = Path(__file__).resolve().parents[2] / "conf"


def _hydra_files(cfg: DictConfig) -> dict[str, str]:
    hc = HydraConfig.get()
    return {
        "config.yaml": OmegaConf.to_yaml(cfg),
        "hydra.yaml": OmegaConf.to_yaml({"hydra": hc}),
        "overrides.yaml": OmegaConf.to_yaml(hc.overrides.task),
    }


def _remove_if_empty(path: Path) -> None:
    try:
        path.rmdir()
    except OSError:
        pass


def _train_task(cfg: DictConfig) -> None:
    from td3lab import train

    run_dir = Path(HydraConfig.get().runtime.output_dir)
    try:
        status, already = train.run(OmegaConf.to_object(cfg), run_dir, _hydra_files(cfg))
    except (ConfigError, OmegaConfBaseException) as e:
        print(f"td3lab-train: config error: {e}", file=sys.stderr)
        _remove_if_empty(run_dir)  # Hydra made it for this launch; leave nothing behind
        raise SystemExit(2) from None
    except train.TrainingDiverged as e:
        print(f"td3lab-train: run failed in {run_dir}: {e}", file=sys.stderr)
        raise SystemExit(1) from None
    except KeyboardInterrupt:
        print(f"td3lab-train: interrupted; run the same command to resume {run_dir}", file=sys.stderr)
        raise SystemExit(130) from None
    except Exception:
        traceback.print_exc()
        print(f"td3lab-train: run failed in {run_dir} (status.json has the error)", file=sys.stderr)
        raise SystemExit(1) from None

    def fmt(x: float | None) -> str:
        return "-" if x is None else f"{x:.1f}"

    state = "already completed" if already else status["state"]
    print(f"td3lab-train: {run_dir}: {state} at step {status['global_step']}, "
          f"{status['episodes']} episodes, last eval {fmt(status['last_eval'])}, "
          f"best eval {fmt(status['best_eval'])}, {status['wall_s']:.0f} s")


def _one_line(ex: BaseException) -> str:
    """Hydra's multi-line composition errors, condensed to the lines that name the key and the options."""
    noise = ("full_key:", "reference_type", "object_type", "Config search path", "provider=",
             "Set the environment variable")
    parts: list[str] = []
    for e in (ex, ex.__cause__):
        for line in str(e or "").splitlines():
            line = line.strip()
            if line and not line.startswith(noise) and line not in parts:
                parts.append(line)
    text = "; ".join(parts)
    return text.replace(":;", ":").replace(".;", ";")


def train_main() -> None:
    """``td3lab-train``: the Hydra app over conf/."""
    if not CONF_DIR.is_dir():
        print(f"td3lab-train: no config directory at {CONF_DIR} (install with 'pip install -e .')",
              file=sys.stderr)
        raise SystemExit(2)
    register_configs()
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
