"""Thin entry points: parse, call one function, turn known errors into one line and an exit code.

Exit codes: 0 done (or already completed), 1 the run failed (a non-finite loss,
a crash), 2 bad input (a config value, an override, an unknown group option),
130 interrupted.
"""

from __future__ import annotations

import sys
import traceback
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from td3lab.config import ConfigError, register_configs

# conf/ sits at the repository root beside src/; an editable install finds it from any working directory.
CONF_DIR = Path(__file__).resolve().parents[2] / "conf"


class _Exit(SystemExit):
    """An exit code chosen by td3lab, told apart from Hydra's own exit(1) on a bad override."""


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
        status = train.run(OmegaConf.to_object(cfg), run_dir, _hydra_files(cfg))
    except (ConfigError, OmegaConfBaseException) as e:
        print(f"td3lab-train: config error: {e}", file=sys.stderr)
        _remove_if_empty(run_dir)  # Hydra made it for this launch; leave nothing behind
        raise _Exit(2) from None
    except train.TrainingDiverged as e:
        print(f"td3lab-train: run failed in {run_dir}: {e}", file=sys.stderr)
        raise _Exit(1) from None
    except KeyboardInterrupt:
        print(f"td3lab-train: interrupted; run the same command to resume {run_dir}", file=sys.stderr)
        raise _Exit(130) from None
    except Exception:
        traceback.print_exc()
        print(f"td3lab-train: run failed in {run_dir} (status.json has the error)", file=sys.stderr)
        raise _Exit(1) from None

    def fmt(x: float | None) -> str:
        return "-" if x is None else f"{x:.1f}"

    print(f"td3lab-train: {run_dir}: {status['state']} at step {status['global_step']}, "
          f"{status['episodes']} episodes, last eval {fmt(status['last_eval'])}, "
          f"best eval {fmt(status['best_eval'])}, {status['wall_s']:.0f} s")


def train_main() -> None:
    """``td3lab-train``: the Hydra app over conf/."""
    if not CONF_DIR.is_dir():
        print(f"td3lab-train: no config directory at {CONF_DIR} (install with 'pip install -e .')",
              file=sys.stderr)
        raise SystemExit(2)
    register_configs()
    app = hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="config")(_train_task)
    try:
        app()
    except _Exit:
        raise
    except SystemExit as e:
        # Hydra reports a bad override or an unknown config option itself, then exits 1.
        if e.code == 1:
            raise SystemExit(2) from None
        raise
