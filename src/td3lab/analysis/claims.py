"""A study's claims as data, and their verdicts computed from the runs.

A claims file (YAML, one a study: ``sweeps/claims/*.yaml``) names the studies it speaks for, the env its claims are
about, how that env's episodes end (``outcomes``), the horizon and control its "never" claims are read against,
and one entry a configuration: the study's own words and the checks a verdict is computed from. The framework
knows only the measures of ``measures.MEASURES``; the words are the study's.

    title: ...                         # optional: the section's heading; source: who claims (the study)
    studies: [ablation]                # run dirs whose `study` is one of these are checked against this file
    env: BipedalWalker-v3
    outcomes: {walk_return: 200}       # optional: a terminated episode at or above it reached the end
    horizon: 850                       # training episodes a "never" (holds: none) must be read past
    control: baseline                  # the configuration that must rise, within the horizon, for a "never"
    claims:
      - configuration: my_ablation
        words: the study's own sentence about it
        checks:
          - {label: evaluations, measure: eval_reached, threshold: 0, holds: none}
          - {label: training average, measure: train_reached, threshold: 0, holds: none}

Each measure's fields and rule are its entry in ``measures.MEASURES``; ``rules`` writes them out for a caption.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from td3lab.analysis.load import AnalysisError
from td3lab.analysis.measures import HOLDS_RULES, MEASURES, Case, Evidence, central, reached  # noqa: F401
from td3lab.text import num as _num


@dataclass(frozen=True)
class Check:
    measure: str
    label: str | None = None
    threshold: float | str | None = None
    by_episode: int | None = None
    holds: str | None = None
    of: str = "mean"
    at_least: float | None = None
    direction: str | None = None


@dataclass(frozen=True)
class Claim:
    configuration: str
    words: str
    checks: tuple[Check, ...]


TITLE = "The study's claims, against these runs"


@dataclass(frozen=True)
class StudyClaims:
    path: Path
    studies: tuple[str, ...]
    env: str
    claims: tuple[Claim, ...]
    walk_return: float | None = None
    min_runs: int = 3
    title: str = TITLE
    source: str = "the study"
    horizon: int | None = None  # training episodes a "never" is read past
    control: str | None = None  # the configuration that must rise within the horizon for a "never"

    def measures(self) -> list[str]:
        return list(dict.fromkeys(k.measure for c in self.claims for k in c.checks))

    def holds(self) -> list[str]:
        return list(dict.fromkeys(k.holds for c in self.claims for k in c.checks if k.holds))


def _bad(path: Path, field: str, value, allowed: str) -> AnalysisError:
    return AnalysisError(f"{path}: {field} = {value!r}: {allowed}")


def _number(path: Path, field: str, value, allow_solved: bool = False) -> float | str:
    if allow_solved and value == "solved":
        return value
    if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
        raise _bad(path, field, value, "a finite number" + (" or 'solved'" if allow_solved else ""))
    return float(value)


def _check(path: Path, where: str, raw) -> Check:
    if not isinstance(raw, dict):
        raise _bad(path, where, raw, "a mapping with a measure and its rule")
    measure = raw.get("measure")
    if measure not in MEASURES:
        raise _bad(path, f"{where}.measure", measure, f"one of {', '.join(MEASURES)}")
    m = MEASURES[measure]
    unknown = set(raw) - m.fields - {"measure", "label"}
    if unknown:
        key = sorted(unknown)[0]
        raise _bad(path, f"{where}.{key}", raw[key], f"not a field of {measure} (its fields: "
                                                     f"{', '.join(sorted(m.fields | {'label'}))})")
    for key in m.required:
        if key not in raw:
            raise _bad(path, f"{where}.{key}", None, f"{measure} needs it")
    out = {"measure": measure, "label": raw.get("label")}
    if "threshold" in raw:
        out["threshold"] = _number(path, f"{where}.threshold", raw["threshold"], allow_solved=True)
    if "by_episode" in raw:
        v = raw["by_episode"]
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise _bad(path, f"{where}.by_episode", v, "an integer >= 1")
        out["by_episode"] = v
    if "holds" in raw:
        if raw["holds"] not in m.holds:
            raise _bad(path, f"{where}.holds", raw["holds"], f"one of {', '.join(m.holds)}")
        out["holds"] = raw["holds"]
    if "of" in raw:
        if raw["of"] not in ("mean", "min"):
            raise _bad(path, f"{where}.of", raw["of"], "mean or min (of an evaluation's episodes)")
        out["of"] = raw["of"]
    if "at_least" in raw:
        out["at_least"] = _number(path, f"{where}.at_least", raw["at_least"])
    if "direction" in raw:
        if raw["direction"] not in m.directions:
            raise _bad(path, f"{where}.direction", raw["direction"], " or ".join(m.directions))
        out["direction"] = raw["direction"]
    return Check(**out)


def read_claims(path: str | Path) -> StudyClaims:
    """A claims file, every field checked; an AnalysisError naming the file, the field and what is allowed."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as e:
        raise AnalysisError(f"cannot read the claims file {path}: {' '.join(str(e).split())}") from None
    if not isinstance(data, dict):
        raise _bad(path, "(top level)", data, "a mapping with studies, env and claims")
    fields = ("title", "source", "studies", "env", "outcomes", "min_runs", "horizon", "control", "claims")
    unknown = set(data) - set(fields)
    if unknown:
        key = sorted(unknown)[0]
        raise _bad(path, key, data[key], f"not a field (fields: {', '.join(fields)})")
    text = {}
    for key, default, what in (("title", TITLE, "the heading of the claims' section"),
                               ("source", "the study", "who made the claims, as a claim line names them")):
        text[key] = data.get(key, default)
        if not isinstance(text[key], str) or not text[key].strip() or "\n" in text[key]:
            raise _bad(path, key, text[key], f"one line of text, {what}")
    studies = data.get("studies")
    if not isinstance(studies, list) or not studies or not all(isinstance(s, str) and s for s in studies):
        raise _bad(path, "studies", studies, "a non-empty list of study names")
    env = data.get("env")
    if not isinstance(env, str) or not env:
        raise _bad(path, "env", env, "an env id, e.g. BipedalWalker-v3")
    outcomes = data.get("outcomes") or {}
    if not isinstance(outcomes, dict) or set(outcomes) - {"walk_return"}:
        raise _bad(path, "outcomes", outcomes, "a mapping with walk_return (a number) or nothing")
    walk = _number(path, "outcomes.walk_return", outcomes["walk_return"]) if "walk_return" in outcomes else None
    min_runs = data.get("min_runs", 3)
    if isinstance(min_runs, bool) or not isinstance(min_runs, int) or min_runs < 2:
        raise _bad(path, "min_runs", min_runs, "an integer >= 2")
    horizon, control = data.get("horizon"), data.get("control")
    if horizon is not None and (isinstance(horizon, bool) or not isinstance(horizon, int) or horizon < 1):
        raise _bad(path, "horizon", horizon, "an integer >= 1 (training episodes)")
    if control is not None and (not isinstance(control, str) or not control):
        raise _bad(path, "control", control, "a configuration's name (the positive control of a never)")
    raw_claims = data.get("claims")
    if not isinstance(raw_claims, list) or not raw_claims:
        raise _bad(path, "claims", raw_claims, "a non-empty list of {configuration, words, checks}")
    claims, seen = [], set()
    for i, c in enumerate(raw_claims):
        where = f"claims[{i}]"
        if not isinstance(c, dict) or set(c) - {"configuration", "words", "checks"}:
            raise _bad(path, where, c, "a mapping with configuration, words and checks only")
        name, words, checks = c.get("configuration"), c.get("words"), c.get("checks")
        if not isinstance(name, str) or not name:
            raise _bad(path, f"{where}.configuration", name, "an ablation name")
        if name in seen:
            raise _bad(path, f"{where}.configuration", name, "one claim a configuration (it is listed twice)")
        seen.add(name)
        if not isinstance(words, str) or not words.strip():
            raise _bad(path, f"{where}.words", words, "the study's own words, as text")
        if not isinstance(checks, list) or not checks:
            raise _bad(path, f"{where}.checks", checks, "a non-empty list of checks")
        parsed = tuple(_check(path, f"{where}.checks[{j}]", k) for j, k in enumerate(checks))
        if len(parsed) > 1 and any(k.label is None for k in parsed):
            j = next(j for j, k in enumerate(parsed) if k.label is None)
            raise _bad(path, f"{where}.checks[{j}].label", None, "a claim of several checks labels each")
        for j, k in enumerate(parsed):
            if k.holds == "none" and k.by_episode is not None:
                raise _bad(path, f"{where}.checks[{j}].by_episode", k.by_episode, "absent: a never (holds: none) is "
                           "refuted by any run at any budget, and read against the file's horizon")
            if k.holds == "none" and (horizon is None or control is None):
                raise _bad(path, f"{where}.checks[{j}].holds", "none", "a never needs the file's horizon (training "
                           "episodes) and control (the configuration that must rise within it)")
        claims.append(Claim(name, " ".join(words.split()), parsed))
    return StudyClaims(path, tuple(studies), env, tuple(claims), walk, min_runs, text["title"], text["source"],
                       horizon, control)


def find_claims(studies, claims_dir: str | Path | None = None, every: bool = False) -> list[StudyClaims]:
    """The claims files in ``claims_dir`` (default: the shipped sweeps/claims) that list one of ``studies`` (with
    ``every``: all of them), in file-name order; each is a section of its own in a report."""
    if claims_dir is None:
        from td3lab.paths import SWEEPS_DIR

        claims_dir = SWEEPS_DIR / "claims"
    want = set(studies)
    files = [read_claims(p) for p in sorted(Path(claims_dir).glob("*.yaml"))]
    return [c for c in files if (want <= set(c.studies) if every else want & set(c.studies))]


def walk_returns(files: list[StudyClaims]) -> dict[str, float]:
    """Each env's walk_return, from the claims files that give one; two files that disagree are an error."""
    out: dict[str, float] = {}
    for c in files:
        if c.walk_return is None:
            continue
        if out.setdefault(c.env, c.walk_return) != c.walk_return:
            raise AnalysisError(f"{c.path}: outcomes.walk_return = {c.walk_return}: another claims file for "
                                f"{c.env} gives {out[c.env]}; give the env one walk_return")
    return out


def evaluate(claims: StudyClaims, claim: Claim, mine: Evidence, baseline: Evidence | None = None,
             control: Evidence | None = None) -> tuple[str, str]:
    """(verdict, the counts it rests on) of ``claim`` on ``mine`` (the configuration's completed runs in one study),
    beside that study's ``baseline`` (the comparisons) and ``control`` (a never's positive control)."""
    if mine.n == 0:
        return "no completed run", ""
    verdicts, said = [], []
    for check in claim.checks:
        verdict, text = MEASURES[check.measure].judge(Case(check, mine, baseline, control, claims.horizon,
                                                            claims.control, claims.min_runs))
        verdicts.append(f"{check.label}: {verdict}" if len(claim.checks) > 1 else verdict)
        said += [part for part in text.split("; ") if part and part not in said]  # each fact once
    row = mine.row
    if row is not None and not pd.isna(row.get("iqm", np.nan)):
        said.append(f"{central(mine.n)} {_num(row['iqm'])} [{_num(row['iqm_lo'])}, {_num(row['iqm_hi'])}]")
    return ", ".join(verdicts), "; ".join(said)


def rules(claims: StudyClaims) -> str:
    """The rules the verdicts of ``claims`` follow, in words, for a caption: those of the count rules and measures
    its checks use (measures.MEASURES, measures.HOLDS_RULES)."""
    holds = [HOLDS_RULES[h].format(horizon=claims.horizon, control=claims.control) for h in claims.holds()]
    measures = [MEASURES[m].rule for m in claims.measures()]
    compared = [m for m in claims.measures() if MEASURES[m].directions]
    tail = (f"; a comparison with the baseline needs at least {claims.min_runs} runs of each" if compared else "")
    return (f"Verdict rules (td3lab.analysis.measures; claims from {claims.path.name}): "
            + "; ".join(holds + measures) + tail + ".")
