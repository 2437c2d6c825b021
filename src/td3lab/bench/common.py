"""What every measurement of the bench shares: the env it measures and its sizes, the training entry point,
running processes side by side, and the machine's description (and its name in results/bench/)."""

from __future__ import annotations

import importlib.util
import os
import platform
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import torch

from td3lab.provenance import cpu_model, source_commit

TRAIN = str(Path(sys.executable).with_name("td3lab-train"))
ENV_ID = "BipedalWalker-v3"
OBS, ACT = 24, 4


def run_all(cmds: list[list[str]]) -> list[str]:
    """Run the commands at once, each in its own process; their stdouts, once all have exited (a failure raises)."""
    procs = [subprocess.Popen(c, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for c in cmds]
    outs = []
    for p in procs:
        out, err = p.communicate()
        if p.returncode != 0:
            raise RuntimeError(f"benchmark run failed: {err[-2000:]}")
        outs.append(out)
    return outs


def sb3_available() -> bool:
    return importlib.util.find_spec("stable_baselines3") is not None


def machine() -> dict:
    versions = {"python": platform.python_version(), "torch": torch.__version__, "numpy": np.__version__}
    if sb3_available():
        import stable_baselines3

        versions["stable_baselines3"] = stable_baselines3.__version__
    return {"cpu": cpu_model(), "cores": os.cpu_count(), **versions, **source_commit()}


def cpu_slug(cpu: str | None = None, cores: int | None = None) -> str:
    """This machine in results/bench/'s file names: its CPU model's words less the marks (``(R)``, ``(TM)``,
    ``CPU``, ``Processor``, the clock after ``@``), lower case, then its cores: ``intel-xeon-2core``."""
    words = re.sub(r"\((r|tm)\)|\b(cpu|processor)\b|@.*$", " ", (cpu or cpu_model()).lower())
    return "-".join([*re.findall(r"[a-z0-9]+", words), f"{cores or os.cpu_count()}core"])
