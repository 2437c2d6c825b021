"""The training loop and its run directory: determinism, resume, failure, the files' contents."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pandas as pd
import pytest
import torch
from helpers import TINY, agent_tensors, compose_cfg, kill_when, logs_of, make_trainer, read_rows

from td3lab import train
from td3lab.config import ConfigError
from td3lab.rundir import RunDir
from td3lab.schema import EPISODE_COLUMNS, EVAL_COLUMNS, LOSS_COLUMNS
from td3lab.td3_fast import FastTD3

PENDULUM = ["env=pendulum", *TINY, "train.total_steps=2000", "train.checkpoint_every=400"]


def test_run_dir_files_and_their_contents(tmp_path):
    cfg = compose_cfg(PENDULUM)
    status, already = train.run(cfg, tmp_path)
    assert not already and status["state"] == "completed"

    episodes = pd.read_csv(tmp_path / "episodes.csv")
    assert tuple(episodes.columns) == EPISODE_COLUMNS
    assert episodes["episode"].tolist() == list(range(1, 11))  # Pendulum: 200 steps an episode
    assert episodes["global_step"].tolist() == list(range(200, 2001, 200))
    assert (episodes["length"] == 200).all() and (episodes["terminated"] == 0).all()

    evals = pd.read_csv(tmp_path / "evals.csv")
    assert tuple(evals.columns) == EVAL_COLUMNS
    assert evals["global_step"].tolist() == [500, 1000, 1500, 2000]
    assert (evals["eval_min"] <= evals["eval_mean"]).all() and (evals["eval_mean"] <= evals["eval_max"]).all()
    assert evals[["q_estimate", "mc_return"]].notna().all().all()

    losses = pd.read_csv(tmp_path / "losses.csv")
    assert tuple(losses.columns) == LOSS_COLUMNS
    # Updates start after the 200 warm-up steps: one per env step, a row every 100.
    assert losses["updates"].tolist() == list(range(100, 1801, 100))
    assert (losses["global_step"] - losses["updates"] == 200).all()

    saved = json.loads((tmp_path / "status.json").read_text())
    assert saved["state"] == "completed" and saved["global_step"] == 2000 and saved["episodes"] == 10
    assert saved["best_eval"] == pytest.approx(evals["eval_mean"].max())
    assert saved["last_eval"] == pytest.approx(evals["eval_mean"].iloc[-1])
    assert "agent:" in (tmp_path / "config.yaml").read_text()

    # The completed run's latest checkpoint keeps the networks and drops the replay buffer.
    final = torch.load(tmp_path / "checkpoints" / "latest.pt", weights_only=False)
    assert final["buffer"] is None and "actor" in final["agent"]


def test_mc_return_and_q_estimate_are_what_they_claim(tmp_path):
    """mc_return is the discounted return of the evaluation episodes, recomputed here by hand."""
    cfg = compose_cfg([*PENDULUM, "train.total_steps=600", "train.eval_every=600", "train.eval_episodes=1"])
    train.run(cfg, tmp_path)
    row = pd.read_csv(tmp_path / "evals.csv").iloc[-1]
    # Replay the evaluation episode with the saved final actor.
    from td3lab.envs import eval_reset_seed, make_env
    from td3lab.td3 import TD3

    env = make_env("Pendulum-v1")
    agent = TD3(3, 1, env.action_space.low, env.action_space.high, cfg.agent)
    agent.load_state_dict(torch.load(tmp_path / "checkpoints" / "latest.pt", weights_only=False)["agent"])
    obs, _ = env.reset(seed=eval_reset_seed(cfg.seed, 0))
    q0 = agent.q_value(obs, agent.act(obs))
    rewards, done = [], False
    while not done:
        obs, r, term, trunc, _ = env.step(agent.act(obs))
        rewards.append(r)
        done = term or trunc
    assert row["eval_mean"] == pytest.approx(sum(rewards))
    assert row["mc_return"] == pytest.approx(sum(0.99 ** k * r for k, r in enumerate(rewards)))
    assert row["q_estimate"] == pytest.approx(q0, rel=1e-5)


def test_same_seed_same_csvs_other_seed_differs(tmp_path):
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    train.run(compose_cfg(PENDULUM), a)
    train.run(compose_cfg(PENDULUM), b)
    train.run(compose_cfg([*PENDULUM, "seed=1"]), c)
    assert logs_of(a) == logs_of(b)
    assert logs_of(a)["episodes"] != logs_of(c)["episodes"]


def test_truncation_bootstraps_termination_does_not(tmp_path):
    """BipedalWalker falls (terminated, reward -100); Pendulum only ever truncates."""
    cfg = compose_cfg(["ablation=baseline", *TINY, "agent.start_steps=1000", "train.total_steps=1500",
                       "train.eval_every=1500", "train.eval_episodes=1"])
    trainer = make_trainer(cfg, tmp_path)
    trainer.train()
    trainer.rd.close()
    episodes = pd.read_csv(tmp_path / "episodes.csv")
    buf = trainer.buffer
    not_done = buf.column(4)[:, 0].numpy()
    ends = episodes["global_step"].to_numpy() - 1  # buffer row of each episode's last step
    assert episodes["terminated"].sum() >= 1
    assert np.array_equal(np.flatnonzero(not_done == 0), ends[episodes["terminated"].to_numpy() == 1])
    assert np.all(buf.column(2)[:, 0].numpy()[not_done == 0] == -100.0)

    pend = compose_cfg(PENDULUM)
    t2 = make_trainer(pend, tmp_path / "p")
    t2.train()
    t2.rd.close()
    assert pd.read_csv(tmp_path / "p" / "episodes.csv")["length"].eq(200).all()
    assert (t2.buffer.column(4) == 1).all()


def test_non_finite_loss_fails_the_run_with_a_message(tmp_cwd):
    run_dir = tmp_cwd / "nan"
    from helpers import run_cli

    result = run_cli(["env=pendulum", *TINY, "train.total_steps=2000", "agent.critic_lr=1e30",
                      f"hydra.run.dir={run_dir}"], cwd=tmp_cwd)
    assert result.returncode == 1
    status = json.loads((run_dir / "status.json").read_text())
    assert status["state"] == "failed"
    assert "critic_loss became nan at global_step" in status["error"]
    assert "critic_loss became nan at global_step" in result.stderr
    assert "Traceback" not in result.stderr


def _final_tensors(run_dir) -> dict[str, torch.Tensor]:
    return agent_tensors(torch.load(run_dir / "checkpoints" / "latest.pt", weights_only=False)["agent"])


def _status_less_times(run_dir) -> dict:
    status = json.loads((run_dir / "status.json").read_text())
    return {k: v for k, v in status.items() if k not in ("wall_s", "steps_per_s", "started_at", "updated_at")}


def test_resume_after_crash_in_process_equals_uninterrupted_bipedal_walker(tmp_path, monkeypatch, capfd):
    """A crash mid-run on the real env, then the same call again: identical to a run never interrupted,
    down to status.json and every tensor of the final agent (Adam's state included)."""
    overrides = [*TINY, "train.total_steps=2500", "train.checkpoint_every=500", "train.eval_every=700",
                 "train.eval_episodes=1"]
    reference = tmp_path / "ref"
    train.run(compose_cfg(overrides), reference)

    crashed = tmp_path / "crashed"
    real_update = FastTD3.update

    def update_then_crash(self, batch, policy_due):
        if self.updates == 1800:
            raise RuntimeError("simulated crash")
        return real_update(self, batch, policy_due)

    monkeypatch.setattr(FastTD3, "update", update_then_crash)
    with pytest.raises(RuntimeError, match="simulated crash"):
        train.run(compose_cfg(overrides), crashed)
    assert json.loads((crashed / "status.json").read_text())["state"] == "failed"
    step = torch.load(crashed / "checkpoints" / "latest.pt", weights_only=False)["loop"]["global_step"]
    assert 500 <= step < 2000  # a checkpoint was taken before the crash at step 2000: the rerun resumes
    monkeypatch.setattr(FastTD3, "update", real_update)
    capfd.readouterr()

    status, _ = train.run(compose_cfg(overrides), crashed)
    assert f"resumed from {crashed / 'checkpoints' / 'latest.pt'} at step {step}," in capfd.readouterr().err
    assert status["state"] == "completed"
    assert logs_of(crashed) == logs_of(reference)
    assert _status_less_times(crashed) == _status_less_times(reference)
    ref_t, got_t = _final_tensors(reference), _final_tensors(crashed)
    assert ref_t.keys() == got_t.keys() and len(ref_t) > 20
    for k in ref_t:
        assert torch.equal(got_t[k], ref_t[k]), k


def test_sigkill_then_same_command_resumes_identically(tmp_cwd):
    args = ["env=pendulum", *TINY, "train.total_steps=3000", "train.checkpoint_every=600"]
    reference, killed = tmp_cwd / "ref", tmp_cwd / "killed"
    from helpers import run_cli

    assert run_cli([*args, f"hydra.run.dir={reference}"], cwd=tmp_cwd).returncode == 0

    def past_second_checkpoint() -> bool:
        status = RunDir(killed).read_status()
        return status is not None and status["global_step"] >= 1400

    kill_when([*args, f"hydra.run.dir={killed}"], tmp_cwd, past_second_checkpoint, timeout=120)
    checkpoint_step = torch.load(killed / "checkpoints" / "latest.pt", weights_only=False)["loop"]["global_step"]
    assert 1200 <= checkpoint_step < 3000
    # A torn last line, as a kill in the middle of a write leaves it.
    with open(killed / "episodes.csv", "a") as f:
        f.write("99,123")

    result = run_cli([*args, f"hydra.run.dir={killed}"], cwd=tmp_cwd)
    assert result.returncode == 0, result.stderr
    assert f"resumed from {killed / 'checkpoints' / 'latest.pt'} at step {checkpoint_step}" in result.stderr
    assert logs_of(killed) == logs_of(reference)
    assert read_rows(killed / "episodes.csv")[-1]["global_step"] == "3000"


def test_completed_run_extends_to_a_larger_budget_exactly(tmp_path):
    """keep_buffer=true, then the same run with a larger total_steps: the CSVs equal a run that had it from the start.

    Pendulum's 200-step episodes end exactly at the first budget, so nothing is cut mid-episode.
    """
    short = compose_cfg([*PENDULUM, "train.total_steps=1000", "train.keep_buffer=true"])
    status, _ = train.run(short, tmp_path / "extended")
    assert status["state"] == "completed" and status["global_step"] == 1000
    assert torch.load(tmp_path / "extended" / "checkpoints" / "latest.pt", weights_only=False)["buffer"] is not None
    long = compose_cfg([*PENDULUM, "train.total_steps=2000", "train.keep_buffer=true"])
    status, already = train.run(long, tmp_path / "extended")
    assert not already and status["state"] == "completed" and status["global_step"] == 2000
    assert "total_steps: 2000" in (tmp_path / "extended" / "config.yaml").read_text()
    train.run(compose_cfg([*PENDULUM, "train.total_steps=2000"]), tmp_path / "straight")
    assert logs_of(tmp_path / "extended") == logs_of(tmp_path / "straight")
    launches = json.loads((tmp_path / "extended" / "provenance.json").read_text())["launches"]
    assert [launch["from_step"] for launch in launches] == [0, 1000]


def test_an_extension_keeps_the_evaluation_at_the_first_budgets_end(tmp_path):
    """As the README says: 1,000 steps extended to 2,000 with eval_every=300 keeps the row at 1,000 that a run with
    2,000 from the start lacks; every other row of every CSV is that run's."""
    extended, straight = tmp_path / "extended", tmp_path / "straight"
    for steps in (1000, 2000):
        train.run(compose_cfg([*PENDULUM, f"train.total_steps={steps}", "train.keep_buffer=true",
                               "train.eval_every=300"]), extended)
    train.run(compose_cfg([*PENDULUM, "train.total_steps=2000", "train.eval_every=300"]), straight)
    ext, ref = logs_of(extended), logs_of(straight)
    assert [r["global_step"] for r in ext["evals"]] == ["300", "600", "900", "1000", "1200", "1500", "1800", "2000"]
    assert [r for r in ext["evals"] if r["global_step"] != "1000"] == ref["evals"]
    assert ext["episodes"] == ref["episodes"] and ext["losses"] == ref["losses"]


def test_completed_run_without_its_buffer_cannot_be_extended(tmp_path):
    train.run(compose_cfg([*PENDULUM, "train.total_steps=600"]), tmp_path)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()}
    with pytest.raises(ConfigError, match="train.keep_buffer=true"):
        train.run(compose_cfg([*PENDULUM, "train.total_steps=1200"]), tmp_path)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()} == before
    with pytest.raises(ConfigError, match="train.total_steps"):  # a smaller budget is another run
        train.run(compose_cfg([*PENDULUM, "train.total_steps=400"]), tmp_path)


def test_provenance_names_the_commit_libraries_and_machine(tmp_path):
    from helpers import REPO

    train.run(compose_cfg([*PENDULUM, "train.total_steps=400"]), tmp_path)
    (launch,) = json.loads((tmp_path / "provenance.json").read_text())["launches"]
    head = subprocess.run(["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True, text=True).stdout
    if head.strip():
        assert launch["commit"] == head.strip() and isinstance(launch["dirty"], bool)
    assert launch["torch"] == torch.__version__.split("+")[0] or launch["torch"] == torch.__version__
    assert launch["gymnasium"] and launch["cpu"] and launch["from_step"] == 0


def _launch_span_s(launch: dict) -> float:
    from datetime import datetime

    return (datetime.fromisoformat(launch["ended_at"]) - datetime.fromisoformat(launch["launched_at"])).total_seconds()


@pytest.mark.parametrize("threads, start_steps", [(1, 200), (2, 399)])
def test_a_launch_records_its_threads_and_its_cpu_seconds(tmp_path, threads, start_steps):
    """Beside the wall time (which counts a run stopped or sharing its cores), a launch's process CPU seconds: more
    than nothing, and no more than its wall time on every thread it was given, plus a second of slack. (Two threads
    with one update only: two threads' updates on cores that other runs use crawl.)"""
    before = torch.get_num_threads()
    try:
        status, _ = train.run(compose_cfg([*PENDULUM, "train.total_steps=400", f"agent.start_steps={start_steps}",
                                           f"threads={threads}"]), tmp_path)
    finally:
        torch.set_num_threads(before)
    (launch,) = json.loads((tmp_path / "provenance.json").read_text())["launches"]
    assert launch["threads"] == threads
    print(f"threads {threads}: cpu_s {launch['cpu_s']}, launch span {_launch_span_s(launch):.3f} s, "
          f"status wall_s {status['wall_s']}")
    assert 0 < launch["cpu_s"] <= min(_launch_span_s(launch), status["wall_s"]) * threads + 1.0


def test_every_launch_records_its_cpu_seconds_however_it_ends(tmp_path, monkeypatch):
    """A launch stopped by SIGTERM at an episode's end, its resume crashing (an exception the loop catches), the
    next one completing: three records, each with its threads and CPU seconds, and the analysis sums them."""
    import os
    import signal

    from td3lab.analysis.load import read_provenance
    from td3lab.envs import EpisodeEnv
    from td3lab.signals import Stopped

    cfg = compose_cfg([*PENDULUM, "train.total_steps=1400"])
    real_step, steps = EpisodeEnv.step, []

    def step_then_sigterm(self, action):
        steps.append(1)
        if len(steps) == 450:  # mid-episode: the run stops at step 600, the episode's end
            os.kill(os.getpid(), signal.SIGTERM)
        return real_step(self, action)

    monkeypatch.setattr(EpisodeEnv, "step", step_then_sigterm)
    with pytest.raises(Stopped):
        train.run(cfg, tmp_path)
    monkeypatch.setattr(EpisodeEnv, "step", real_step)
    real_update = FastTD3.update

    def crash_at_900(self, batch, policy_due):
        if self.updates == 900:
            raise RuntimeError("simulated crash")
        return real_update(self, batch, policy_due)

    monkeypatch.setattr(FastTD3, "update", crash_at_900)
    with pytest.raises(RuntimeError, match="simulated crash"):
        train.run(cfg, tmp_path)
    monkeypatch.setattr(FastTD3, "update", real_update)
    status, _ = train.run(cfg, tmp_path)
    assert status["state"] == "completed"

    launches = json.loads((tmp_path / "provenance.json").read_text())["launches"]
    assert [x["from_step"] for x in launches] == [0, 600, 800]
    assert all(x["threads"] == cfg.threads and 0 < x["cpu_s"] <= _launch_span_s(x) * cfg.threads + 1.0
               for x in launches)
    cpu = read_provenance(tmp_path)
    assert cpu["cpu_s"] == pytest.approx(sum(x["cpu_s"] for x in launches)) and cpu["cpu_gap"] == ""
