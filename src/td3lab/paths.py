"""Where td3lab's own configs are: conf/ and sweeps/, inside the package when installed from a wheel, else at the
repository root (an editable install). Imported by the entry points and the benchmark alike, so neither imports
the other."""

from __future__ import annotations

from pathlib import Path


def shipped(name: str) -> Path:
    """conf/ or sweeps/: inside the package when installed from a wheel, else at the repository root (editable)."""
    here = Path(__file__).resolve().parent
    return here / name if (here / name).is_dir() else here.parents[1] / name


CONF_DIR = shipped("conf")
SWEEPS_DIR = shipped("sweeps")
