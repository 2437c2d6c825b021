"""The tests' shared helpers (tests/conftest.py keeps only pytest's hooks and fixtures): compose configs in-process,
drive the loop, run the CLI in a subprocess and kill it at a chosen moment, compare run dirs."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path

from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from td3lab.config import Config, register_configs
from td3lab.paths import CONF_DIR

REPO = Path(__file__).resolve().parents[1]
ABLATIONS = sorted(p.stem for p in (CONF_DIR / "ablation").glob("*.yaml"))
TRAIN = str(Path(sys.executable).with_name("td3lab-train"))
# The quick tier (make test-quick, pytest -m quick): the math, the loop in-process, the configs and the README's
# commands, for working on the code; every other module (subprocess launches, SIGKILLs, sweeps, the learning check,
# the packaging) runs in the whole suite (make test, CI). Every test module is in one list or the other.
QUICK_MODULES = {"test_td3", "test_td3_fast", "test_td3_reference", "test_buffer", "test_protocol", "test_loop",
                 "test_progress", "test_extending", "test_budget", "test_readme", "test_envs",
                 "test_rundir", "test_ablations", "test_claims", "test_schedule",
                 "test_evaluation", "test_losses", "test_mutation"}
FULL_ONLY_MODULES = {"test_analysis", "test_load", "test_stats", "test_curves", "test_figures", "test_report",
                     "test_paper", "test_bench", "test_config", "test_learning",
                     "test_packaging",
                     "test_reliability", "test_results", "test_sweep", "test_tensorboard", "test_train", "test_tune",
                     "test_tiers", "test_loops", "test_mujoco", "test_wandb", "test_horizon", "test_saturation",
                     "test_cluster"}


# Small networks and budgets: the tests check behaviour, not learning (test_learning.py does that).
TINY = ["agent.hidden_sizes=[32,32]", "agent.start_steps=200", "agent.batch_size=32",
        "train.eval_every=500", "train.eval_episodes=2", "train.log_losses_every=100"]


def compose_cfg(overrides: list[str]) -> Config:
    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=overrides)
    return OmegaConf.to_object(cfg)


def make_trainer(cfg: Config, run_dir: Path):
    """A Trainer in a new run dir, built as train.run builds it (``trainer_for``: torch threads, denormals flushed),
    for tests that drive the loop or look inside it."""
    import torch

    from td3lab.envs import EpisodeEnv
    from td3lab.preflight import config_yaml
    from td3lab.rundir import RunDir
    from td3lab.train import trainer_for

    rd = RunDir(run_dir)
    rd.create(config_yaml(cfg), {})
    return trainer_for(cfg, rd, EpisodeEnv(cfg.env.id), EpisodeEnv(cfg.env.id), torch.device("cpu"))


def spy_updates(trainer) -> list[tuple[int, int, bool]]:
    """Every update the run makes: (global_step when it ran, its index among the updates run at that step, whether
    it moved the actor); each checked to move the actor exactly when the schedule said the policy was due."""
    calls: list[tuple[int, int, bool]] = []
    real = trainer.agent.update

    def update(batch, policy_due):
        out = real(batch, policy_due)
        assert ("actor_loss" in out) == policy_due
        index = sum(1 for s, _, _ in calls if s == trainer.loop.global_step)
        calls.append((trainer.loop.global_step, index, "actor_loss" in out))
        return out

    trainer.agent.update = update
    return calls


def update_per_step(agent, batch):
    """One TD3 update as the per-step schedule runs it: the policy moves on every policy_delay-th update of the run,
    for tests of an agent's update; the Trainer's own call is tested in test_loop (the per-step delay test)."""
    from td3lab.schedule import PerStep

    return agent.update(batch, PerStep(0, agent.cfg.policy_delay).policy_due(agent.updates + 1, 0))


def run_cli(args: list[str], cwd: Path, timeout: float = 300, **kwargs) -> subprocess.CompletedProcess:
    env = {**os.environ, "HYDRA_FULL_ERROR": ""}
    env.pop("HYDRA_FULL_ERROR")
    return subprocess.run([TRAIN, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env,
                          **kwargs)


def wait_until(predicate, proc: subprocess.Popen, timeout: float = 240.0, poll_s: float = 0.02) -> None:
    """Poll ``predicate`` until it holds; fail if ``proc`` ends first or ``timeout`` seconds pass."""
    deadline = time.monotonic() + timeout
    while not predicate():
        assert proc.poll() is None, "the process ended before the test could act"
        assert time.monotonic() < deadline, f"timed out after {timeout:.0f} s"
        time.sleep(poll_s)


@contextmanager
def own_group(args: list[str], cwd: Path, out=subprocess.DEVNULL, err=subprocess.DEVNULL) -> Iterator[subprocess.Popen]:
    """td3lab-train ``args`` in a process group of its own, its output into ``out`` and ``err``; on exit, whatever
    happened, the whole group (a sweep's workers too) is SIGKILLed and reaped: nothing of it outlives the test."""
    proc = subprocess.Popen([TRAIN, *args], cwd=cwd, stdout=out, stderr=err, start_new_session=True)
    try:
        yield proc
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait()


def kill_when(args: list[str], cwd: Path, predicate, timeout: float = 240.0) -> None:
    """td3lab-train ``args`` in a process group of its own, SIGKILLed (the whole group: a sweep's workers too) as
    soon as ``predicate`` holds: a crash at the moment a test chooses."""
    with own_group(args, cwd) as proc:
        wait_until(predicate, proc, timeout)


def read_rows(path: Path, drop: tuple[str, ...] = ("wall_s",)) -> list[dict[str, str]]:
    """A CSV's rows without the wall-clock columns (the only ones allowed to differ between equal runs)."""
    with open(path, newline="") as f:
        return [{k: v for k, v in row.items() if k not in drop} for row in csv.DictReader(f)]


def logs_of(run_dir: Path) -> dict[str, list[dict[str, str]]]:
    return {name: read_rows(run_dir / f"{name}.csv") for name in ("episodes", "evals", "losses")}


def agent_tensors(agent_state: dict) -> dict:
    """Every tensor of a TD3 state dict: the networks, the targets and both optimizers' state."""
    out = {}
    for key, sd in agent_state.items():
        if key.endswith("_opt"):
            for i, st in sd["state"].items():
                out.update({f"{key}.{i}.{k}": v for k, v in st.items()})
        elif isinstance(sd, dict):
            out.update({f"{key}.{k}": v for k, v in sd.items()})
    return out


# -- run dirs written by hand (the analysis and td3lab ship read files only) ----------------------------------

EV_HEAD = ("global_step,episode,eval_mean,eval_std,eval_min,eval_max,eval_length_mean,q_estimate,mc_return,wall_s,"
           "mc_return_tail\n")
EP_HEAD = "episode,global_step,return,length,terminated,wall_s\n"



def td3lab(*argv, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """``td3lab ARGV`` in this process (td3lab.tools.main, the console script's own entry point): its exit code and
    printed text as subprocess.run gives them. mutmut sees the code it runs (a subprocess it does not), and no
    interpreter starts. ``cwd``: the folder it runs from, restored after."""
    import contextlib
    import io

    from td3lab.tools import main

    out, err, here = io.StringIO(), io.StringIO(), os.getcwd()
    try:
        if cwd is not None:
            os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                main([str(a) for a in argv])
                code = 0
            except SystemExit as done:  # argparse's errors and the commands' exit codes
                code = done.code if isinstance(done.code, int) else 0 if done.code is None else 1
                if isinstance(done.code, str):
                    err.write(done.code + "\n")
    finally:
        os.chdir(here)
    return subprocess.CompletedProcess(["td3lab", *map(str, argv)], code, out.getvalue(), err.getvalue())

def fake_run(root: Path, name: str, seed: int, *, evals: list[tuple[int, float]], env: str = "Pendulum-v1",
             state: str = "completed", total: int = 1200, tau: float = 0.005, episodes: int = 6,
             error: str | None = None, sub: str = "", window: int = 2) -> Path:
    d = root / name / sub / f"seed_{seed}" if sub else root / name / f"seed_{seed}"
    d.mkdir(parents=True)
    (d / "config.yaml").write_text(
        f"name: {name}\ndescription: x\nstudy: s\nseed: {seed}\nthreads: 1\nagent:\n  tau: {tau}\n  gamma: 0.99\n"
        f"env:\n  id: {env}\n  solve_threshold: 50.0\n  solve_window: {window}\n"
        f"train:\n  total_steps: {total}\n  checkpoint_every: {100 + seed}\n")
    step = max(total // max(episodes, 1), 1)
    (d / "episodes.csv").write_text(EP_HEAD + "".join(f"{i},{i * step},{-100.0 + i},{step},0,{i}.0\n"
                                                      for i in range(1, episodes + 1)))
    (d / "evals.csv").write_text(EV_HEAD + "".join(f"{s},1,{m},0,{m},{m},200,{m + 5.0},{m},1.0,1.0\n"
                                                   for s, m in evals))
    reached = evals[-1][0] if evals else 0
    (d / "status.json").write_text(json.dumps({"state": state, "global_step": reached, "error": error, "name": name,
                                               "total_steps": total, "last_eval": evals[-1][1] if evals else None,
                                               "updated_at": datetime.now(UTC).isoformat()}))
    return d


# A claims file made up for the small study of made_up_study, its verdicts worked out by hand where tests use it.
MADE_UP = """\
studies: [s]
env: Pendulum-v1
outcomes: {walk_return: -150}
horizon: 5
control: baseline
claims:
  - configuration: quick
    words: reaches -200 in every seed
    checks:
      - {measure: eval_reached, threshold: -200, holds: all}
  - configuration: slow
    words: never reaches -200
    checks:
      - {measure: eval_reached, threshold: -200, holds: none}
  - configuration: absent
    words: not run here
    checks:
      - {measure: dips, at_least: 1}
"""


def made_up_study(tmp_path: Path) -> tuple[Path, Path]:
    """A small study written by hand (tmp_path/s: baseline, quick, slow) and its claims file (MADE_UP); the verdicts
    are worked out in test_claims.py and test_loops.py."""
    root = tmp_path / "s"
    fake_run(root, "baseline", 0, evals=[(600, -300.0), (1200, -250.0)])
    fake_run(root, "quick", 0, evals=[(600, -210.0), (1200, -190.0)])
    fake_run(root, "quick", 1, evals=[(600, -199.0), (1200, -205.0)])
    fake_run(root, "slow", 0, evals=[(600, -400.0), (1200, -200.0)])  # -200 reaches -200: refuted
    ep = root / "quick" / "seed_0" / "episodes.csv"  # its 6th and last episode terminated at -140: a walk
    lines = ep.read_text().splitlines()
    ep.write_text("\n".join(lines[:-1] + ["6,1200,-140.0,200,1,6.0"]) + "\n")
    claims = tmp_path / "made_up.yaml"
    claims.write_text(MADE_UP)
    return root, claims


def report_of(root: Path, tmp_path: Path, figures: bool = False, **kw):
    """write_report of ``root`` into tmp_path/report; its summary.csv, summary_runs.csv, curves.csv and the folder.
    The figures only where a test looks at them (``figures=True``): drawing them is most of a report's time."""
    import pandas as pd

    from td3lab.analysis.report import write_report

    out = tmp_path / "report"
    write_report(root, out, n_boot=500, figures=figures, **kw)
    return (pd.read_csv(out / "summary.csv"), pd.read_csv(out / "summary_runs.csv"), pd.read_csv(out / "curves.csv"),
            out)


def attribution_switches() -> dict[str, str]:
    """The Makefile's ATTRIBUTION list, in its order: study suffix -> the one override that study turns on."""
    text = (REPO / "Makefile").read_text().replace("\\\n", " ")
    line = next(ln for ln in text.splitlines() if ln.startswith("ATTRIBUTION ="))
    return dict(item.split(":", 1) for item in line.split("=", 1)[1].split())
