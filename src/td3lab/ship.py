"""``td3lab ship``: a study's completed runs, copied into the repository's ``results/`` to be committed.

Each run keeps what the analysis reads and what says where it came from: config.yaml, status.json,
provenance.json and the three CSVs; no checkpoint, except the final actor (about 0.5 MB) of the
configurations named, so ``td3lab enjoy`` can show the shipped policy. Runs that have not completed
are left where they are; a run already shipped is copied again only if it changed.

A shipped run is never replaced by a run of another step budget: a Stage-1 run extended in place (300k ->
1M, ``train.keep_buffer``) is left out, named, and ships elsewhere (``--to results/<study>_1m --only
baseline``), so the 300k comparison the shipped report makes stays; the other runs ship as usual.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from td3lab import schema

SHIPPED = (schema.CONFIG, schema.STATUS, schema.PROVENANCE, schema.EPISODES, schema.EVALS, schema.LOSSES)


def _budget(run: Path, status: dict) -> tuple[int | None, int | None]:
    """A run's budgets (steps, episodes): its status's total_steps and total_episodes, else its config's."""
    try:
        train = (yaml.safe_load((run / schema.CONFIG).read_text()) or {}).get("train", {})
    except (OSError, yaml.YAMLError, AttributeError):
        train = {}
    return (status.get("total_steps", train.get("total_steps")),
            status.get("total_episodes", train.get("total_episodes")))


def _steps(budget: tuple[int | None, int | None]) -> str:
    steps, episodes = budget
    text = "an unknown-step" if steps is None else f"a {steps:,}-step"
    return text + ("" if episodes is None else f", {episodes:,}-episode")


@dataclass
class Shipped:
    lines: list[str] = field(default_factory=list)  # one a run: shipped, already shipped, not shipped (why)
    conflicts: list[str] = field(default_factory=list)  # runs left alone: a shipped run of another budget is there


def ship(study: Path, dest: Path, actors: set[str], only: set[str] | None = None) -> Shipped:
    """Copy every completed run under ``study`` (of the names in ``only``, if given) to the same relative place
    under ``dest``. A run whose place holds a shipped run of another step budget is left alone, and named in
    ``conflicts``: the shipped run stays as it was."""
    runs = []
    for run in schema.run_dirs(study):
        if not (run / schema.STATUS).is_file():
            continue  # not started yet: nothing to ship
        status = json.loads((run / schema.STATUS).read_text())
        if only is None or status.get("name") in only:
            runs.append((run, status))
    result = Shipped()
    source_order = Path(study) / schema.MULTIRUN  # the sweep's own order of configurations, for the report
    dest_order = Path(dest) / schema.MULTIRUN
    kept = dest_order.is_file() and set(schema.sweep_ablations(source_order)) <= set(schema.sweep_ablations(dest_order))
    if runs and source_order.is_file() and not kept:
        Path(dest).mkdir(parents=True, exist_ok=True)  # a sweep of fewer names (Stage 2) keeps the study's order
        shutil.copy2(source_order, dest_order)
    for run, status in runs:
        rel = run.relative_to(study)
        if status.get("state") != schema.COMPLETED:
            result.lines.append(f"{rel}: {status.get('state')} at step {status.get('global_step')}, not shipped")
            continue
        out = Path(dest) / rel
        if (out / schema.STATUS).is_file():
            if (out / schema.STATUS).read_bytes() == (run / schema.STATUS).read_bytes():
                result.lines.append(f"{rel}: already shipped")
                continue
            before = _budget(out, json.loads((out / schema.STATUS).read_text()))
            if before != _budget(run, status):
                result.conflicts.append(f"{out} holds {_steps(before)} run; {run} is "
                                        f"{_steps(_budget(run, status))} run: left as shipped")
                continue
        tmp = out.with_name(f".{out.name}.shipping")
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        for name in SHIPPED:
            if (run / name).is_file():
                shutil.copy2(run / name, tmp / name)
        if status.get("name") in actors:
            import torch

            state = torch.load(run / schema.CHECKPOINTS / schema.LATEST, map_location="cpu", weights_only=False)
            (tmp / schema.CHECKPOINTS).mkdir()
            actor = {k: v.clone() for k, v in state["agent"]["actor"].items()}
            torch.save({"actor": actor}, tmp / schema.CHECKPOINTS / schema.FINAL_ACTOR)
        shutil.rmtree(out, ignore_errors=True)
        tmp.rename(out)
        result.lines.append(f"{rel}: shipped (completed at step {status['global_step']}, "
                            f"last eval {status['last_eval']:.1f})")
    return result
