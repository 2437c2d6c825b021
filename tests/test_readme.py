"""The README and docs/ are a contract: every command in their shell code blocks is read from the files themselves and
composes, parses or dry-runs here, so a renamed key, option or make target fails CI; the numbers the README quotes
are the code's, and the results pages hold no hand-written number.

- ``td3lab-train ...``: composed with Hydra and validated (a sweep's comma lists and ranges by their first value);
  the ones that print (``--help``, ``--cfg job``) run for real.
- ``td3lab <command> ...``: parsed by td3lab's own argument parser.
- ``make <target>``: a dry run (``make -n``) of the target.
- Anything else is listed in NOT_RUN with the reason.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
from pathlib import Path

import pytest
from helpers import REPO, TRAIN, compose_cfg

from td3lab.config import validate
from td3lab.tools import build_parser

README = (REPO / "README.md").read_text()
DOCS = {p: p.read_text() for p in sorted((REPO / "docs").glob("*.md"))}
PAGES = {REPO / "README.md": README, **DOCS}
# Lines of the shell code blocks that are not td3lab's to check, and why.
NOT_RUN = {
    "tensorboard": "TensorBoard's own command (the tensorboard extra); td3lab writes the event files it reads",
    "mkdir": "shell setup of the next command (a config folder of the user's): run by the test that uses it",
}


COMMAND_WORDS = ("td3lab-train", "td3lab", "make", *NOT_RUN)


def readme_commands() -> list[str]:
    """Every command line of the plain code blocks of the README and of docs/ (their output blocks, tables of text,
    are left out), comments stripped."""
    out = []
    for lang, block in re.findall(r"```([a-z]*)\n(.*?)```", "\n".join(PAGES.values()), re.S):
        lines = [line for line in block.splitlines() if line.strip()]
        if lang not in ("", "sh", "bash") or not lines or lines[0].split()[0] not in COMMAND_WORDS:
            continue  # an output block (td3lab bench's figures, the layout) or another language
        for line in lines:
            if line.split()[0] in COMMAND_WORDS:
                out.append(re.sub(r"\s+#\s.*$", "", line).strip())  # as typed, less its trailing comment
    return out


COMMANDS = readme_commands()


def test_the_readme_has_the_commands_this_test_checks():
    kinds = {shlex.split(c)[0] for c in COMMANDS}
    assert {"td3lab-train", "td3lab", "make"} <= kinds
    assert "make quickstart" in COMMANDS and "make test" in COMMANDS
    assert len(COMMANDS) >= 15


def _first_values(overrides: list[str]) -> list[str]:
    """A sweep's overrides, each swept key at its first value (Hydra's own parser reads them)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parser = OverridesParser.create()
    out = []
    for text in overrides:
        (o,) = parser.parse_overrides([text])
        if o.is_sweep_override():
            first = next(iter(o.sweep_iterator()))
            out.append(f"{o.get_key_element()}={first}")
        else:
            out.append(text)
    return out


def _with_sweeps(overrides: list[str]) -> list[str]:
    from td3lab.paths import SWEEPS_DIR
    from td3lab.sweep import register_sweeps

    register_sweeps(SWEEPS_DIR)
    return overrides


@pytest.mark.parametrize("command", [c for c in COMMANDS if c.startswith("td3lab-train")])
def test_every_training_command_composes_and_validates(command, tmp_path):
    words = shlex.split(command)[1:]
    printing = [w for w in words if w in ("--help", "--cfg", "job")]
    if any(w.startswith("hydra.searchpath=") for w in words):
        # A config folder of the user's: the README's own setup line, then the command itself (through the shell,
        # which expands $PWD), printing its composed config instead of training.
        (setup,) = [c for c in COMMANDS if c.startswith("mkdir")]
        env = {**os.environ, "PATH": f"{Path(TRAIN).parent}{os.pathsep}{os.environ['PATH']}"}
        result = subprocess.run(["bash", "-c", f"{setup} && {command} --cfg job"], cwd=tmp_path, env=env,
                                capture_output=True, text=True, timeout=120)
        assert result.returncode == 0, result.stderr
        assert "name: tau_002" in result.stdout and "tau: 0.002" in result.stdout
        return
    cfg = compose_cfg(_first_values(_with_sweeps([w for w in words if w not in printing])))
    validate(cfg)
    if printing:  # the commands that print: run for real, they must print what the README says they do
        result = subprocess.run([TRAIN, *words], cwd=tmp_path, capture_output=True, text=True, timeout=120)
        assert result.returncode == 0, result.stderr
        assert ("== Fields ==" in result.stdout) if "--help" in words else ("agent:" in result.stdout)
        assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize("command", [c for c in COMMANDS if c.startswith("td3lab ")])
def test_every_td3lab_command_parses(command):
    args = build_parser().parse_args(shlex.split(command)[1:])
    assert callable(args.func)


@pytest.mark.parametrize("command", [c for c in COMMANDS if c.startswith("make ")])
def test_every_make_target_exists(command):
    result = subprocess.run(["make", "-n", *shlex.split(command)[1:]], cwd=REPO, capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr


def test_every_other_command_is_listed_with_its_reason():
    others = {shlex.split(c)[0] for c in COMMANDS} - {"td3lab-train", "td3lab", "make"}
    assert others <= set(NOT_RUN)


@pytest.mark.parametrize("page", list(PAGES), ids=lambda p: p.name)
def test_every_link_of_the_readme_and_docs_names_a_file_of_the_repository(page):
    text = PAGES[page]
    for link in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", text):
        if not link.startswith("http"):
            target = (page.parent / link).resolve()
            assert target.exists() and REPO in target.parents, f"{page.name}: {link}"
    assert "STUDY.md" not in text and "../shared" not in text


def _results_prose() -> str:
    """docs/results.md less what the reports write: its text outside the generated blocks, code spans and link
    targets removed; the names "Stage N" and env ids (BipedalWalker-v3) are names, not numbers."""
    section = (REPO / "docs" / "results.md").read_text(encoding="utf-8")
    section = re.sub(r"<!-- results:(\w+):start.*?<!-- results:\1:end -->", "", section, flags=re.S)
    section = re.sub(r"`[^`]*`", "", section)
    section = re.sub(r"\]\([^)]*\)", "]", section)
    return re.sub(r"\bStage \d\b", "Stage", section)


def test_the_results_hold_no_hand_written_number():
    prose = _results_prose()
    numbers = re.findall(r"(?<![\w.-])\d[\d,.]*", prose)
    assert numbers == [], f"docs/results.md has hand-written numbers {numbers}: let td3lab report --readme write them"
    assert "zero" in prose and "Stage" in prose  # the prose is there: it is read, not skipped


def test_the_results_check_catches_a_hand_written_number():
    planted = "the baseline walked in 2 of 3 seeds"
    assert re.findall(r"(?<![\w.-])\d[\d,.]*", planted) == ["2", "3"]


def test_the_readme_is_a_product_page_in_the_order_a_newcomer_reads():
    """Under ~250 lines: what td3lab is, the two commands, the claims at the seed study's horizon (td3lab horizon's
    table) with its figure, then the links; the 300k stages' headline table lives in docs/results.md."""
    assert len(README.splitlines()) <= 250
    heads = [line for line in README.splitlines() if line.startswith("## ")]
    assert heads[:2] == ["## Two commands", "## What the study found"] and "## Documentation" in heads
    found = README.split("## What the study found", 1)[1].split("\n## ", 1)[0]
    assert "<!-- results:horizon:start" in found and "](results/horizon/horizon.png)" in found
    assert "docs/results.md" in found and "<!-- results:headline:start" not in README
    assert not re.search(r"\bissue \d+|Stage \d stopped", README)  # no project history
    for page in DOCS:
        assert f"docs/{page.name}" in README, page.name  # every docs page is linked


def _minutes(text: str, where: str) -> str:
    """The 'about N minutes' quoted in ``text`` right after ``where``."""
    return re.search(r"about (\d+)\s+minutes", text.split(where, 1)[1], re.I).group(1)


def test_the_times_the_readme_quotes_are_the_makefiles():
    makefile = (REPO / "Makefile").read_text()
    assert _minutes(README, "then the quick study:") == _minutes(makefile, "The main job: the quick study")
    assert _minutes(README, "- `make test`:") == _minutes(makefile, "not a pass.")
    assert _minutes(README, "`make test-quick` is the quick tier") == _minutes(makefile, "The quick tier")
    assert _minutes(makefile, "The main job: the quick study") == \
        _minutes((REPO / "sweeps" / "quick.yaml").read_text(), "Pendulum-v1")
    assert "learns in about 15k steps" in README and "about 15k steps" in (REPO / "conf/env/pendulum.yaml").read_text()


def test_the_band_rule_the_docs_state_is_the_plots_module():
    from td3lab.analysis.plots import MIN_BAND_RUNS

    analysis = (REPO / "docs" / "analysis.md").read_text()
    assert f"only from {MIN_BAND_RUNS} seeds on (`plots.MIN_BAND_RUNS`" in analysis
    assert "at least 2 seeds have data, and its band" in analysis


def test_the_keys_a_launch_may_change_are_the_schemas():
    from td3lab import schema

    rundir = (REPO / "docs" / "rundir.md").read_text().replace("\n  ", " ")
    for key in schema.RESUMABLE_KEYS:
        assert f"`{key}`" in rundir, key


def test_the_run_dir_page_lists_every_csv_column_of_the_schema():
    """docs/rundir.md's row of each CSV names its columns in the schema's order (eval_at_bounds included)."""
    from td3lab import schema

    rundir = (REPO / "docs" / "rundir.md").read_text()
    for name, columns in schema.CSV_FILES.items():
        assert f"| `{name}.csv` | `{', '.join(columns)}`" in rundir, name


def test_the_studies_page_names_every_sweep_and_the_times_page_every_study_target():
    """docs/studies.md's table has a row for each sweep of sweeps/, and docs/troubleshooting.md's table of times
    one for each study target of the Makefile, so a study added is listed with what it runs and what it costs."""
    studies = (REPO / "docs" / "studies.md").read_text()
    rows = {m.group(1).split()[0] for m in re.finditer(r"^\| `([^`]+)` \|", studies, re.M)}
    missing = sorted(p.stem for p in (REPO / "sweeps").glob("*.yaml") if p.stem not in rows)
    assert not missing, f"docs/studies.md's table lacks the sweeps {missing}"
    times = (REPO / "docs" / "troubleshooting.md").read_text()
    targets = re.findall(r"^(study[\w-]*):", (REPO / "Makefile").read_text(), re.M)
    assert "study-stage4" in targets
    missing = [t for t in targets if f"| `make {t}` |" not in times]
    assert not missing, f"docs/troubleshooting.md's table of times lacks {missing}"


def test_the_layout_names_every_module():
    """docs/extending.md's layout has a line for each module of src/td3lab/, so a module added or moved is drawn."""
    text = DOCS[REPO / "docs" / "extending.md"]
    layout = text[text.index("## Layout"):]
    layout = layout[:layout.index("\n```\n", layout.index("```") + 3)]
    src = REPO / "src" / "td3lab"
    missing = [str(p.relative_to(src)) for p in sorted(src.rglob("*.py"))
               if p.name != "__init__.py" and not re.search(rf"^\s+{re.escape(p.name)}\s", layout, re.M)]
    assert not missing, f"docs/extending.md's layout lacks {missing}"


def test_the_readmes_speed_figures_are_what_the_jsons_it_names_give():
    """The speed block is `td3lab speed`'s rendering of the two bench JSONs its start marker names, the ones the
    Makefile's readme-speed target names; a hand-edited figure or a JSON replaced without `make readme-speed`
    fails here."""
    import json

    from td3lab.bench.report import speed_block

    marker = re.search(r"<!-- results:speed:start \(td3lab speed (\S+) (\S+) --readme README.md\) -->", README)
    assert marker, "the README's speed block names no JSONs: run make readme-speed"
    bench, study = marker.groups()
    makefile = (REPO / "Makefile").read_text()
    assert f"SPEED_BENCH ?= {bench}\n" in makefile and f"SPEED_STUDY ?= {study}\n" in makefile
    block = speed_block(json.loads((REPO / bench).read_text()), json.loads((REPO / study).read_text()), [bench, study])
    assert block in README
    assert "SB3's TD3 at its defaults" in block and "SB3's TD3, denormals flushed" in block  # both references


def test_the_docs_study_speed_comparisons_are_what_the_jsons_they_name_give():
    """Each results:speed-study-* block in docs/speed.md is `td3lab speed-compare`'s rendering of the JSONs its
    start marker names, the ones the Makefile's docs-speed target names; a hand-edited figure fails here."""
    import json

    from td3lab.bench.report import study_comparison

    page = DOCS[REPO / "docs" / "speed.md"]
    makefile = (REPO / "Makefile").read_text().replace("$(STUDY_BENCH)", "results/bench/2026-12-18_study")
    makefile = re.sub(r"\\\n\s*", "", makefile)
    markers = re.findall(r"<!-- results:(speed-study-\S+):start \(td3lab speed-compare (.+?) --readme docs/speed.md "
                         r"--name (\S+)\) -->", page)
    assert len(markers) >= 2, "docs/speed.md's study comparisons name no JSONs: run make docs-speed"
    for name, sources, named in markers:
        assert name == named
        assert f"speed-compare {sources} --readme docs/speed.md --name {name}" in makefile
        paths = sources.split()
        data = [json.loads((REPO / p).read_text()) for p in paths]
        block = study_comparison(list(zip(data[::2], data[1::2], strict=True)), paths, "docs/speed.md", name)
        assert block in page


def test_the_docs_bench_texts_are_what_the_jsons_they_name_give():
    """Each results:bench-* block in docs/speed.md is `td3lab bench-text`'s rendering of the JSON its start marker
    names, one the Makefile's docs-speed target names; a hand-edited figure fails here."""
    import json

    from td3lab.bench.report import text_block

    page = DOCS[REPO / "docs" / "speed.md"]
    makefile = (REPO / "Makefile").read_text()
    markers = re.findall(r"<!-- results:(bench-\S+):start \(td3lab bench-text (\S+) --readme docs/speed.md "
                         r"--name (\S+)\) -->", page)
    assert len(markers) == 3, "docs/speed.md's three bench texts name no JSONs: run make docs-speed"
    for name, source, named in markers:
        assert name == named
        assert f"{name.removeprefix('bench-')}:{Path(source).stem}" in makefile
        block = text_block(json.loads((REPO / source).read_text()), source, "docs/speed.md", name)
        assert block in page
        assert "\n```text\nmachine " in block  # the bench's own text, fenced


def test_the_cluster_examples_run_cost_is_the_shipped_runs():
    """docs/studies.md's worked example quotes the wall time of the TD3 paper's loop at 300k steps: the range of the
    shipped runs' status.json, in minutes."""
    import json

    walls = [json.loads(p.read_text())["wall_s"] / 60
             for p in (REPO / "results" / "td3_paper_tasks").glob("baseline/*protocol=td3_paper*/seed_*/status.json")]
    assert len(walls) == 6
    quoted = f"under the paper's loop\ntook {round(min(walls))}-{round(max(walls))} minutes"
    assert quoted in DOCS[REPO / "docs" / "studies.md"]


# The times page's make targets whose wall time a shipped study records: the study's folders under results/ and,
# where the target trains only some of its configurations, those.
TIMED_TARGETS = {
    "make study": (["ablation"], {"baseline", "no_target_noise", "no_exploration_noise", "small_tau",
                                  "policy_delay_1", "policy_delay_3"}),
    "make study-td3paper": (["ablation"], {"single_critic", "ddpg_like"}),
    "make study-stage2": (["ablation_1m"], None),
    "make study-stage3": (["ablation_seed_study"], None),
    "make study-attribution": (["attribution_warmup", "attribution_update_every",
                                "attribution_truncation_as_terminal"], None),
    "make study-stage4": (["ablation_seed_budget"], None),
    "make study-paper-tasks": (["td3_paper_tasks"], None),
}


def _shipped_statuses(studies: list[str], names: set | None) -> list[dict]:
    import json

    out = [json.loads(p.read_text()) for s in studies for p in (REPO / "results" / s).glob("**/seed_*/status.json")]
    return [s for s in out if names is None or s["name"] in names]


@pytest.mark.parametrize("target", list(TIMED_TARGETS))
def test_the_times_page_quotes_each_study_targets_shipped_wall_times(target):
    """docs/troubleshooting.md's row of a study target gives the wall time a run of its shipped runs took, as
    their status.json records it: the range and the median, in minutes (and Stage 4's steps, which its episode
    budget decides)."""
    import statistics

    runs = _shipped_statuses(*TIMED_TARGETS[target])
    assert len(runs) >= 3, target
    minutes = [s["wall_s"] / 60 for s in runs]
    row = next(line for line in DOCS[REPO / "docs" / "troubleshooting.md"].splitlines()
               if line.startswith(f"| `{target}` |"))
    quoted = f"{round(min(minutes))}-{round(max(minutes))} minutes a run (median {round(statistics.median(minutes))}"
    assert quoted in row, (target, quoted)
    if target == "make study-stage4":
        steps = [s["global_step"] for s in runs]
        assert f"stopped at {min(steps):,}-{max(steps):,} steps" in row
