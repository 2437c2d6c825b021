"""Run directories -> tidy DataFrames, a configuration the unit. Reads files only: no torch, nothing from training.

A *configuration* is a run's name plus every resolved config key whose value differs between the runs loaded
(the env id included), less the keys that do not change what is computed (``schema.NON_IDENTITY_KEYS``: seed,
threads, checkpoint schedules, ...). Its label names only the keys that differ among runs of the same name
(``small_tau``, ``baseline · agent.tau=0.001``), so adding a longer baseline does not relabel the others. Runs
of different envs are never in one statistic: every table and figure is per env.
"""

from __future__ import annotations

import io
import json
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import pandas as pd
import yaml

from td3lab import schema
from td3lab.config import with_added_keys

LOG_FILES = tuple(schema.CSV_FILES)
IDENTITY = ["env_id", "configuration", "seed"]
SEP = " · "


class AnalysisError(ValueError):
    """Nothing to analyse at a path, or a file that cannot be read."""


@dataclass
class Runs:
    """Every run found under a path: one row a run in ``runs``; the logs long, with the run's identity.

    ``order`` lists the configurations: the baseline first, then the study's own order (its sweep's list of
    ablations where a multirun.yaml says it), then by label. ``swept`` is that list of the sweeps themselves,
    runs or not.
    """

    runs: pd.DataFrame
    episodes: pd.DataFrame
    evals: pd.DataFrame
    losses: pd.DataFrame
    varying: list[str]  # identity keys whose values differ between runs
    order: list[str]
    duplicates: list[str] = field(default_factory=list)  # run dirs left out: the same run read twice
    swept: list[str] = field(default_factory=list)  # the ablation names the study's multirun.yaml files list

    @property
    def configurations(self) -> list[str]:
        present = set(self.runs["configuration"])
        return [c for c in self.order if c in present]

    @property
    def envs(self) -> list[str]:
        return list(dict.fromkeys(self.runs["env_id"]))

    def where(self, mask: pd.Series) -> Runs:
        """The runs selected by a boolean mask over ``runs``, with their logs."""
        keep = set(self.runs.loc[mask, "run_dir"])

        def pick(df: pd.DataFrame) -> pd.DataFrame:
            return df[df["run_dir"].isin(keep)] if len(df) else df

        return replace(self, runs=self.runs[mask].reset_index(drop=True), episodes=pick(self.episodes),
                       evals=pick(self.evals), losses=pick(self.losses))

    def env(self, env_id: str) -> Runs:
        return self.where(self.runs["env_id"] == env_id)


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
    if (path / schema.CONFIG).is_file():
        return [path]
    return [d for d in schema.run_dirs(path) if (d / schema.EPISODES).exists()]  # a run that has logged


def run_state(status: dict, now: float | None = None, run_dir: Path | None = None) -> str:
    """The state a reader should believe: a 'running' run that has in fact stopped (schema.stop_reason) is
    stopped."""
    if schema.stop_reason(status, run_dir, now) is not None:
        return schema.STOPPED
    return status.get("state", "unknown")


# Why a run's CPU time is not known (read_provenance's cpu_gap): a launch made by a td3lab that did not record it
# (or no provenance at all), or a launch that has not ended or ended uncaught (SIGKILL, power loss).
CPU_PREDATES, CPU_UNFINISHED = "predates", "unfinished"


def _cpu_seconds(launches: list[dict]) -> tuple[float | None, str]:
    """A run's CPU seconds, the sum over its launches, where every launch records them; else None and why."""
    seconds = [x.get("cpu_s") for x in launches]
    if launches and all(isinstance(v, int | float) and not isinstance(v, bool) for v in seconds):
        return float(sum(seconds)), ""
    if not launches or any("threads" not in x for x in launches):
        return None, CPU_PREDATES
    return None, CPU_UNFINISHED


def read_provenance(run_dir: Path) -> dict:
    """What made a run, from its provenance.json (one record a launch): the td3lab commits in launch order
    (short, "+dirty" where the tree was), and the CPU, torch and gymnasium of its launches; empty strings for a
    run dir without one (made before provenance was recorded, or by hand). ``cpu_s``: the process CPU seconds of
    all its launches (None unless every launch records them; ``cpu_gap`` says why: CPU_PREDATES, CPU_UNFINISHED)."""
    try:
        launches = json.loads((run_dir / schema.PROVENANCE).read_text())["launches"]
    except (OSError, ValueError, KeyError, TypeError):
        launches = []
    launches = [x for x in launches if isinstance(x, dict)] if isinstance(launches, list) else []

    def distinct(key: str, fmt=str) -> str:
        return ", ".join(dict.fromkeys(fmt(x) for x in launches if x.get(key) is not None))

    cpu_s, cpu_gap = _cpu_seconds(launches)
    return {"commits": distinct("commit", lambda x: str(x["commit"])[:7] + ("+dirty" if x.get("dirty") else "")),
            "cpu": distinct("cpu", lambda x: f"{x['cpu']} ({x.get('cores', '?')} cores)"),
            "torch": distinct("torch", lambda x: str(x["torch"])),
            "gymnasium": distinct("gymnasium", lambda x: str(x["gymnasium"])), "cpu_s": cpu_s, "cpu_gap": cpu_gap}


def _fmt_value(v) -> str:
    """A config value in a label: lists as [a,b]; a missing value (a key a run lacks, read as NaN) as None; a float
    that holds an integer (a budget next to a missing one) as that integer."""
    if isinstance(v, tuple):
        return "[" + ",".join(_fmt_value(x) for x in v) + "]"
    if isinstance(v, float) and v != v:
        return "None"
    if isinstance(v, float) and v.is_integer() and abs(v) >= 1:
        return str(int(v))
    return str(v)


def sweep_order(path: Path) -> list[str]:
    """The ablation names in the order the study's sweeps list them (their multirun.yaml)."""
    names: list[str] = []
    for p in sorted(Path(path).rglob(schema.MULTIRUN)):
        for name in schema.sweep_ablations(p):
            if name not in names:
                names.append(name)
    return names


def _sort_key(value):
    try:
        return (0, float(value), "")
    except (TypeError, ValueError):
        return (1, 0.0, str(value))


def load_runs(path: str | Path, baseline: str = "baseline") -> Runs:
    """Find every run under ``path`` (one run, a study, several studies) and load its logs."""
    dirs = find_run_dirs(path)
    if not dirs:
        raise AnalysisError(f"no td3lab runs (config.yaml + episodes.csv) under {path}")
    metas, flats, logs = [], [], {name: [] for name in LOG_FILES}
    now = time.time()
    for d in dirs:
        try:
            config = yaml.safe_load((d / schema.CONFIG).read_text())
            if not isinstance(config, dict):
                raise yaml.YAMLError("not a mapping of config keys")
        except yaml.YAMLError as e:
            raise AnalysisError(f"cannot read {d / schema.CONFIG}: {' '.join(str(e).split())}; restore it (the "
                                "run's .hydra/config.yaml holds Hydra's copy) or move the run dir out of the study"
                                ) from None
        try:
            status = json.loads((d / schema.STATUS).read_text())
        except FileNotFoundError:
            status = {}
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise AnalysisError(f"cannot read {d / schema.STATUS}: {e}; move it aside (resuming the run writes a "
                                "new one) or move the run dir out of the study") from None
        flat = with_added_keys(schema.flatten(config, hashable=True), hashable=True)  # older runs' missing keys
        flats.append(flat)
        metas.append({
            "run_dir": str(d), "study": config.get("study"), "env_id": flat.get("env.id"),
            "name": config.get("name"), "seed": config.get("seed"), "state": run_state(status, now, d),
            "error": status.get("error"), "global_step": status.get("global_step"),
            "total_steps": status.get("total_steps", flat.get("train.total_steps")),
            "total_episodes": status.get("total_episodes", flat.get("train.total_episodes")),
            "solve_threshold": flat.get("env.solve_threshold"),
            "solve_window": flat.get("env.solve_window", 100), "gamma": flat.get("agent.gamma", 0.99),
            "eval_every": flat.get("train.eval_every"), "eval_episodes": flat.get("train.eval_episodes"),
            "wall_s": status.get("wall_s"), **read_provenance(d),
        })
        for name in LOG_FILES:
            df = read_log(d / f"{name}.csv")
            if not df.empty:
                df.insert(0, "run_dir", str(d))
                logs[name].append(df)

    runs = pd.DataFrame(metas)
    configs = pd.DataFrame(flats)
    # The same run read twice (runs/ and its shipped copy in results/): the first path read counts, once.
    key = configs.apply(lambda r: "|".join(map(str, r.values)), axis=1)
    dup = key.duplicated()
    duplicates = runs.loc[dup, "run_dir"].tolist()
    runs, configs = runs[~dup].reset_index(drop=True), configs[~dup].reset_index(drop=True)
    logs = {name: [df for df in dfs if df["run_dir"].iloc[0] not in duplicates] for name, dfs in logs.items()}
    keys = [c for c in configs.columns if c not in schema.NON_IDENTITY_KEYS and c != "env.id"]
    varying = [c for c in keys if configs[c].map(str).nunique() > 1]  # a key only some runs have ('nan') varies
    runs = pd.concat([runs, configs[varying]], axis=1)

    # The label: the name, and the keys that differ among the runs of that name (within one env).
    labels = pd.Series(runs["name"].astype(str), index=runs.index)
    for (env, _name), group in runs.groupby(["env_id", "name"], dropna=False):
        differ = [k for k in varying if group[k].map(_fmt_value).nunique() > 1]
        # A budget that differs anywhere in the env is always named: runs of different lengths never compare.
        for budget in reversed(schema.BUDGET_KEYS):
            if budget in varying and budget not in differ and \
                    runs.loc[runs["env_id"] == env, budget].map(_fmt_value).nunique() > 1:
                differ = [budget, *differ]
        if differ:
            for i in group.index:
                labels[i] = str(runs.at[i, "name"]) + SEP + ", ".join(
                    f"{k}={_fmt_value(runs.at[i, k])}" for k in differ)
    runs.insert(runs.columns.get_loc("name") + 1, "configuration", labels)

    sweep = sweep_order(Path(path) if Path(path).is_dir() else Path(path).parent)
    # The baseline, then the sweeps' order; names no sweep lists come after all of them, by name.
    rank = {n: i for i, n in enumerate(dict.fromkeys([baseline, *sweep]))}
    names = sorted(dict.fromkeys(runs["name"]), key=lambda n: (rank.get(n, len(rank)), str(n)))
    lookup = runs.drop_duplicates("configuration").set_index("configuration")
    ordered: list[str] = []
    for name in names:  # within a name, numeric values ascending (a dose-response reads left to right)
        labels_of = list(dict.fromkeys(runs.loc[runs["name"] == name, "configuration"]))
        differ = [k for k in varying if lookup.loc[labels_of, k].map(_fmt_value).nunique() > 1]
        ordered += sorted(labels_of, key=lambda lab: ([_sort_key(lookup.at[lab, k]) for k in differ], lab))
    ident = runs[["run_dir", *IDENTITY, "name"]]

    def tidy(name: str) -> pd.DataFrame:
        if not logs[name]:
            return pd.DataFrame(columns=["run_dir", *IDENTITY, "name"])
        df = pd.concat(logs[name], ignore_index=True).merge(ident, on="run_dir", how="left")
        front = ["run_dir", *IDENTITY, "name"]
        return df[front + [c for c in df.columns if c not in front]]

    return Runs(runs=runs, episodes=tidy("episodes"), evals=tidy("evals"), losses=tidy("losses"),
                varying=varying, order=ordered, duplicates=duplicates, swept=sweep)
