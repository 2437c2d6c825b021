"""A generated block of a markdown file (docs/results.md, README.md): the text between a study's two markers,
``<!-- results:STUDY:start ... -->`` and ``<!-- results:STUDY:end -->``, replaced by a report's table
(``update_readme``), its headings one level down (``readme_block``); the rest of the file is left as it is.
"""

from __future__ import annotations

from pathlib import Path

from td3lab.analysis.load import AnalysisError


def readme_block(study: str, summary_md: str) -> str:
    """The block of a README that shows a study's table: between its two markers, the report's summary.md."""
    body = summary_md.split("\n### Columns", 1)[0].strip()
    if body.startswith("# "):  # the report's own title; the README has its own headings
        body = body.split("\n", 1)[1].strip() if "\n" in body else ""
    body = "\n".join("#" + line if line.startswith("#") else line for line in body.splitlines())  # one level down
    return f"<!-- results:{study}:start (td3lab report --readme) -->\n{body}\n<!-- results:{study}:end -->"


def update_readme(readme: Path, study: str, summary_md: str) -> bool:
    """Replace the study's block in ``readme`` (it must have the two markers); whether anything changed."""
    text = readme.read_text(encoding="utf-8")
    start, end = f"<!-- results:{study}:start", f"<!-- results:{study}:end -->"
    if start not in text or end not in text:
        raise AnalysisError(f"{readme} has no '{start} ...' / '{end}' markers for the table")
    head, rest = text.split(start, 1)
    tail = rest.split(end, 1)[1]
    new = head + readme_block(study, summary_md) + tail
    if new != text:
        readme.write_text(new, encoding="utf-8")
    return new != text
