"""A study's claims as data, and their verdicts computed from the runs.

A claims file (YAML, one a study: ``sweeps/claims/*.yaml``) names the studies it speaks for, the env its claims are
about, how that env's episodes end (``outcomes``) and one entry a configuration: the study's own words and the
checks a verdict is computed from. The framework knows only the measures below; the words are the study's.

    title: ...                         # optional: the section's heading; source: who claims (the study)
    studies: [ablation]                # run dirs whose `study` is one of these are checked against this file
    env: BipedalWalker-v3
    outcomes: {walk_return: 200}       # optional: a terminated episode at or above it reached the end
    claims:
      - configuration: my_ablation
        words: the study's own sentence about it
        checks:
          - {measure: eval_reached, threshold: 0, holds: none}

Measures, each with its rule (a check's ``label`` names it in a verdict with several parts):

- ``eval_reached``: the runs whose evaluation mean (``of: min``: every episode of one evaluation) reached
  ``threshold`` (a number, or ``solved``: the env's solve threshold), at or before training episode ``by_episode``
  where given. ``holds: none`` is confirmed when no run
  did, else refuted; ``all`` confirmed when every run did, refuted when one did not though every run trained past
  ``by_episode``, else inconclusive at this budget; ``majority`` confirmed when more than half did, else not seen.
- ``solved_in_training``: the runs whose training return, averaged over the env's solve window, reached its solve
  threshold (at or before ``by_episode``); ``holds`` as above.
- ``dips``: the mean number of dips a run (an evaluation more than the margin below its best so far);
  ``at_least`` a number: confirmed at or above it, else not seen.
- ``final_vs_baseline``: the IQM difference of final scores to the baseline; ``direction: higher`` (or ``lower``)
  is confirmed where its interval excludes 0 on that side, "the opposite" on the other, else inconclusive; with
  fewer than ``min_runs`` runs of either (the file's, default 3) the interval is a point and no verdict is given.
- ``value_bias_vs_baseline``: the difference of the mean value bias a run (its critic's estimate minus the return
  obtained, over the final score's evaluations) to the baseline's, with a percentile-bootstrap interval (both
  resampled); ``direction`` and ``min_runs`` as for final_vs_baseline.
- ``earlier_than_baseline``: the runs whose first evaluation at ``threshold`` came before the baseline's median
  first one; ``holds: any`` is confirmed when one did, else not seen.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from td3lab.analysis.load import AnalysisError
from td3lab.analysis.stats import two_sample_ci
from td3lab.text import num as _num

MEASURES = {
    "eval_reached": {"threshold", "by_episode", "holds", "of"},
    "solved_in_training": {"by_episode", "holds"},
    "dips": {"at_least"},
    "final_vs_baseline": {"direction"},
    "value_bias_vs_baseline": {"direction"},
    "earlier_than_baseline": {"threshold", "holds"},
}
HOLDS = {"eval_reached": ("none", "all", "majority"), "solved_in_training": ("none", "all", "majority"),
         "earlier_than_baseline": ("any",)}
REQUIRED = {"eval_reached": ("threshold", "holds"), "solved_in_training": ("holds",), "dips": ("at_least",),
            "final_vs_baseline": ("direction",), "value_bias_vs_baseline": ("direction",),
            "earlier_than_baseline": ("threshold", "holds")}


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

    def for_configuration(self, name: str) -> Claim | None:
        return next((c for c in self.claims if c.configuration == name), None)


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
    unknown = set(raw) - MEASURES[measure] - {"measure", "label"}
    if unknown:
        key = sorted(unknown)[0]
        raise _bad(path, f"{where}.{key}", raw[key], f"not a field of {measure} (its fields: "
                                                     f"{', '.join(sorted(MEASURES[measure] | {'label'}))})")
    for key in REQUIRED[measure]:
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
        if raw["holds"] not in HOLDS[measure]:
            raise _bad(path, f"{where}.holds", raw["holds"], f"one of {', '.join(HOLDS[measure])}")
        out["holds"] = raw["holds"]
    if "of" in raw:
        if raw["of"] not in ("mean", "min"):
            raise _bad(path, f"{where}.of", raw["of"], "mean or min (of an evaluation's episodes)")
        out["of"] = raw["of"]
    if "at_least" in raw:
        out["at_least"] = _number(path, f"{where}.at_least", raw["at_least"])
    if "direction" in raw:
        if raw["direction"] not in ("higher", "lower"):
            raise _bad(path, f"{where}.direction", raw["direction"], "higher or lower")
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
    fields = ("title", "source", "studies", "env", "outcomes", "min_runs", "claims")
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
        claims.append(Claim(name, " ".join(words.split()), parsed))
    return StudyClaims(path, tuple(studies), env, tuple(claims), walk, min_runs, text["title"], text["source"])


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


def _threshold(check: Check, runs: pd.DataFrame) -> float:
    return float(check.threshold) if check.threshold != "solved" else _solve_threshold(runs)


def _solve_threshold(runs: pd.DataFrame) -> float:
    """The runs' one solve threshold (``threshold: solved``)."""
    thr = runs["solve_threshold"].dropna().unique() if len(runs) else []
    if len(thr) != 1:
        raise AnalysisError(f"threshold: solved, but these runs have {len(thr)} solve thresholds ({list(thr)})")
    return float(thr[0])


def reached(evals: pd.DataFrame, threshold: float, by_episode: int | None = None, of: str = "mean") -> set:
    """The run dirs with an evaluation mean (``of="min"``: every episode of it) >= ``threshold``, at or before
    training episode ``by_episode``."""
    if not len(evals):
        return set()
    hit = evals[f"eval_{of}"] >= threshold
    if by_episode is not None:
        hit &= evals["episode"] <= by_episode
    return set(evals.loc[hit, "run_dir"])


def first_reached(evals: pd.DataFrame, threshold: float) -> pd.Series:
    """Each run's first step with an evaluation mean >= ``threshold`` (runs that never did: absent)."""
    hit = evals[evals["eval_mean"] >= threshold] if len(evals) else evals
    return hit.groupby("run_dir")["global_step"].min() if len(hit) else pd.Series(dtype=float)


def _k(value: float) -> str:
    return f"{value / 1e3:g}k"


def _holds(holds: str, k: int, n: int, past: bool) -> str:
    """The verdict of a count: k of n runs did it (``past``: every run trained past the claim's horizon)."""
    if holds == "none":
        return "confirmed" if k == 0 else "refuted"
    if holds == "all":
        return "confirmed" if k == n else "refuted" if past else "inconclusive at this budget"
    return "confirmed" if k > n / 2 else "not seen"


def _direction(direction: str, lo: float, hi: float, n: int, min_runs: int) -> str:
    """The verdict of a difference's interval [lo, hi] against the claimed ``direction`` (higher or lower), from
    ``min_runs`` runs of each side on (fewer: the interval is about one point)."""
    if n < min_runs:
        return f"inconclusive (fewer than {min_runs} runs)"
    side = "higher" if lo > 0 else "lower" if hi < 0 else None
    if side is None:
        return "inconclusive"
    return "confirmed" if side == direction else f"refuted ({side})"


def _episodes_run(runs: pd.DataFrame) -> str:
    ep = runs["episodes"].astype(int)
    return f"episodes run {ep.min()}" + (f"-{ep.max()}" if ep.max() != ep.min() else "")


def evaluate(claims: StudyClaims, claim: Claim, runs: pd.DataFrame, row: pd.Series | None, evals: pd.DataFrame,
             baseline_runs: pd.DataFrame | None = None, baseline_evals: pd.DataFrame | None = None
             ) -> tuple[str, str]:
    """(verdict, the counts it rests on) of ``claim`` on ``runs`` (the configuration's completed runs, one row
    each, with their ``evals``); ``row`` its summary row; the baseline's runs for the comparisons."""
    n = len(runs)
    if n == 0:
        return "no completed run", ""
    evals = evals[evals["run_dir"].isin(runs["run_dir"])] if len(evals) else evals
    verdicts, counts = [], []
    for check in claim.checks:
        by = f" by episode {check.by_episode}" if check.by_episode is not None else ""
        past = check.by_episode is None or bool((runs["episodes"] >= check.by_episode).all())
        if check.measure == "eval_reached":
            thr = _threshold(check, runs)
            k = len(reached(evals, thr, check.by_episode, check.of) & set(runs["run_dir"]))
            what = "evaluated" if check.of == "mean" else "had every evaluation episode"
            text = f"{k} of {n} {what} >= {thr:g}{by}"
            if check.by_episode is not None and not any("episodes run" in c for c in counts):
                text += f"; {_episodes_run(runs)}"
            v = _holds(check.holds, k, n, past)
        elif check.measure == "solved_in_training":
            first = pd.to_numeric(runs["episodes_to_solve"], errors="coerce")
            k = int((first <= (check.by_episode or np.inf)).sum())
            thr = _solve_threshold(runs)
            window = runs["solve_window"].dropna().astype(int).unique()
            window = f"{window[0]}-episode" if len(window) == 1 else "solve-window"
            firsts = ", ".join(str(int(e)) for e in first.dropna().sort_values())
            text = f"{k} of {n} reached a {window} training average of {thr:g}{by}" + \
                (f" (first at episode {firsts})" if firsts else "")
            v = _holds(check.holds, k, n, past)
        elif check.measure == "dips":
            d = float(runs["dips"].mean())
            text, v = f"{d:.1f} dips a run", "confirmed" if d >= check.at_least else "not seen"
        elif check.measure == "final_vs_baseline":
            base_n = len(baseline_runs) if baseline_runs is not None else 0
            diff = row.get("iqm_diff_vs_baseline") if row is not None else np.nan
            if diff is None or pd.isna(diff):
                text, v = "no baseline to compare with", "inconclusive"
            else:
                lo, hi = row["iqm_diff_lo"], row["iqm_diff_hi"]
                text = f"IQM - baseline {_num(diff)} [{_num(lo)}, {_num(hi)}]"
                v = _direction(check.direction, lo, hi, min(n, base_n), claims.min_runs)
        elif check.measure == "value_bias_vs_baseline":
            mine = runs["value_bias"].dropna().to_numpy(float)
            base = baseline_runs["value_bias"].dropna().to_numpy(float) if baseline_runs is not None \
                else np.array([])
            if not len(base) or not len(mine):
                text, v = "no baseline value bias to compare with", "inconclusive"
            else:
                diff = float(mine.mean() - base.mean())
                lo, hi = two_sample_ci(mine, base, lambda a, b: a.mean() - b.mean())
                text = (f"value bias {_num(mine.mean())} against the baseline's {_num(base.mean())} (difference "
                        f"{_num(diff)} [{_num(lo)}, {_num(hi)}])")
                v = _direction(check.direction, lo, hi, min(len(mine), len(base)), claims.min_runs)
        else:  # earlier_than_baseline
            thr = _threshold(check, runs)
            mine = first_reached(evals, thr)
            base = first_reached(baseline_evals, thr) if baseline_evals is not None else pd.Series(dtype=float)
            if not len(base):
                text, v = f"no baseline run evaluated >= {thr:g}", "inconclusive"
            else:
                med = float(base.median())
                k = int((mine < med).sum())
                firsts = ", ".join(_k(s) for s in mine.sort_index()) or "none"
                text = (f"{k} of {n} first evaluated >= {thr:g} before the baseline's median {_k(med)} "
                        f"(here: {firsts})")
                v = "confirmed" if k > 0 else "not seen"
        verdicts.append(f"{check.label}: {v}" if len(claim.checks) > 1 else v)
        counts.append(text)
    if row is not None and not pd.isna(row.get("iqm", np.nan)):
        counts.append(f"IQM {_num(row['iqm'])} [{_num(row['iqm_lo'])}, {_num(row['iqm_hi'])}]")
    return ", ".join(verdicts), "; ".join(counts)


def rules(claims: StudyClaims) -> str:
    """The rules the verdicts follow, in words, for a caption."""
    return ("Verdict rules (td3lab.analysis.claims): 'none' is confirmed when no run's evaluation reached the "
            "threshold; 'all' when every run's did, refuted when one did not though every run trained past the "
            "episode named, else inconclusive at this budget; 'majority' when more than half did; dips at the "
            "count given a run; higher or lower only where the IQM difference's interval excludes 0, with at "
            f"least {claims.min_runs} runs of each; claims from {claims.path.name}.")
