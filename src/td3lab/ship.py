"""``td3lab ship``: a study's completed runs, copied into the repository's ``results/`` to be committed.

Each run keeps what the analysis reads and what says where it came from: config.yaml, status.json,
provenance.json and the three CSVs; no checkpoint, except the final actor (about 0.5 MB) of the
configurations named, so ``td3lab enjoy`` can show the shipped policy. Runs that have not completed
are left where they are; a run already shipped is copied again only if it changed.

A shipped run is never replaced by a run of another step budget: a Stage-1 run extended in place (300k ->
1M, ``train.keep_buffer``) ships elsewhere (``--to results/<study>_1m --only baseline``), and the 300k
comparison the shipped report makes stays. Every conflict is named before anything is copied.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

SHIPPED = ("config.yaml", "status.json", "provenance.json", "episodes.csv", "evals.csv", "losses.csv")
FINAL_ACTOR = "actor_final.pt"


class ShipConflict(ValueError):
    """Shipping would replace a shipped run with a run of another step budget."""


def _budget(status: dict) -> int | None:
    return status.get("total_steps")


def _steps(n: int | None) -> str:
    return "an unknown" if n is None else f"{n:,}"


def ship(study: Path, dest: Path, actors: set[str], only: set[str] | None = None) -> list[str]:
    """Copy every completed run under ``study`` (of the names in ``only``, if given) to the same relative place
    under ``dest``; one line a run. Raises ShipConflict, copying nothing, where a run shipped there before has
    another step budget than the run that would replace it."""
    runs = []
    for status_path in sorted(Path(study).rglob("status.json")):
        status = json.loads(status_path.read_text())
        if only is None or status.get("name") in only:
            runs.append((status_path.parent, status))
    conflicts = []
    for run, status in runs:
        shipped = Path(dest) / run.relative_to(study) / "status.json"
        if status.get("state") == "completed" and shipped.is_file():
            before = json.loads(shipped.read_text())
            if _budget(before) != _budget(status):
                conflicts.append(f"{shipped.parent} holds a {_steps(_budget(before))}-step run; {run} is a "
                                 f"{_steps(_budget(status))}-step run")
    if conflicts:
        raise ShipConflict("; ".join(conflicts) + ". A shipped run is not replaced by one of another budget: ship "
                           "it elsewhere (--to results/<study>_<budget>, with --only <name>)")
    lines = []
    if (Path(study) / "multirun.yaml").is_file():  # the sweep's own order of configurations, for the report
        Path(dest).mkdir(parents=True, exist_ok=True)
        shutil.copy2(Path(study) / "multirun.yaml", Path(dest) / "multirun.yaml")
    for run, status in runs:
        rel = run.relative_to(study)
        if status.get("state") != "completed":
            lines.append(f"{rel}: {status.get('state')} at step {status.get('global_step')}, not shipped")
            continue
        out = Path(dest) / rel
        if (out / "status.json").is_file() and (out / "status.json").read_bytes() == (run / "status.json").read_bytes():
            lines.append(f"{rel}: already shipped")
            continue
        tmp = out.with_name(f".{out.name}.shipping")
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        for name in SHIPPED:
            if (run / name).is_file():
                shutil.copy2(run / name, tmp / name)
        if status.get("name") in actors:
            import torch

            state = torch.load(run / "checkpoints" / "latest.pt", map_location="cpu", weights_only=False)
            (tmp / "checkpoints").mkdir()
            actor = {k: v.clone() for k, v in state["agent"]["actor"].items()}
            torch.save({"actor": actor}, tmp / "checkpoints" / FINAL_ACTOR)
        shutil.rmtree(out, ignore_errors=True)
        tmp.rename(out)
        lines.append(f"{rel}: shipped (completed at step {status['global_step']}, last eval {status['last_eval']:.1f})")
    return lines
