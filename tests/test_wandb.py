"""Weights & Biases beside the CSVs (train.wandb=true), offline: the run's .wandb files (read back record by record)
hold every CSV row and the resolved config, under the project and group of its study and configuration; a SIGKILL
and resume continue the same W&B run, and no step is logged twice."""

from __future__ import annotations

import json

import pandas as pd
import pytest
import yaml
from helpers import TINY, compose_cfg, kill_when, run_cli

from td3lab import schema, train
from td3lab.config import ConfigError, validate

pytest.importorskip("wandb")
from td3lab.wandb_mirror import _records_of, history, mode  # noqa: E402

ARGS = ["env=pendulum", *TINY, "train.total_steps=2000", "train.wandb=true"]


@pytest.fixture(autouse=True)
def not_logged_in(monkeypatch, tmp_path):
    """No W&B login on the test machine: no API key, no netrc, no WANDB_MODE; so every run here is offline."""
    for var in ("WANDB_API_KEY", "WANDB_MODE", "WANDB_DIR", "NETRC", "WANDB_SERVICE"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.setenv("WANDB_SILENT", "true")


def _rows(hist: list[dict], tag: str) -> list[tuple[int, float]]:
    return [(row["_step"], row[tag]) for row in hist if tag in row]


def run_config(run_dir, run_id: str) -> dict:
    """The config the run's first W&B file records."""
    rec = next(_records_of(run_dir, run_id, "run"), None)
    return {i.key: json.loads(i.value_json) for i in rec.run.config.update} if rec is not None else {}


def test_offline_unless_logged_in(monkeypatch, tmp_path):
    assert mode() == "offline"
    (tmp_path / "home").mkdir()
    (tmp_path / "home" / ".netrc").write_text("machine api.wandb.ai\n  login user\n  password abc\n")
    assert mode() == "online"
    monkeypatch.setenv("WANDB_MODE", "disabled")
    assert mode() == "disabled"


def test_the_wandb_run_holds_every_csv_row_and_the_config(tmp_cwd):
    """Each run in a process of its own, as td3lab-train runs it (W&B shares one service within a process)."""
    run_dir = tmp_cwd / "run"
    result = run_cli([*ARGS, "study=wb_test", "ablation=small_tau", f"hydra.run.dir={run_dir}"], cwd=tmp_cwd)
    assert result.returncode == 0, result.stderr
    meta = json.loads((run_dir / schema.WANDB_RUN).read_text())
    assert meta["project"] == "td3lab-wb_test" and meta["group"] == "small_tau"
    files = list((run_dir / "wandb").glob(f"offline-run-*-{meta['id']}/run-{meta['id']}.wandb"))
    assert len(files) == 1
    hist = history(run_dir)
    ep = pd.read_csv(run_dir / schema.EPISODES)
    ev = pd.read_csv(run_dir / schema.EVALS)
    lo = pd.read_csv(run_dir / schema.LOSSES)
    assert _rows(hist, "train/return") == list(zip(ep["global_step"], ep["return"], strict=True))
    assert _rows(hist, "eval/mean") == list(zip(ev["global_step"], ev["eval_mean"], strict=True))
    bias = _rows(hist, "eval/bias")
    assert [s for s, _ in bias] == ev["global_step"].tolist()
    assert [v for _, v in bias] == pytest.approx((ev["q_estimate"] - ev["mc_return"] - ev["mc_return_tail"]).tolist())
    assert _rows(hist, "losses/critic_loss") == list(zip(lo["global_step"], lo["critic_loss"], strict=True))
    config = run_config(run_dir, meta["id"])
    want = yaml.safe_load((run_dir / schema.CONFIG).read_text())
    assert config["agent"] == want["agent"] and config["agent"]["tau"] == 0.0005
    assert {k: config[k] for k in want} == want  # the resolved config, every key


def test_wandb_needs_its_extra_or_says_so(monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "wandb" else real(name, *a))
    with pytest.raises(ConfigError, match=r"train.wandb.*td3lab\[wandb\]"):
        validate(compose_cfg(ARGS))


def test_off_by_default(tmp_path):
    train.run(compose_cfg([a for a in ARGS if a != "train.wandb=true"] + ["train.total_steps=400"]), tmp_path)
    assert not (tmp_path / "wandb").exists() and not (tmp_path / schema.WANDB_RUN).exists()


def test_extending_a_run_that_logged_rows_logs_each_step_once_with_the_csvs_values(tmp_cwd):
    """A completed run (its W&B records all written: the process ended cleanly) extended with its kept buffer from
    1,200 to 1,800 steps: the second launch continues the same W&B run past the rows the first one logged, so the
    "log nothing twice" filter has earlier rows to skip, and every step appears once, with the final CSVs' values."""
    run_dir = tmp_cwd / "run"
    base = [*ARGS, "train.keep_buffer=true", "train.eval_every=600", f"hydra.run.dir={run_dir}"]
    assert run_cli([*base, "train.total_steps=1200"], cwd=tmp_cwd).returncode == 0
    before = history(run_dir)
    assert _rows(before, "train/return") and max(row["_step"] for row in before) == 1200  # rows to filter
    first = json.loads((run_dir / schema.WANDB_RUN).read_text())["id"]
    result = run_cli([*base, "train.total_steps=1800"], cwd=tmp_cwd)
    assert result.returncode == 0, result.stderr
    assert json.loads((run_dir / schema.WANDB_RUN).read_text())["id"] == first
    hist = history(run_dir)
    steps = [row["_step"] for row in hist]
    assert steps == sorted(set(steps)) and max(steps) == 1800  # every step once, across both launches
    ep, ev = pd.read_csv(run_dir / schema.EPISODES), pd.read_csv(run_dir / schema.EVALS)
    assert _rows(hist, "train/return") == list(zip(ep["global_step"], ep["return"], strict=True))
    assert _rows(hist, "eval/mean") == list(zip(ev["global_step"], ev["eval_mean"], strict=True))


def test_sigkill_and_resume_continue_the_same_wandb_run_and_log_nothing_twice(tmp_cwd):
    """What this can show: a SIGKILLed launch's W&B run is continued, not duplicated, and the final history has each
    step once and the CSVs' values. What it cannot: W&B writes its records behind, so the killed launch may leave
    no history rows at all, and then the resume's filter has nothing to skip (the extension test above exercises
    it)."""
    run_dir = tmp_cwd / "run"
    args = [*ARGS, "train.total_steps=3000", "train.checkpoint_every=600", f"hydra.run.dir={run_dir}"]
    kill_when([*args, "train.progress_every_s=0.1"], tmp_cwd, lambda: (run_dir / "checkpoints" / "latest.pt").exists()
              and len(pd.read_csv(run_dir / schema.EPISODES)) >= 6, timeout=180)
    first = json.loads((run_dir / schema.WANDB_RUN).read_text())["id"]
    before = history(run_dir)
    result = run_cli(args, cwd=tmp_cwd)
    assert result.returncode == 0, result.stderr
    assert "resumed from" in result.stderr
    assert json.loads((run_dir / schema.WANDB_RUN).read_text())["id"] == first  # the same W&B run
    assert len(list((run_dir / "wandb").glob(f"offline-run-*-{first}"))) == 2  # one a launch
    hist = history(run_dir)
    steps = [row["_step"] for row in hist]
    assert steps == sorted(set(steps))  # across both launches, every step once
    assert len(hist) > len(before)  # a killed launch may leave few of its records (W&B writes them behind)
    ep = pd.read_csv(run_dir / schema.EPISODES)  # the final CSVs, the resumed launch's rows included
    assert _rows(hist, "train/return") == list(zip(ep["global_step"], ep["return"], strict=True))
