"""The seed study's claims at its horizon, under each training loop, read from every shipped study of that loop:
one row a check of a claim, one column a loop (``horizon_markdown``), and the figure beside it
(``horizon_figure``: the training return per episode, one panel a configuration, each loop's seeds from the study
that trained them furthest, the horizon marked).

A loop is one or more studies trained under it, each at its own budget and summarised on its own, so that every
comparison with a baseline stays inside one study. A cell follows ``RULES``, in this order:

- a never (holds: none) that a study of the loop refutes is refuted, at any budget: the cell names the
  furthest-trained study that refutes it, and the first training episode a run of any study of the loop did it
  (and how many did by the horizon, where a rise came after it);
- a never no study refutes, and a check that needs the horizon (holds: all, majority, any: the headline's "by
  episode 850", "learns"), are read from a study whose runs of the configuration all trained past the horizon; a
  never's control is the loop's baseline trained past it, in the same study or else another of the loop (named);
- a comparison with the baseline (a measure that ``compares``) is read within one study, where the
  configuration's and the baseline's runs all trained past the horizon;
- otherwise the cell says "not run to the horizon", with the verdict of the loop's study that trained furthest
  beside it, labelled with that study's budget.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import matplotlib.pyplot as plt
import pandas as pd

from td3lab.analysis import plots
from td3lab.analysis.captions import made_by
from td3lab.analysis.claims import Check, Claim, StudyClaims, find_claims, read_claims, walk_returns
from td3lab.analysis.figures import included_runs, save_figures, seed_group
from td3lab.analysis.load import AnalysisError, load_runs
from td3lab.analysis.loops import LOOP_COLORS, summary_row
from td3lab.analysis.measures import MEASURES, NOT_YET, Case, Evidence, episodes_run
from td3lab.analysis.stats import CONFIDENCE, summarize

BLOCK = "horizon"  # its block in a README: the results:horizon markers
NOT_RUN = "not run to the horizon"
RULES = ("a never is refuted where any study of the loop refutes it, at any budget (the cell names the "
         "furthest-trained study that does, the first episode a run of the loop did it, and how many did by the "
         "horizon where a rise came only after it); a never no study refutes, and a check read by an episode or "
         "over the training ('by episode 850', 'learns'), are read from a study whose runs all trained past the "
         "horizon of {horizon} episodes, a never against the loop's {control} trained past it (another study's "
         "where named); a comparison with the {control} is read within one study, both trained past the horizon; "
         f"otherwise '{NOT_RUN}', with the verdict of the study that trained furthest, labelled with its budget")
WORDS = {  # each verdict word the table uses, in one line
    "refuted": "a run rose where the claim says never, or the claim's count failed with every run past its episode",
    "confirmed": "the claim's count held (a never: no run rose, every run past the horizon, beside a control that "
                 "rose)",
    NOT_YET: "no run did it, but the runs or their control do not show that it never will",
    "not seen": "fewer runs did it than the claim needs (more than half for 'learns', one for 'at times faster')",
    "not yet at this budget": "fewer than half did it while a run is short of the horizon",
    "inconclusive": "the interval of the difference to the baseline includes 0",
    NOT_RUN: "no study of the loop trained this configuration past the horizon",
}


def _steps(n: float) -> str:
    n = int(n)
    return f"{n / 1e6:g}M" if n >= 1_000_000 else f"{n / 1e3:g}k" if n >= 1000 else str(n)


@dataclass(frozen=True)
class Study:
    """One study of a loop: its results dir's name, its runs, summary and per-run table (stats.summarize)."""

    name: str
    path: Path
    runs: object  # load.Runs
    summary: pd.DataFrame
    table: pd.DataFrame

    def rows(self, name: str) -> pd.DataFrame:
        return included_runs(self.table, "name", name)

    def evidence(self, name: str) -> Evidence:
        return Evidence.of(self.rows(name), self.runs.evals, self.runs.episodes, summary_row(self.summary, name))

    @property
    def budget(self) -> str:
        """The study's budget in words: its step budget, or its episode budget with the steps as a cap."""
        t = self.table[self.table["included"]] if len(self.table) else self.table
        steps = sorted({int(v) for v in pd.to_numeric(t["total_steps"], errors="coerce").dropna()})
        episodes = sorted({int(v) for v in pd.to_numeric(t["total_episodes"], errors="coerce").dropna()})
        cap = "/".join(_steps(s) for s in steps) or "?"
        return f"{'/'.join(f'{e:,}' for e in episodes)} episodes (cap {cap} steps)" if episodes else f"{cap} steps"


def reach(ev: Evidence) -> int:
    """How far every one of the runs trained: the fewest training episodes among them (0 without a run)."""
    return int(ev.runs["episodes"].min()) if ev.n else 0


@dataclass(frozen=True)
class Cell:
    verdict: str
    counts: str = ""  # k of n, or a comparison's difference
    study: Study | None = None
    note: str = ""  # the first rise, the control's study, or the shorter budget's verdict

    def markdown(self) -> str:
        where = f"{self.study.name}, {self.study.budget}" if self.study is not None else ""
        parts = [f"**{self.verdict}**" + (f" ({self.counts})" if self.counts else ""), where, self.note]
        return " · ".join(p for p in parts if p)


def _counts(verdict_text: str, mine: Evidence) -> str:
    """The k of n a counting measure's text opens with; a comparison's difference as it states it."""
    m = re.match(r"(\d+) of (\d+)", verdict_text)
    if m:
        return f"{m.group(1)} of {m.group(2)}"
    return f"n = {mine.n}; " + verdict_text.split("; ")[0] if verdict_text else f"n = {mine.n}"


OWN = "own"  # _judge's control: the study's own


def _judge(claims: StudyClaims, check: Check, study: Study, name: str, control: Evidence | None | str = OWN
           ) -> tuple[str, str]:
    """The check's verdict and counts on ``study``'s runs of ``name``, beside its baseline, and the control given
    (None: no control past the horizon)."""
    ctrl = study.evidence(claims.control or "baseline") if control is OWN else control
    return MEASURES[check.measure].judge(Case(check, study.evidence(name), study.evidence("baseline"), ctrl,
                                              claims.horizon, claims.control, claims.min_runs))


def _past(ev: Evidence, horizon: int) -> bool:
    return ev.n > 0 and reach(ev) >= horizon


def _short(claims: StudyClaims, check: Check, name: str, have: list[Study]) -> Cell:
    """No study of the loop trained past the horizon: the verdict of the one that trained furthest, by its budget
    and the episodes its runs reached."""
    s = max(have, key=lambda st: reach(st.evidence(name)))
    ev = s.evidence(name)
    v, text = _judge(claims, check, s, name)
    return Cell(NOT_RUN, note=f"at {s.budget} ({s.name}; {episodes_run(ev.runs)}): {v} ({_counts(text, ev)})")


def _control(claims: StudyClaims, loop: list[Study], study: Study) -> tuple[Evidence | None, Study | None]:
    """The loop's control trained past the horizon: in ``study`` itself, else the first other study that has it."""
    name = claims.control or "baseline"
    for s in [study, *[x for x in loop if x is not study]]:  # the study's own first
        ev = s.evidence(name)
        if _past(ev, claims.horizon):
            return ev, s
    return None, None


def cell(claims: StudyClaims, claim: Claim, check: Check, loop: list[Study]) -> Cell:
    """One check of one claim under one loop (its studies), by ``RULES``."""
    name, horizon = claim.configuration, claims.horizon
    have = [s for s in loop if s.evidence(name).n]
    if not have:
        return Cell("no completed run")
    measure = MEASURES[check.measure]
    if measure.compares:
        both = [s for s in have if _past(s.evidence(name), horizon) and _past(s.evidence("baseline"), horizon)]
        if not both:
            paired = [s for s in have if s.evidence("baseline").n]
            if not paired:
                return Cell(NOT_RUN, note="no study of the loop holds its baseline beside it")
            return _short(claims, check, name, paired)
        s = max(both, key=lambda st: reach(st.evidence(name)))
        v, text = _judge(claims, check, s, name)
        return Cell(v, _counts(text, s.evidence(name)), s)
    if check.holds == "none":
        refuting = []
        for s in have:
            v, text = _judge(claims, check, s, name)
            if v == "refuted":
                refuting.append((s, text))
        if refuting:
            # The furthest-trained study that refutes it: its k of n is the most complete reading.
            s, text = max(refuting, key=lambda st: (_past(st[0].evidence(name), horizon), reach(st[0].evidence(name))))
            return Cell("refuted", _counts(text, s.evidence(name)), s, _first_note(check, name, horizon, s, refuting))
    past = [s for s in have if _past(s.evidence(name), horizon)]
    if not past:
        return _short(claims, check, name, have)
    s = max(past, key=lambda st: reach(st.evidence(name)))
    if check.holds != "none":
        v, text = _judge(claims, check, s, name)
        return Cell(v, _counts(text, s.evidence(name)), s)
    control, where = _control(claims, loop, s)
    v, text = _judge(claims, check, s, name, control)
    m = re.search(r"control \w+: (\d+ of \d+)", text)
    note = f"control {claims.control or 'baseline'}: {m.group(1) if m else 'none past the horizon'}" + (
        f" in {where.name}, {where.budget}" if where is not None and where is not s else "")
    return Cell(v, _counts(text, s.evidence(name)), s, note)


def _first_note(check: Check, name: str, horizon: int, study: Study, refuting: list[tuple[Study, str]]) -> str:
    """Where a refuted never first rose: the earliest episode a run of any refuting study did it (that study named
    where it is not the cell's), and how many of the cell's runs did by the horizon where some did only after it."""
    first = MEASURES[check.measure].first
    if first is None:
        return ""
    earliest = min(((e, s) for s, _ in refuting for e in first(check, s.evidence(name)).values()),
                   key=lambda x: x[0], default=None)
    if earliest is None:
        return ""
    mine = first(check, study.evidence(name))
    note = f"first at episode {earliest[0]}" + (f" ({earliest[1].name})" if earliest[1] is not study else "")
    by = sum(e <= horizon for e in mine.values())
    if by != len(mine):
        note += f"; {by} of {study.evidence(name).n} by episode {horizon}"
    return note


def load_studies(loops: dict[str, list[Path]]) -> dict[str, list[tuple[Path, object]]]:
    """Each loop's studies as read (path, load.Runs); a study is named by its folder's name, each given once."""
    out, names = {}, {}
    for label, paths in loops.items():
        out[label] = []
        for path in map(Path, paths):
            if path.name in names:
                raise AnalysisError(f"{path}: a study named {path.name} is given twice ({names[path.name]}); "
                                    "allowed: each study once, under one loop")
            names[path.name] = path
            out[label].append((path, load_runs(path)))
    return out


def summarized(loaded: dict[str, list[tuple[Path, object]]], files: list[StudyClaims] = ()) -> dict[str, list[Study]]:
    """Each loaded study summarised on its own (stats.summarize), with the claims files' walk returns."""
    walk = walk_returns(list(files))
    return {label: [Study(path.name, path, runs, *summarize(runs, walk_returns=walk)) for path, runs in studies]
            for label, studies in loaded.items()}


def cells(claims: StudyClaims, loops: dict[str, list[Study]]) -> list[tuple[Claim, Check, list[Cell]]]:
    """Every check of every claim with its cell under each loop, in the claims file's order."""
    return [(claim, check, [cell(claims, claim, check, loop) for loop in loops.values()])
            for claim in claims.claims for check in claim.checks]


def horizon_markdown(rows: list[tuple[Claim, Check, list[Cell]]], loops: list[str]) -> str:
    """The table: one row a check of a claim (the study's words on its first row), one column a loop."""
    head = ["configuration", "the seed study's claim", "check", *loops]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for claim, check, row in rows:
        first = check is claim.checks[0]
        lines.append("| " + " | ".join([claim.configuration if first else "", claim.words if first else "",
                                         check.label or "-", *(c.markdown() for c in row)]) + " |")
    return "\n".join(lines) + "\n"


def words_line(rows: list[tuple[Claim, Check, list[Cell]]]) -> str:
    """What each verdict word the table uses means (``WORDS``), in one line."""
    text = " ".join(c.markdown() for _, _, row in rows for c in row)
    used = [w for w in WORDS if f"**{w}**" in text or f": {w} (" in text]
    return ("Verdict words: " + "; ".join(f"*{w}*: {WORDS[w]}" for w in used) + ". (k of n): of the cell's n "
            "completed runs, the k that did what the check counts (reached the score, or rose above 0).")


def reading_lines() -> list[str]:
    """How to read any verdict of a results page, once: every verdict word (``WORDS``) and what an interval and an
    IQM are worth at the small n of these studies (captions.what_covers says the same for one table)."""
    return ["Verdict words: " + "; ".join(f"*{w}*: {WORDS[w]}" for w in WORDS) + "; a verdict 'at this budget' "
            "is read at its study's budget, and may change past it.",
            f"Intervals: {CONFIDENCE:.0%} percentile bootstrap over runs. With fewer than 5 runs a percentile "
            "interval on n runs is close to [min, max] of the runs and under-covers: judge on the counts (k of n) "
            "too. Below 4 runs the IQM (a 25% trimmed mean) trims no run and is the mean, and a difference to the "
            "baseline is of the two sides' means."]


def horizon_caption(claims: StudyClaims, loops: dict[str, list[Study]]) -> list[str]:
    out = []
    for label, studies in loops.items():
        parts = []
        for s in studies:
            n = s.table[s.table["included"]].groupby("name").size() if len(s.table) else pd.Series(dtype=int)
            parts.append(f"{s.name} ({s.path}, {s.budget}: " + ", ".join(f"{k} {v}" for k, v in n.items())
                         + f"; {made_by(s.table, short=True) or 'no provenance recorded'})")
        out.append(f"{label}: " + "; ".join(parts) + ".")
    out.append("Rules (td3lab horizon): " + RULES.format(horizon=claims.horizon, control=claims.control) + ".")
    out.append("A cell's counts are its study's completed runs; at n = 3 a percentile interval over runs is about "
               "[min, max], so a comparison with the baseline is rarely told apart there.")
    return out


def _source(studies: list[Study], name: str) -> Study | None:
    """The study of a loop whose runs of ``name`` trained furthest (the one its horizon cells read)."""
    have = [s for s in studies if s.evidence(name).n]
    return max(have, key=lambda s: reach(s.evidence(name))) if have else None


def horizon_figure(claims: StudyClaims, loops: dict[str, list[Study]], window: int = 100, ncols: int = 3
                   ) -> plt.Figure:
    """The seed's Figure 1 at its horizon: the training return's ``window``-episode moving average per episode, one
    panel a configuration of the claims, each loop's seeds from the study that trained it furthest."""
    palette = dict(zip(loops, LOOP_COLORS, strict=False))
    panels = []
    for claim in claims.claims:
        groups, where = [], []
        for label, studies in loops.items():
            s = _source(studies, claim.configuration)
            if s is None:
                where.append(f"{label}: not run")
                continue
            groups.append(seed_group(s.runs, s.rows(claim.configuration), "train_return_ma_episode", window,
                                     palette[label], label))
            where.append(f"{label}: {s.name}")
        # Every panel reaches the horizon, so that a loop's seeds that stopped short of it show as short.
        xmax = max([float(s.rows(claim.configuration)["episodes"].max()) for studies in loops.values()
                    for s in [_source(studies, claim.configuration)] if s is not None] + [claims.horizon])
        panels.append({"title": "\n".join([claim.configuration, *where]), "groups": groups, "xmax": xmax})
    rows = [panels[i:i + ncols] for i in range(0, len(panels), ncols)]
    origin = "; ".join(f"{s.name}: {made_by(s.table, short=True) or 'no provenance recorded'}"
                       for studies in loops.values() for s in studies)
    fig = plots.seed_panels(rows, f"{claims.env} training return, {window}-episode moving average, per episode: each "
                            f"loop's seeds from the study that trained them furthest; dotted: the seed study's "
                            f"horizon (episode {claims.horizon})\nthin: each seed; bold: their mean where every seed "
                            "has a value", "episode", "return per episode", sharex=False, row_height=2.4,
                            marks=True, vline=claims.horizon, panel_width=3.5)
    plots.footer(fig, origin)
    return fig


def write_horizon(loops: dict[str, list[Path]], out: Path, claims: str | Path | None = None,
                  figures: bool = True) -> tuple[Path, str]:
    """horizon.md (the table and its caption) and horizon.png/.pdf in ``out``; returns (out, markdown). The claims:
    ``claims``, else the first claims file that lists every study given. Everything is computed before anything is
    written: an error leaves ``out`` as it was. ``figures=False``: horizon.md only, the same bytes."""
    if not loops or any(not paths for paths in loops.values()):
        raise AnalysisError("no loop given; allowed: LABEL=PATH[,PATH...] a loop, e.g. per_step=results/ablation")
    loaded = load_studies(loops)
    names = sorted({str(x) for ss in loaded.values() for _, runs in ss for x in runs.runs["study"]})
    files = [read_claims(claims)] if claims is not None else find_claims(names, every=True)
    if not files:
        raise AnalysisError(f"no claims file lists every study given ({', '.join(names)}); give one with --claims")
    study = files[0]
    if study.horizon is None:
        raise AnalysisError(f"{study.path}: horizon = None: the horizon table needs the file's horizon (training "
                            "episodes)")
    if len(loaded) > len(LOOP_COLORS):
        raise AnalysisError(f"{len(loaded)} loops given; at most {len(LOOP_COLORS)} (one colour each)")
    studies = summarized(loaded, files)
    rows = cells(study, studies)
    md = "".join(["# The seed study's claims at its horizon, under each loop\n\n", words_line(rows), "\n\n",
                  horizon_markdown(rows, list(studies)), "\n", *(f"- {line}\n" for line in horizon_caption(study,
                                                                                                       studies))])
    figs = {"horizon": horizon_figure(study, studies)} if figures else {}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    save_figures(figs, out)
    (out / "horizon.md").write_text(md)
    return out, md
