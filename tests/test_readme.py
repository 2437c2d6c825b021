"""The README is a contract: every command in its shell code blocks is read from the README itself and composes,
parses or dry-runs here, so a renamed key, option or make target fails CI.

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

from td3lab.cli import build_parser
from td3lab.config import validate

README = (REPO / "README.md").read_text()
# Lines of the shell code blocks that are not td3lab's to check, and why.
NOT_RUN = {
    "tensorboard": "TensorBoard's own command (the tensorboard extra); td3lab writes the event files it reads",
    "mkdir": "shell setup of the next command (a config folder of the user's): run by the test that uses it",
}


COMMAND_WORDS = ("td3lab-train", "td3lab", "make", *NOT_RUN)


def readme_commands() -> list[str]:
    """Every command line of the README's plain code blocks (its output blocks, tables of text, are left out),
    comments stripped."""
    out = []
    for lang, block in re.findall(r"```([a-z]*)\n(.*?)```", README, re.S):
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
    from td3lab.cli import SWEEPS_DIR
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


def test_the_readme_names_no_file_outside_the_repository():
    for link in re.findall(r"\]\(([^)#]+)\)", README):
        if not link.startswith("http"):
            assert (REPO / link).exists(), link
    assert "STUDY.md" not in README and "../shared" not in README


def _results_prose() -> str:
    """README Results less what the reports write: its text outside the generated blocks, code spans and link
    targets removed; the names "Stage N" and env ids (BipedalWalker-v3) are names, not numbers."""
    text = (REPO / "README.md").read_text(encoding="utf-8")
    section = text.split("\n## Results", 1)[1].split("\n## ", 1)[0]
    section = re.sub(r"<!-- results:(\w+):start.*?<!-- results:\1:end -->", "", section, flags=re.S)
    section = re.sub(r"`[^`]*`", "", section)
    section = re.sub(r"\]\([^)]*\)", "]", section)
    return re.sub(r"\bStage \d\b", "Stage", section)


def test_the_results_hold_no_hand_written_number():
    prose = _results_prose()
    numbers = re.findall(r"(?<![\w.-])\d[\d,.]*", prose)
    assert numbers == [], f"README Results has hand-written numbers {numbers}: let td3lab report --readme write them"
    assert "zero" in prose and "Stage" in prose  # the prose is there: it is read, not skipped


def test_the_results_check_catches_a_hand_written_number():
    planted = "the baseline walked in 2 of 3 seeds"
    assert re.findall(r"(?<![\w.-])\d[\d,.]*", planted) == ["2", "3"]
