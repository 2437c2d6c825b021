"""Tuning through Hydra: +sweep=tune runs Optuna trials as td3lab runs, continues after a kill without repeating
finished trials (the killed one resumes its run dir), and reports the best trial's own final score."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from helpers import kill_when, run_cli

from td3lab.analysis.stats import final_score_of

optuna = pytest.importorskip("optuna")

ARGS = ["+sweep=tune", "env=pendulum", "hydra.sweeper.n_trials=3", "hydra.sweeper.n_jobs=1",
        "agent.hidden_sizes=[16]", "agent.start_steps=100", "agent.batch_size=32", "train.total_steps=3000",
        "train.eval_every=500", "train.eval_episodes=1", "train.checkpoint_every=400"]


def _states(study: Path) -> dict[Path, dict]:
    return {p.parent: json.loads(p.read_text()) for p in study.rglob("status.json")}


def test_a_killed_search_continues_to_its_n_trials_and_reports_the_best(tmp_cwd):
    study = tmp_cwd / "runs" / "tune_baseline"
    def one_done_one_checkpointed() -> bool:
        states = _states(study) if study.exists() else {}
        done = [d for d, s in states.items() if s["state"] == "completed"]
        mid = [d for d, s in states.items() if s["state"] == "running" and (d / "checkpoints" / "latest.pt").exists()]
        return len(done) >= 1 and len(mid) >= 1

    kill_when(ARGS, tmp_cwd, one_done_one_checkpointed)
    before = _states(study)
    finished = {d: s for d, s in before.items() if s["state"] == "completed"}
    killed = [d for d, s in before.items() if s["state"] == "running"]

    result = run_cli(ARGS, cwd=tmp_cwd)
    assert result.returncode == 0, result.stderr
    after = _states(study)
    assert len(after) == 3 and all(s["state"] == "completed" for s in after.values())  # 3 in all, not 3 more
    for d, s in finished.items():
        assert after[d] == s  # a finished trial is not run again
    for d in killed:
        assert f"resumed from {d / 'checkpoints' / 'latest.pt'}" in result.stderr  # the killed trial resumed

    storage = optuna.load_study(study_name="baseline", storage=f"sqlite:///{study / 'optuna.db'}")
    complete = [t for t in storage.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert len(complete) == 3
    scores = {d: final_score_of(d) for d in after}
    assert storage.best_value == pytest.approx(max(scores.values()))
    best = (study / "best.yaml").read_text()
    assert "td3lab tune: best of 3 trials" in result.stdout and f"{max(scores.values()):.2f}" in result.stdout
    best_dir = max(scores, key=scores.get)
    for key, value in storage.best_params.items():  # the best trial's values name its run dir
        assert f"{key}={value:.6g}" in str(best_dir) and key in best
