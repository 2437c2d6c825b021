"""TensorBoard beside the CSVs: the event files hold every CSV row (read back with tensorboard's own reader), and
a SIGKILL + resume leaves one point a step, like an uninterrupted run."""

from __future__ import annotations

import pandas as pd
import pytest
from helpers import TINY, compose_cfg, kill_when, run_cli

from td3lab import train
from td3lab.config import ConfigError, validate

pytest.importorskip("tensorboard")
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator  # noqa: E402

ARGS = ["env=pendulum", *TINY, "train.total_steps=2000", "train.tensorboard=true"]


def _scalars(run_dir) -> dict[str, list[tuple[int, float]]]:
    acc = EventAccumulator(str(run_dir), size_guidance={"scalars": 0})
    acc.Reload()
    return {tag: [(e.step, e.value) for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]}


def _matches(points: list[tuple[int, float]], steps, values) -> bool:
    return [s for s, _ in points] == list(steps) and all(
        v == pytest.approx(x, rel=1e-6, abs=1e-6) for (_, v), x in zip(points, values, strict=True))


def test_event_files_hold_every_csv_row(tmp_path):
    train.run(compose_cfg(ARGS), tmp_path)
    assert list(tmp_path.glob("events.out.tfevents.*"))
    sc = _scalars(tmp_path)
    ep = pd.read_csv(tmp_path / "episodes.csv")
    ev = pd.read_csv(tmp_path / "evals.csv")
    lo = pd.read_csv(tmp_path / "losses.csv")
    assert _matches(sc["train/return"], ep["global_step"], ep["return"])
    assert _matches(sc["train/length"], ep["global_step"], ep["length"])
    for tag, col in (("eval/mean", "eval_mean"), ("eval/min", "eval_min"), ("eval/max", "eval_max"),
                     ("eval/q_estimate", "q_estimate"), ("eval/mc_return", "mc_return"),
                     ("eval/at_bounds", "eval_at_bounds")):
        assert _matches(sc[tag], ev["global_step"], ev[col]), tag
    assert _matches(sc["eval/bias"], ev["global_step"], ev["q_estimate"] - ev["mc_return"] - ev["mc_return_tail"])
    assert _matches(sc["losses/critic_loss"], lo["global_step"], lo["critic_loss"])
    actor = lo.dropna(subset=["actor_loss"])
    assert _matches(sc["losses/actor_loss"], actor["global_step"], actor["actor_loss"])
    assert [s for s, _ in sc["time/steps_per_s"]] == ep["global_step"].tolist()


def test_tensorboard_needs_its_extra_or_says_so(tmp_cwd, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "tensorboard" else real(name, *a))
    with pytest.raises(ConfigError, match=r"td3lab\[tensorboard\]"):
        validate(compose_cfg(ARGS))


def test_sigkill_and_resume_leave_one_point_a_step(tmp_cwd):
    run_dir = tmp_cwd / "run"
    args = [*ARGS, "train.total_steps=3000", "train.checkpoint_every=600", f"hydra.run.dir={run_dir}"]
    reference = tmp_cwd / "ref"
    assert run_cli([*args[:-1], f"hydra.run.dir={reference}"], cwd=tmp_cwd).returncode == 0
    kill_when([*args, "train.progress_every_s=0.1"], tmp_cwd, lambda: (run_dir / "checkpoints" / "latest.pt").exists()
              and len(pd.read_csv(run_dir / "episodes.csv")) >= 5, timeout=120)
    result = run_cli(args, cwd=tmp_cwd)
    assert result.returncode == 0, result.stderr
    assert "resumed from" in result.stderr
    got, want = _scalars(run_dir), _scalars(reference)
    assert set(got) == set(want)
    for tag in want:
        steps = [s for s, _ in got[tag]]
        assert steps == sorted(set(steps)), tag  # one point a step
        if tag != "time/steps_per_s":  # wall-clock speed differs between two runs
            assert steps == [s for s, _ in want[tag]], tag
            assert [v for _, v in got[tag]] == pytest.approx([v for _, v in want[tag]]), tag


def test_a_fresh_start_drops_events_of_a_launch_that_never_checkpointed(tmp_path):
    (tmp_path / "events.out.tfevents.1.old").write_bytes(b"stale")
    train.run(compose_cfg([*ARGS, "train.total_steps=400"]), tmp_path)
    assert not (tmp_path / "events.out.tfevents.1.old").exists()
    assert [s for s, _ in _scalars(tmp_path)["train/return"]] == [200, 400]
