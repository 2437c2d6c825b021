"""Run directories -> tidy DataFrames. Reads files only: no torch, nothing from training."""

from __future__ import annotations

import io
import json
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import yaml

LOG_FILES = ("episodes", "evals", "losses")
IDENTITY = ["study", "ablation", "seed"]


class AnalysisError(ValueError):
    """Nothing to analyse at a path, or a file that cannot be read."""


@dataclass
class Runs:
    """Every run found under a path: one row a run in ``runs``; the logs long, with the run's identity."""

    runs: pd.DataFrame
    episodes: pd.DataFrame
    evals: pd.DataFrame
    losses: pd.DataFrame
    varying: list[str]  # config keys whose values differ between runs (beyond study, ablation, seed)

    @property
    def ablations(self) -> list[str]:
        return list(dict.fromkeys(self.runs["ablation"]))


def _flatten(d: dict, prefix: str = "") -> dict:
    out: dict = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = tuple(v) if isinstance(v, list) else v
    return out


def read_log(path: Path) -> pd.DataFrame:
    """A run's CSV as written so far; a torn last line (no newline yet) is dropped."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return pd.DataFrame()
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    if not text.strip():
        return pd.DataFrame()
    try:
        return pd.read_csv(io.StringIO(text))
    except (pd.errors.ParserError, UnicodeDecodeError) as e:
        raise AnalysisError(f"cannot read {path}: {e}") from None


def find_run_dirs(path: str | Path) -> list[Path]:
    path = Path(path)
    if not path.exists():
        raise AnalysisError(f"{path} does not exist")
    if (path / "config.yaml").is_file():
        return [path]
    return sorted(p.parent for p in path.rglob("config.yaml") if (p.parent / "episodes.csv").exists())


def load_runs(path: str | Path) -> Runs:
    """Find every run under ``path`` (one run, a study, several studies) and load its logs."""
    dirs = find_run_dirs(path)
    if not dirs:
        raise AnalysisError(f"no td3lab runs (config.yaml + episodes.csv) under {path}")
    metas, logs = [], {name: [] for name in LOG_FILES}
    for d in dirs:
        try:
            config = yaml.safe_load((d / "config.yaml").read_text())
        except yaml.YAMLError as e:
            raise AnalysisError(f"cannot read {d / 'config.yaml'}: {e}") from None
        try:
            status = json.loads((d / "status.json").read_text())
        except (FileNotFoundError, json.JSONDecodeError):
            status = {}
        flat = _flatten(config)
        meta = {"study": config.get("study"), "ablation": config.get("name"), "seed": config.get("seed"),
                "run_dir": str(d), "state": status.get("state", "unknown"),
                "global_step": status.get("global_step"), "total_steps": flat.get("train.total_steps"),
                "solve_threshold": flat.get("env.solve_threshold"),
                "solve_window": flat.get("env.solve_window", 100), "config": flat}
        metas.append(meta)
        for name in LOG_FILES:
            df = read_log(d / f"{name}.csv")
            if not df.empty:
                df.insert(0, "run_dir", str(d))
                logs[name].append(df)

    runs = pd.DataFrame(metas)
    configs = pd.DataFrame(list(runs.pop("config")))
    skip = {"name", "description", "study", "seed"}
    varying = [c for c in configs.columns if c not in skip and configs[c].astype(str).nunique() > 1]
    runs = pd.concat([runs, configs[varying]], axis=1)
    ident = runs[["run_dir", *IDENTITY, *varying]]

    def tidy(name: str) -> pd.DataFrame:
        if not logs[name]:
            return pd.DataFrame(columns=[*IDENTITY, *varying])
        df = pd.concat(logs[name], ignore_index=True).merge(ident, on="run_dir", how="left")
        front = [*IDENTITY, *varying]
        return df[front + [c for c in df.columns if c not in front]]

    return Runs(runs=runs, episodes=tidy("episodes"), evals=tidy("evals"), losses=tidy("losses"), varying=varying)
