"""Where a run or a measurement came from: the td3lab commit, the library versions, the machine."""

from __future__ import annotations

import os
import platform
import socket
import subprocess
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path

SOURCE_ROOT = Path(__file__).resolve().parents[2]


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _git(*args: str) -> str | None:
    try:
        out = subprocess.run(["git", "-C", str(SOURCE_ROOT), *args], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def source_commit() -> dict:
    """The td3lab commit this code came from, and whether tracked files differed from it (dirty)."""
    commit = _git("rev-parse", "HEAD") if (SOURCE_ROOT / ".git").exists() else None
    if commit is None:
        return {"commit": None, "dirty": None, "source": "installed package (no git checkout)"}
    return {"commit": commit, "dirty": bool(_git("status", "--porcelain", "--untracked-files=no")),
            "source": str(SOURCE_ROOT)}


def _version(package: str) -> str | None:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return None


def provenance() -> dict:
    """One launch's record: code, libraries, machine, time."""
    return {
        "launched_at": datetime.now(UTC).isoformat(),
        **source_commit(),
        "td3lab": _version("td3lab"),
        "python": platform.python_version(),
        "torch": _version("torch"),
        "gymnasium": _version("gymnasium"),
        "numpy": _version("numpy"),
        "box2d": _version("box2d"),
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "host": socket.gethostname(),
        "platform": platform.platform(),
    }
