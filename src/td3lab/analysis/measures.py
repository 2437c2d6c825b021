"""The measures a claim's verdict is computed from: one entry a measure in ``MEASURES`` (its fields, the ones it
requires, how it is judged on the runs and the rule it follows, in words). Adding a measure is one entry here and
a test; the claims file reader (claims.py) and the rules' text in every caption come from this registry.

A measure judges a ``Case``: the check, the configuration's runs (``Evidence``: one row a completed run, their
evaluations and training episodes) and, where the file names them, the same study's baseline and control.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from td3lab.analysis.stats import iqm_trims, moving_average, two_sample_ci
from td3lab.text import num as _num

NOT_YET = "not refuted at this budget"


@dataclass(frozen=True)
class Evidence:
    """One configuration's completed runs in one study (one loop): ``runs`` one row a run (the per-run table:
    run_dir, episodes, dips, final_score, ...), their ``evals`` and training ``episodes``, and its summary ``row``."""

    runs: pd.DataFrame
    evals: pd.DataFrame
    episodes: pd.DataFrame = field(default_factory=pd.DataFrame)
    row: pd.Series | None = None

    @classmethod
    def of(cls, runs: pd.DataFrame, evals: pd.DataFrame, episodes: pd.DataFrame | None = None,
           row: pd.Series | None = None) -> Evidence:
        """The rows of ``evals`` and ``episodes`` that belong to ``runs``."""
        dirs = set(runs["run_dir"]) if len(runs) else set()
        ev = evals[evals["run_dir"].isin(dirs)] if len(evals) else evals
        ep = episodes if episodes is not None else pd.DataFrame()
        ep = ep[ep["run_dir"].isin(dirs)] if len(ep) else ep
        return cls(runs, ev, ep, row)

    @property
    def n(self) -> int:
        return len(self.runs)


@dataclass(frozen=True)
class Case:
    """What a measure judges: a claims file's ``check`` on ``mine``, beside the same study's ``baseline`` (the
    comparisons) and ``control`` (the file's positive control of a "never"), either None where there is none."""

    check: object  # claims.Check
    mine: Evidence
    baseline: Evidence | None = None
    control: Evidence | None = None
    horizon: int | None = None  # the file's horizon, in training episodes
    control_name: str | None = None
    min_runs: int = 3


@dataclass(frozen=True)
class Measure:
    fields: frozenset[str]
    required: tuple[str, ...]
    judge: Callable[[Case], tuple[str, str]]  # (verdict, the counts it rests on)
    rule: str  # what counts, in words (a caption's rules line)
    holds: tuple[str, ...] = ()  # the count rules it takes (holds: ...)
    directions: tuple[str, ...] = ()  # the directions it takes (direction: ...)
    compares: bool = False  # it reads the configuration beside its study's baseline (one study, one budget)
    first: Callable[[object, Evidence], dict[str, int]] | None = None  # each run's first training episode it did it


# -- what a run did ------------------------------------------------------------------------------------------

def solve_threshold(runs: pd.DataFrame) -> float:
    """The runs' one solve threshold (``threshold: solved``)."""
    from td3lab.analysis.load import AnalysisError

    thr = runs["solve_threshold"].dropna().unique() if len(runs) else []
    if len(thr) != 1:
        raise AnalysisError(f"threshold: solved, but these runs have {len(thr)} solve thresholds "
                            f"({', '.join(f'{t:g}' for t in thr) or 'none recorded'})")
    return float(thr[0])


def threshold_of(check, runs: pd.DataFrame) -> float:
    return float(check.threshold) if check.threshold != "solved" else solve_threshold(runs)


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


def train_first_reached(ev: Evidence, threshold: float) -> dict[str, int]:
    """Each run's first training episode whose moving average of training returns (over its env's solve window,
    full windows only) is >= ``threshold``; runs that never had one are absent."""
    out: dict[str, int] = {}
    if not len(ev.episodes):
        return out
    windows = ev.runs.set_index("run_dir")["solve_window"]
    for run_dir, ep in ev.episodes.groupby("run_dir"):
        ep = ep.sort_values("episode")
        hits = np.flatnonzero(moving_average(ep["return"], int(windows.get(run_dir, 100))) >= threshold)
        if len(hits):
            out[run_dir] = int(ep["episode"].iloc[hits[0]])
    return out


def eval_first_episode(check, ev: Evidence) -> dict[str, int]:
    """Each run's first training episode with an evaluation (``check.of``: its mean or every episode of it) >= the
    check's threshold; runs that never had one are absent."""
    if not len(ev.evals):
        return {}
    thr = threshold_of(check, ev.runs)
    hit = ev.evals[ev.evals[f"eval_{check.of}"] >= thr]
    return {d: int(e) for d, e in hit.groupby("run_dir")["episode"].min().items()}


def train_first_episode(check, ev: Evidence) -> dict[str, int]:
    """Each run's first training episode whose solve-window training average was >= the check's threshold."""
    return train_first_reached(ev, threshold_of(check, ev.runs))


def window_of(runs: pd.DataFrame) -> str:
    w = runs["solve_window"].dropna().astype(int).unique() if len(runs) else []
    return f"{w[0]}-episode" if len(w) == 1 else "solve-window"


def _k(value: float) -> str:
    return f"{value / 1e3:g}k"


def episodes_run(runs: pd.DataFrame) -> str:
    ep = runs["episodes"].astype(int)
    return f"episodes run {ep.min()}" + (f"-{ep.max()}" if ep.max() != ep.min() else "")


def central(n: int) -> str:
    """What a table reports of n final scores: the IQM where it trims (stats.iqm_trims), else the mean it equals."""
    return "IQM" if iqm_trims(n) else "mean"


# -- count rules (holds) ---------------------------------------------------------------------------------------

def _holds(case: Case, k: int, control_k: Callable[[Evidence], int] | None = None, did: str = "did it"
           ) -> tuple[str, str]:
    """The verdict of a count, k of the case's n runs did it, and the counts a "never" adds (its horizon and
    control); ``control_k`` counts the control's runs that did it within the horizon, ``did`` says what they did."""
    check, n, runs = case.check, case.mine.n, case.mine.runs
    if check.holds == "none":
        if k > 0:
            return "refuted", ""
        notes = [f"{episodes_run(runs)} of the horizon's {case.horizon}"]
        short = bool((runs["episodes"] < case.horizon).any())
        if case.control is None or case.control.n == 0:
            notes.append(f"no control ({case.control_name}) run here to show the measure can rise")
            rose = False
        else:
            kc, nc = control_k(case.control), case.control.n
            rose = kc > nc / 2
            notes.append(f"control {case.control_name}: {kc} of {nc} {did} by episode {case.horizon}"
                         + ("" if rose else ", not a majority"))
        return ("confirmed" if rose and not short else NOT_YET), "; ".join(notes)
    if check.holds == "all":
        past = check.by_episode is None or bool((runs["episodes"] >= check.by_episode).all())
        return ("confirmed" if k == n else "refuted" if past else "inconclusive at this budget"), ""
    if check.holds == "majority":
        if k > n / 2:
            return "confirmed", ""
        short = case.horizon is not None and bool((runs["episodes"] < case.horizon).any())
        return ("not yet at this budget", f"{episodes_run(runs)} of the horizon's {case.horizon}") if short \
            else ("not seen", "")
    return ("confirmed" if k > 0 else "not seen"), ""  # any


def _direction(direction: str, lo: float, hi: float, n: int, min_runs: int,
               words: tuple[str, str] = ("higher", "lower")) -> str:
    """The verdict of a difference's interval [lo, hi] against the claimed ``direction`` (``words``: the names of
    the side above 0 and below it), from ``min_runs`` runs of each side on (fewer: about one point)."""
    if n < min_runs:
        return f"inconclusive (fewer than {min_runs} runs)"
    side = words[0] if lo > 0 else words[1] if hi < 0 else None
    if side is None:
        return "inconclusive"
    return "confirmed" if side == direction else f"refuted ({side})"


# -- the measures --------------------------------------------------------------------------------------------

def _eval_reached(case: Case) -> tuple[str, str]:
    check, mine = case.check, case.mine
    thr = threshold_of(check, mine.runs)
    k = len(reached(mine.evals, thr, check.by_episode, check.of) & set(mine.runs["run_dir"]))
    by = f" by episode {check.by_episode}" if check.by_episode is not None else ""
    what = "evaluated" if check.of == "mean" else "had every evaluation episode"
    text = f"{k} of {mine.n} {what} >= {thr:g}{by}"
    if check.by_episode is not None:
        text += f"; {episodes_run(mine.runs)}"

    def control_k(c: Evidence) -> int:
        return len(reached(c.evals, thr, case.horizon, check.of) & set(c.runs["run_dir"]))

    verdict, notes = _holds(case, k, control_k, f"{what} >= {thr:g}")
    return verdict, "; ".join(x for x in (text, notes) if x)


def _train_reached(case: Case) -> tuple[str, str]:
    check, mine = case.check, case.mine
    thr = threshold_of(check, mine.runs)
    first = train_first_reached(mine, thr)
    by = check.by_episode if check.by_episode is not None else np.inf
    k = sum(e <= by for e in first.values())
    text = f"{k} of {mine.n} reached a {window_of(mine.runs)} training average >= {thr:g}" + \
        (f" by episode {check.by_episode}" if check.by_episode is not None else "")

    def control_k(c: Evidence) -> int:
        return sum(e <= case.horizon for e in train_first_reached(c, thr).values())

    verdict, notes = _holds(case, k, control_k, f"reached a {window_of(case.control.runs) if case.control else ''} "
                                                f"training average >= {thr:g}")
    return verdict, "; ".join(x for x in (text, notes) if x)


def _solved_in_training(case: Case) -> tuple[str, str]:
    check, runs = case.check, case.mine.runs
    first = pd.to_numeric(runs["episodes_to_solve"], errors="coerce")
    k = int((first <= (check.by_episode or np.inf)).sum())
    by = f" by episode {check.by_episode}" if check.by_episode is not None else ""
    firsts = ", ".join(str(int(e)) for e in first.dropna().sort_values())
    text = f"{k} of {case.mine.n} reached a {window_of(runs)} training average of {solve_threshold(runs):g}{by}" + \
        (f" (first at episode {firsts})" if firsts else "")
    def control_k(c: Evidence) -> int:
        return int((pd.to_numeric(c.runs["episodes_to_solve"], errors="coerce") <= case.horizon).sum())

    verdict, notes = _holds(case, k, control_k, "reached it")
    return verdict, "; ".join(x for x in (text, notes) if x)


def _dips(case: Case) -> tuple[str, str]:
    d = float(case.mine.runs["dips"].mean())
    return ("confirmed" if d >= case.check.at_least else "not seen"), f"{d:.1f} dips a run"


def _dips_vs_baseline(case: Case) -> tuple[str, str]:
    mine = case.mine.runs["dips"].to_numpy(float)
    if case.baseline is None or not case.baseline.n:
        return "inconclusive", f"{mine.mean():.1f} dips a run; no baseline to compare with"
    base = case.baseline.runs["dips"].to_numpy(float)
    lo, hi = two_sample_ci(mine, base, lambda a, b: a.mean() - b.mean())
    diff = mine.mean() - base.mean()
    v = _direction(case.check.direction, lo, hi, min(len(mine), len(base)), case.min_runs, ("more", "fewer"))
    return v, (f"{mine.mean():.1f} dips a run against the baseline's {base.mean():.1f} (difference {_num(diff)} "
               f"[{_num(lo)}, {_num(hi)}])")


def _final_vs_baseline(case: Case) -> tuple[str, str]:
    row = case.mine.row
    base_n = case.baseline.n if case.baseline is not None else 0
    diff = row.get("iqm_diff_vs_baseline") if row is not None else np.nan
    if diff is None or pd.isna(diff):
        return "inconclusive", "no baseline to compare with"
    lo, hi = row["iqm_diff_lo"], row["iqm_diff_hi"]
    what = "IQM" if iqm_trims(case.mine.n) or iqm_trims(base_n) else "mean"
    return (_direction(case.check.direction, lo, hi, min(case.mine.n, base_n), case.min_runs),
            f"{what} - baseline {_num(diff)} [{_num(lo)}, {_num(hi)}]")


def _value_bias_vs_baseline(case: Case) -> tuple[str, str]:
    mine = case.mine.runs["value_bias"].dropna().to_numpy(float)
    base = case.baseline.runs["value_bias"].dropna().to_numpy(float) if case.baseline is not None else np.array([])
    if not len(base) or not len(mine):
        return "inconclusive", "no baseline value bias to compare with"
    diff = float(mine.mean() - base.mean())
    lo, hi = two_sample_ci(mine, base, lambda a, b: a.mean() - b.mean())
    return (_direction(case.check.direction, lo, hi, min(len(mine), len(base)), case.min_runs),
            f"value bias {_num(mine.mean())} against the baseline's {_num(base.mean())} (difference "
            f"{_num(diff)} [{_num(lo)}, {_num(hi)}])")


def _earlier_than_baseline(case: Case) -> tuple[str, str]:
    thr = threshold_of(case.check, case.mine.runs)
    mine = first_reached(case.mine.evals, thr)
    base = first_reached(case.baseline.evals, thr) if case.baseline is not None else pd.Series(dtype=float)
    if not len(base):
        return "inconclusive", f"no baseline run evaluated >= {thr:g}"
    med = float(base.median())
    k = int((mine < med).sum())
    firsts = ", ".join(_k(s) for s in mine.sort_index()) or "none"
    return _holds(case, k)[0], (f"{k} of {case.mine.n} first evaluated >= {thr:g} before the baseline's median "
                                f"{_k(med)} (here: {firsts})")


COUNTED = ("none", "all", "majority")
MEASURES: dict[str, Measure] = {
    "eval_reached": Measure(
        frozenset({"threshold", "by_episode", "holds", "of"}), ("threshold", "holds"), _eval_reached,
        "eval_reached counts the runs with an evaluation mean (of: min, every episode of one evaluation) >= the "
        "threshold, by the episode named", COUNTED, first=eval_first_episode),
    "train_reached": Measure(
        frozenset({"threshold", "by_episode", "holds"}), ("threshold", "holds"), _train_reached,
        "train_reached counts the runs whose training return, averaged over the env's solve window (full windows), "
        "was >= the threshold, by the episode named", COUNTED, first=train_first_episode),
    "solved_in_training": Measure(
        frozenset({"by_episode", "holds"}), ("holds",), _solved_in_training,
        "solved_in_training counts the runs whose solve-window training average reached the solve threshold",
        COUNTED),
    "dips": Measure(frozenset({"at_least"}), ("at_least",), _dips,
                    "dips is confirmed at the mean count a run given, else not seen"),
    "dips_vs_baseline": Measure(
        frozenset({"direction"}), ("direction",), _dips_vs_baseline,
        "dips_vs_baseline compares the mean dips a run with the baseline's: more or fewer only where the "
        "difference's percentile-bootstrap interval (both resampled) excludes 0", directions=("more", "fewer"),
        compares=True),
    "final_vs_baseline": Measure(
        frozenset({"direction"}), ("direction",), _final_vs_baseline,
        "final_vs_baseline is higher or lower only where the interval of the final scores' difference to the "
        "baseline (the IQMs', the means' below 4 runs) excludes 0", directions=("higher", "lower"), compares=True),
    "value_bias_vs_baseline": Measure(
        frozenset({"direction"}), ("direction",), _value_bias_vs_baseline,
        "value_bias_vs_baseline is higher or lower only where the interval of the mean value bias' difference to "
        "the baseline excludes 0", directions=("higher", "lower"), compares=True),
    "earlier_than_baseline": Measure(
        frozenset({"threshold", "holds"}), ("threshold", "holds"), _earlier_than_baseline,
        "earlier_than_baseline counts the runs whose first evaluation >= the threshold came before the baseline's "
        "median first one", ("any",), compares=True),
}

HOLDS_RULES = {
    "none": "'none' (a never) is refuted when any run did, at any budget; confirmed only when every run trained "
            "past the horizon of {horizon} episodes and the control ({control}) did within it in more than half "
            "its runs, on the same measure; otherwise not refuted at this budget",
    "all": "'all' is confirmed when every run did, refuted when one did not though every run trained past the "
           "episode named, else inconclusive at this budget",
    "majority": "'majority' is confirmed when more than half did; else not yet at this budget while a run is short "
                "of the horizon, and not seen past it",
    "any": "'any' is confirmed when one did",
}
