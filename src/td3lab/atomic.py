"""Atomic writes: a crash at any point leaves either the old file or the new one, never a part of either."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import IO


def name_path(e: OSError, path: Path) -> OSError:
    """Errors from write() and fsync() carry no file name: add the one being written."""
    if e.filename is None:
        e.filename = str(path)
    return e


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write(path: Path, write: Callable[[IO[bytes]], None], keep_old_as: Path | None = None) -> None:
    """Write ``path`` so that a crash at any point leaves either the old file or the new one.

    With ``keep_old_as``, the old file is first renamed there (a crash between the two renames leaves it
    there and no ``path``: a reader falls back to it).
    """
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        if keep_old_as is not None and path.exists():
            os.replace(path, keep_old_as)
        os.replace(tmp, path)
    except OSError as e:
        raise name_path(e, path) from None
    finally:
        if tmp.exists():
            tmp.unlink()
    _fsync_dir(path.parent)
