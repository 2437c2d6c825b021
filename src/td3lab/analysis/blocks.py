"""A generated block of a markdown file (docs/results.md, README.md): the text between a study's two markers,
``<!-- results:STUDY:start ... -->`` and ``<!-- results:STUDY:end -->``, replaced by a report's table
(``update_readme``), its headings one level down (``readme_block``), or any other generated block
(``replace_block``: the bench's speed figures); the rest of the file is left as it is.
"""

from __future__ import annotations

import re
from pathlib import Path

from td3lab.analysis.load import AnalysisError

RULES = "rules"  # the block of a page that writes out every claims file's verdict rules, once (rules_block)
READING = "[How to read a verdict](#how-to-read-a-verdict)"  # the page's section that says how, once
# A report's or comparison's verdict-rules line (claims.rules): in a page's block, a pointer to its rules block.
_RULES_LINE = re.compile(r"^(- )?Verdict rules \(td3lab\.analysis\.measures; claims from ([^)]+)\): .*$", re.M)
# A claim's line ends with each seed's line (captions._seed_line), which the report's summary.md keeps.
_SEED_LINES = re.compile(r"(?<=\.) seed \d+: first eval >= 0 .*$", re.M)
# What a claim's line repeats of the table's columns after its counts (captions._shown): eval >= solved,
# P(> baseline) and dips.
_TABLE_ECHO = re.compile(r"(n=\d+\))(; \d+ of \d+ evaluated >= [\d.]+)?(; P\(> baseline\) [\d.-]+)?"
                         r"(; dips [\d.-]+ a run( \(baseline [\d.-]+\))?)?")
# The caption's two notes on small n (captions.what_covers): on a page, said once under READING.
_SMALL_N = re.compile(r"^- With fewer than 5 runs \(here n = ([0-9-]+)\) .*\n", re.M)
_IQM_NOTE = re.compile(r"^- Below 4 runs a cell the IQM .*\n", re.M)
_INTERVALS = re.compile(r"^(- Intervals: .*)\.$", re.M)


def _tables_once(body: str, runs_link: str | None) -> str:
    """``body`` with each table printed once: a later table with the first one's header (a claims section's rows
    of it) is left out; with ``runs_link``, the table of runs (one row a seed) becomes a line that links to it."""
    paragraphs, first, out = body.split("\n\n"), None, []
    for para in paragraphs:
        header = para.split("\n", 1)[0]
        if header.startswith("|"):
            if first is None:
                first = header
            elif header == first:
                continue
            elif runs_link and "| seed | state |" in header:
                para = f"Each run's row and line (its final score, first eval >= 0, dips, how its last episodes end, " \
                       f"value bias, commits): [{runs_link}]({runs_link})."
        out.append(para)
    return "\n\n".join(out)


def readme_block(study: str, summary_md: str, writer: str = "td3lab report --readme",
                 runs_link: str | None = None) -> str:
    """The block of a README that shows a study's table: between its two markers, the report's summary.md, each
    table once (``_tables_once``: the table of runs becomes a link to ``runs_link``, the report's summary.md, where
    given, and a claim's line then ends at its counts: each seed's line is there, and the table shows the rest); the
    start marker names the command that wrote it (``writer``). Its verdict-rules line and its notes on small n
    become pointers to the page's rules block, where each claims file's rules and how to read them are written out
    once."""
    body = _tables_once(summary_md.split("\n### Columns", 1)[0].strip(), runs_link)
    body = _RULES_LINE.sub(lambda m: f"{m.group(1) or ''}Verdict rules: {m.group(2)}'s, under {READING}.", body)
    if runs_link:  # each seed's line is in the report's summary.md, which the block links; the table is above
        body = _TABLE_ECHO.sub(r"\1", _SEED_LINES.sub("", body))  # the counts' n=N) stays
    small = _SMALL_N.search(body)
    if small:
        body = _IQM_NOTE.sub("", _SMALL_N.sub("", body))
        body = _INTERVALS.sub(lambda m: f"{m.group(1)}; at n = {small.group(1)} about [min, max] of the runs, and "
                                        f"the IQM is the mean below 4 runs: {READING}.", body, count=1)
    if body.startswith("# "):  # the report's own title; the README has its own headings
        body = body.split("\n", 1)[1].strip() if "\n" in body else ""
    body = "\n".join("#" + line if line.startswith("#") else line for line in body.splitlines())  # one level down
    return f"<!-- results:{study}:start ({writer}) -->\n{body}\n<!-- results:{study}:end -->"


def _markers(name: str) -> tuple[str, str]:
    """The start (without its closing text) and end markers of the ``results:NAME`` block."""
    return f"<!-- results:{name}:start", f"<!-- results:{name}:end -->"


def check_page(page: Path, name: str) -> str:
    """``page``'s text, where it is a file with both ``results:NAME`` markers; otherwise an AnalysisError naming
    it and what is allowed. Commands call it before they write anything, so a bad page leaves no output."""
    start, end = _markers(name)
    if not Path(page).is_file():
        what = "a directory, not a file" if Path(page).is_dir() else "no such file"
        raise AnalysisError(f"{page}: {what}; allowed: an existing markdown page with '{start} ...' / '{end}' "
                            "markers")
    text = Path(page).read_text(encoding="utf-8")
    if start not in text or end not in text:
        raise AnalysisError(f"{page} has no '{start} ...' / '{end}' markers for the table")
    return text


def replace_block(page: Path, name: str, block: str) -> bool:
    """Replace the text between ``page``'s two ``results:NAME`` markers, the markers included, by ``block``
    (which holds its own); whether anything changed. A page ``check_page`` refuses is left as it was."""
    text = check_page(page, name)
    start, end = _markers(name)
    head, rest = text.split(start, 1)
    new = head + block + rest.split(end, 1)[1]
    if new != text:
        page.write_text(new, encoding="utf-8")
    return new != text


def rules_block(lines: list[str], writer: str = "td3lab report --readme") -> str:
    """The rules block: one claims file's verdict rules a line (claims.rules)."""
    return f"<!-- results:{RULES}:start ({writer}) -->\n" + "".join(f"- {line}\n" for line in lines) + \
        f"<!-- results:{RULES}:end -->"


def update_rules(page: Path, lines: list[str]) -> bool | None:
    """Write the rules block into ``page`` where it has its markers (None where it has none)."""
    start, end = _markers(RULES)
    text = Path(page).read_text(encoding="utf-8")
    if start not in text or end not in text:
        return None
    return replace_block(page, RULES, rules_block(lines))


def update_readme(readme: Path, study: str, summary_md: str, writer: str = "td3lab report --readme",
                  runs_link: str | None = None) -> bool:
    """Replace the study's block in ``readme`` (it must have the two markers), written by ``writer``; whether
    anything changed."""
    return replace_block(readme, study, readme_block(study, summary_md, writer, runs_link))


def link_from(page: Path, target: Path) -> str:
    """``target`` as a markdown link from ``page``: relative to the page's folder, with '/' separators."""
    import os

    return Path(os.path.relpath(Path(target).resolve(), Path(page).resolve().parent)).as_posix()
