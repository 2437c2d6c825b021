"""``td3lab bench``: training speed on this machine, every figure measured side by side in one run.

Every td3lab and SB3 figure comes from the state a real run is in: a replay buffer already holding
``--prefill`` transitions (300k by default, synthetic), past the warm-up, the evaluation off (it is
reported apart, from real runs, with ``--run-dir``).

1. FLOPs of one update from the configured sizes; this machine's matrix-multiply rate on the update's
   own GEMM shapes (the best of allocating and preallocated ``out=`` products); the roofline.
2. The update alone, sampling batches from the filled buffer: the fast update that trains
   (td3_fast.FastTD3) and the readable one (td3.TD3), interleaved, as a fraction of the roofline.
3. td3lab end to end: a real ``td3lab-train`` process resumed from a checkpoint of that state, its loop
   timed phase by phase by the loop itself (``train.time_phases``): the phases add up to the step.
   The same with the seed study's schedule (train.update_every=episode: the episode's updates in one block
   at its end), alternated with per-step, and their ratio.
4. Stable-Baselines3's TD3 end to end, its buffer filled alike, identical hyperparameters (the
   ``bench`` extra); td3lab / SB3 pair by pair over alternating runs, and the median.
5. Two td3lab runs at once (one thread each): aggregate steps/s over one run alone.
6. The targets (2.0x SB3, 75% of the roofline, 1.8x for two runs): met, or which phase holds the rest.
Every process uses the same number of torch threads (``--threads``, 1 by default).
"""

from __future__ import annotations

import csv
import importlib.util
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from td3lab import schema
from td3lab.buffer import ReplayBuffer
from td3lab.config import AgentConfig
from td3lab.provenance import cpu_model, source_commit
from td3lab.schedule import PerStep
from td3lab.td3 import TD3
from td3lab.td3_fast import FastTD3

TRAIN = str(Path(sys.executable).with_name("td3lab-train"))
ENV_ID = "BipedalWalker-v3"
OBS, ACT = 24, 4
TARGETS = {"ratio_vs_sb3": 2.0, "roofline_fraction": 0.75, "two_run_scaling": 1.8}


# -- 1. the roofline --------------------------------------------------------------------------------

def layers(in_dim: int, hidden: list[int], out_dim: int) -> list[tuple[int, int]]:
    sizes = [in_dim, *hidden, out_dim]
    return list(zip(sizes[:-1], sizes[1:], strict=True))


def update_flops(cfg: AgentConfig, obs_dim: int = OBS, act_dim: int = ACT) -> float:
    """Multiply-add FLOPs of one TD3 update (forward 2·B·in·out a layer; a backward pass twice that, or
    once where only the input gradient is needed). The actor step's share is divided by policy_delay."""
    b, n = cfg.batch_size, 2 if cfg.twin_critics else 1
    fa = sum(2 * b * i * o for i, o in layers(obs_dim, cfg.hidden_sizes, act_dim))
    fc = sum(2 * b * i * o for i, o in layers(obs_dim + act_dim, cfg.hidden_sizes, 1))
    target = fa + n * fc  # target actor and target critics, forward
    critic = n * fc + n * 2 * fc  # forward, backward (weight and input gradients)
    actor = fa + fc + fc + 2 * fa  # pi forward, Q1 forward, Q1 backward (input only), pi backward
    return float(target + critic + actor / cfg.policy_delay)


def matmul_gflops(cfg: AgentConfig, seconds: float, obs_dim: int = OBS, act_dim: int = ACT) -> dict[str, float]:
    """GFLOP/s of this machine on the update's own GEMMs (every layer's forward and both backward shapes),
    allocating a result each product and writing into a preallocated one (``out=``); the roofline uses the best."""
    b = cfg.batch_size
    shapes = layers(obs_dim, cfg.hidden_sizes, act_dim) + layers(obs_dim + act_dim, cfg.hidden_sizes, 1)
    flops = sum(3 * 2 * b * i * o for i, o in shapes)
    alloc, prealloc = [], []
    for i, o in shapes:
        x, w, g = torch.randn(b, i), torch.randn(i, o), torch.randn(b, o)
        y, dx, dw = torch.empty(b, o), torch.empty(b, i), torch.empty(i, o)
        alloc += [(lambda x=x, w=w: x @ w), (lambda g=g, w=w: g @ w.T), (lambda x=x, g=g: x.T @ g)]
        prealloc += [(lambda x=x, w=w, y=y: torch.mm(x, w, out=y)), (lambda g=g, w=w, dx=dx: torch.mm(g, w.T, out=dx)),
                     (lambda x=x, g=g, dw=dw: torch.mm(x.T, g, out=dw))]

    def rate(gemms) -> float:
        for f in gemms:
            f()
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds / 4:
            for f in gemms:
                f()
            n += 1
        return n * flops / (time.perf_counter() - t0) / 1e9

    rates = {"allocating": [], "out=": []}
    for _ in range(2):  # interleaved
        rates["allocating"].append(rate(alloc))
        rates["out="].append(rate(prealloc))
    return {k: max(v) for k, v in rates.items()}


# -- 2. the update alone ------------------------------------------------------------------------------

def filled_buffer(rows: int, seed: int = 0) -> ReplayBuffer:
    """A replay buffer holding ``rows`` synthetic transitions (what a run holds at that step, in size)."""
    buf = ReplayBuffer(OBS, ACT, max(rows, 1))
    g = torch.Generator().manual_seed(seed)
    data = torch.cat([torch.randn(rows, OBS, generator=g), torch.rand(rows, ACT, generator=g) * 2 - 1,
                      torch.randn(rows, 1, generator=g), torch.randn(rows, OBS, generator=g), torch.ones(rows, 1)], 1)
    buf.load_state_dict({"ptr": rows % buf.capacity, "size": rows, "data": data})
    return buf


def update_rates(cfg: AgentConfig, seconds: float, prefill: int) -> dict[str, float]:
    """Updates/s of the fast (training) and the readable update, each sampling from a filled buffer, interleaved."""
    buf = filled_buffer(prefill)
    per_step = PerStep(0, cfg.policy_delay)
    agents = {}
    for name, cls in (("fast", FastTD3), ("readable", TD3)):
        torch.manual_seed(0)
        agents[name] = cls(OBS, ACT, -np.ones(ACT), np.ones(ACT), cfg)
        for _ in range(20):
            agents[name].update(buf.sample(cfg.batch_size), per_step.policy_due(agents[name].updates + 1, 0))
    rates: dict[str, list[float]] = {name: [] for name in agents}
    for _ in range(4):
        for name, agent in agents.items():
            n, t0 = 0, time.perf_counter()
            while time.perf_counter() - t0 < seconds / 8:
                for _ in range(10):
                    agent.update(buf.sample(cfg.batch_size), per_step.policy_due(agent.updates + 1, 0))
                n += 10
            rates[name].append(n / (time.perf_counter() - t0))
    return {name: float(np.median(r)) for name, r in rates.items()}


# -- 3-5. end to end ----------------------------------------------------------------------------------

# The update schedules timed side by side: td3lab's per-step loop, and the seed study's end-of-episode blocks.
SCHEDULES = {"step": [], "episode": ["train.update_every=episode"]}


def _overrides(total: int, threads: int, schedule: str = "step") -> list[str]:
    return [f"train.total_steps={total}", f"train.eval_every={10 * total}", "train.eval_episodes=1",
            f"train.checkpoint_every={10 * total}", "train.time_phases=true", f"threads={threads}",
            *SCHEDULES[schedule]]


def make_state(run_dir: Path, prefill: int, train_steps: int, threads: int, schedule: str = "step") -> None:
    """A run dir whose checkpoint is a BipedalWalker baseline at step ``prefill`` with a filled buffer."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from td3lab.config import register_configs, validate
    from td3lab.envs import EpisodeEnv
    from td3lab.loop import Trainer
    from td3lab.paths import CONF_DIR
    from td3lab.preflight import config_yaml
    from td3lab.rundir import RunDir

    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = OmegaConf.to_object(compose(config_name="config",
                                          overrides=_overrides(prefill + train_steps, threads, schedule)))
    validate(cfg)
    rd = RunDir(run_dir)
    rd.create(config_yaml(cfg), {})
    env, eval_env = EpisodeEnv(cfg.env.id), EpisodeEnv(cfg.env.id)
    trainer = Trainer(cfg, rd, env, eval_env, torch.device("cpu"))
    trainer.buffer.load_state_dict(filled_buffer(prefill).state_dict())
    trainer.loop.global_step, trainer.loop.episode = prefill, prefill // 1600
    trainer.agent.updates = max(prefill - cfg.agent.start_steps, 0)
    trainer.loop.next_checkpoint = 10 * (prefill + train_steps)
    rd.open_logs(None)
    trainer.checkpoint()
    rd.close()
    env.close()
    eval_env.close()


def _run_all(cmds: list[list[str]]) -> list[str]:
    procs = [subprocess.Popen(c, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for c in cmds]
    outs = []
    for p in procs:
        out, err = p.communicate()
        if p.returncode != 0:
            raise RuntimeError(f"benchmark run failed: {err[-2000:]}")
        outs.append(out)
    return outs


def td3lab_end_to_end(state: Path, prefill: int, train_steps: int, copies: int, threads: int,
                      schedule: str = "step") -> list[dict]:
    """``copies`` real training processes at once, each resumed from a copy of ``state`` (made for ``schedule``);
    each one's phase times."""
    with tempfile.TemporaryDirectory(prefix="td3lab-bench-") as tmp:
        dirs = [Path(tmp) / f"run{i}" for i in range(copies)]
        for d in dirs:
            shutil.copytree(state, d)
        _run_all([[TRAIN, f"hydra.run.dir={d}", *_overrides(prefill + train_steps, threads, schedule)] for d in dirs])
        out = []
        for d in dirs:
            phases = json.loads((d / schema.PHASE_TIMES).read_text())
            phases["steps_per_s"] = phases["steps"] / phases["wall_s"]
            phases["episodes_csv_steps_per_s"] = episodes_steps_per_s(d, after_step=prefill)
            out.append(phases)
        return out


def episodes_steps_per_s(run_dir: Path, after_step: int = 0) -> float | None:
    """A run's training speed from its own episodes.csv: the median over pairs of consecutive episodes past
    ``after_step`` with no evaluation between them (so the evaluation's share is left out)."""
    with open(run_dir / schema.EPISODES) as f:
        rows = [(int(r["global_step"]), float(r["wall_s"])) for r in csv.DictReader(f)]
    evals = set()
    if (run_dir / schema.EVALS).exists():
        with open(run_dir / schema.EVALS) as f:
            evals = {int(r["global_step"]) for r in csv.DictReader(f)}
    rates = [(s1 - s0) / (t1 - t0) for (s0, t0), (s1, t1) in zip(rows, rows[1:], strict=False)
             if s0 > after_step and t1 > t0 and not any(s0 < e <= s1 for e in evals)]
    return float(np.median(rates)) if rates else None


def env_costs(envs: list[str], train_steps: int = 5000, threads: int = 1, start_steps: int = 1000) -> dict:
    """Env steps/s of a real baseline run on each env config (``env=NAME``), past its warm-up and between
    evaluations (``episodes_steps_per_s``), one run at a time; the first env is the reference, measured first and
    last, and every env's ratio is to the mean of those two."""
    order = [envs[0], *envs[1:], envs[0]]
    speeds: dict[str, list[float]] = {}
    with tempfile.TemporaryDirectory(prefix="td3lab-envs-") as tmp:
        for i, env in enumerate(order):
            d = Path(tmp) / f"{i}_{env}"
            total = start_steps + train_steps + 500  # the final evaluation off the 1,000-step episodes' ends
            _run_all([[TRAIN, f"env={env}", f"hydra.run.dir={d}", f"train.total_steps={total}",
                       f"train.eval_every={10 * total}", "train.eval_episodes=1",
                       f"train.checkpoint_every={10 * total}", f"agent.start_steps={start_steps}",
                       f"threads={threads}"]])
            rate = episodes_steps_per_s(d, after_step=start_steps)
            if rate is None:
                raise RuntimeError(f"env={env}: fewer than two episodes past the warm-up in {train_steps} steps")
            speeds.setdefault(env, []).append(rate)
    ref = float(np.mean(speeds[envs[0]]))
    return {"reference": envs[0], "train_steps": train_steps, "threads": threads, **machine(),
            "envs": {e: {"steps_per_s": float(np.mean(v)), "ratio_to_reference": float(np.mean(v)) / ref,
                         "measurements": v} for e, v in speeds.items()}}


def format_env_costs(r: dict) -> str:
    lines = [f"env steps/s of a baseline run past its warm-up ({r['train_steps']} steps, {r['threads']} thread, one "
             f"run at a time; {r['cpu']}); ratio to {r['reference']}, measured first and last"]
    for env, v in r["envs"].items():
        lines.append(f"  {env:16s} {v['steps_per_s']:8.1f} steps/s   x{v['ratio_to_reference']:.2f}")
    return "\n".join(lines)


def sb3_available() -> bool:
    return importlib.util.find_spec("stable_baselines3") is not None


def sb3_end_to_end(prefill: int, train_steps: int, threads: int) -> float:
    """SB3's TD3 with td3lab's hyperparameters, its buffer filled alike, in its own process; env steps/s."""
    out = _run_all([[sys.executable, "-m", "td3lab.bench", "sb3", str(prefill), str(train_steps), str(threads)]])[0]
    return float(out.strip().splitlines()[-1])


def _sb3_worker(prefill: int, train_steps: int, threads: int) -> float:
    import gymnasium as gym
    from stable_baselines3 import TD3 as SB3TD3
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.noise import NormalActionNoise

    torch.set_num_threads(threads)
    cfg = AgentConfig()

    class Clock(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps == cfg.start_steps + 1:
                self.t0 = time.perf_counter()
            return True

    env = gym.make(ENV_ID)
    model = SB3TD3("MlpPolicy", env, learning_rate=cfg.actor_lr, buffer_size=cfg.buffer_size,
                   learning_starts=cfg.start_steps, batch_size=cfg.batch_size, tau=cfg.tau, gamma=cfg.gamma,
                   train_freq=1, gradient_steps=1, policy_delay=cfg.policy_delay,
                   target_policy_noise=cfg.target_policy_noise, target_noise_clip=cfg.target_noise_clip,
                   action_noise=NormalActionNoise(np.zeros(ACT), cfg.exploration_noise * np.ones(ACT)),
                   policy_kwargs={"net_arch": list(cfg.hidden_sizes)}, device="cpu", seed=0, verbose=0)
    # The same state as td3lab's: the buffer already holds `prefill` synthetic transitions.
    rb, rng = model.replay_buffer, np.random.default_rng(0)
    rb.observations[:prefill] = rng.standard_normal((prefill, 1, OBS), dtype=np.float32)
    rb.next_observations[:prefill] = rng.standard_normal((prefill, 1, OBS), dtype=np.float32)
    rb.actions[:prefill] = rng.uniform(-1, 1, (prefill, 1, ACT)).astype(np.float32)
    rb.rewards[:prefill] = rng.standard_normal((prefill, 1), dtype=np.float32)
    rb.pos = prefill
    clock = Clock()
    model.learn(total_timesteps=cfg.start_steps + train_steps, callback=clock)
    return (train_steps - 1) / (time.perf_counter() - clock.t0)


# -- the whole benchmark ------------------------------------------------------------------------------

def machine() -> dict:
    versions = {"python": platform.python_version(), "torch": torch.__version__, "numpy": np.__version__}
    if sb3_available():
        import stable_baselines3

        versions["stable_baselines3"] = stable_baselines3.__version__
    return {"cpu": cpu_model(), "cores": os.cpu_count(), **versions, **source_commit()}


def step_breakdown(phases: dict) -> dict[str, float]:
    """Microseconds a step in each phase, and what no phase explains: the step measured by the loop's own wall
    clock minus the sum of the phases."""
    parts = dict(phases["us_per_step"])
    parts["unaccounted"] = phases["wall_s"] / phases["steps"] * 1e6 - sum(parts.values())
    return parts


def run_bench(quick: bool, repeats: int, threads: int, prefill: int, run_dirs: list[Path] | None = None) -> dict:
    torch.set_num_threads(threads)
    cfg = AgentConfig()
    train_steps = 600 if quick else 4000
    seconds = 1.0 if quick else 8.0
    r: dict = {"machine": machine(), "threads": threads, "train_steps_timed": train_steps, "quick": quick,
               "prefill_rows": prefill, "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}
    r["flops_per_update"] = update_flops(cfg)
    r["matmul_gflops_by_kind"] = matmul_gflops(cfg, seconds)
    r["matmul_gflops"] = max(r["matmul_gflops_by_kind"].values())
    r["roofline_updates_per_s"] = r["matmul_gflops"] * 1e9 / r["flops_per_update"]
    rates = update_rates(cfg, seconds, prefill)
    r["update_per_s"], r["readable_update_per_s"] = rates["fast"], rates["readable"]
    r["roofline_fraction"] = r["update_per_s"] / r["roofline_updates_per_s"]

    singles, episode_singles, sb3, pairs = [], [], [], []
    with tempfile.TemporaryDirectory(prefix="td3lab-bench-state-") as tmp:
        state, episode_state = Path(tmp) / "state", Path(tmp) / "episode_state"
        make_state(state, prefill, train_steps, threads)
        make_state(episode_state, prefill, train_steps, threads, schedule="episode")
        for _ in range(repeats):  # alternate, so a drift of the machine hits every contender alike
            singles.append(td3lab_end_to_end(state, prefill, train_steps, 1, threads)[0])
            episode_singles.append(td3lab_end_to_end(episode_state, prefill, train_steps, 1, threads, "episode")[0])
            if sb3_available():
                sb3.append(sb3_end_to_end(prefill, train_steps, threads))
            pairs.append(td3lab_end_to_end(state, prefill, train_steps, 2, threads))
    td3lab = [p["steps_per_s"] for p in singles]
    pair_sums = [sum(p["steps_per_s"] for p in pair) for pair in pairs]
    r["td3lab_steps_per_s"] = float(np.median(td3lab))
    episode = [p["steps_per_s"] for p in episode_singles]
    r["episode_schedule_steps_per_s"] = float(np.median(episode))
    r["episode_vs_step"] = float(np.median([e / s for e, s in zip(episode, td3lab, strict=True)]))
    r["sb3_steps_per_s"] = float(np.median(sb3)) if sb3 else None
    r["ratio_vs_sb3"] = float(np.median([a / b for a, b in zip(td3lab, sb3, strict=True)])) if sb3 else None
    r["two_run_steps_per_s"] = float(np.median(pair_sums))
    r["two_run_scaling"] = float(np.median([p / s for p, s in zip(pair_sums, td3lab, strict=True)]))
    r["samples"] = {"td3lab": td3lab, "episode_schedule": episode, "sb3": sb3, "two_run_aggregate": pair_sums,
                    "td3lab_episodes_csv": [p["episodes_csv_steps_per_s"] for p in singles]}
    median_run = sorted(singles, key=lambda p: p["steps_per_s"])[len(singles) // 2]
    r["step_breakdown_us"] = step_breakdown(median_run)
    r["two_run_step_breakdown_us"] = step_breakdown(sorted(
        (p for pair in pairs for p in pair), key=lambda p: p["steps_per_s"])[len(pairs)])
    r["real_runs"] = {str(d): episodes_steps_per_s(d, after_step=100_000) for d in run_dirs or []}
    r["targets"] = targets(r)
    return r


def targets(r: dict) -> dict:
    """Each target: met or not, and where not, what it would take in microseconds a step."""
    out = {}
    for key, goal in TARGETS.items():
        value = r.get(key)
        out[key] = {"target": goal, "value": value, "met": value is not None and value >= goal}
    step_us = 1e6 / r["td3lab_steps_per_s"]
    parts = r["step_breakdown_us"]
    update_us = sum(v for k, v in parts.items() if k.startswith("update"))
    if r.get("sb3_steps_per_s"):
        need_us = 1e6 / (TARGETS["ratio_vs_sb3"] * r["sb3_steps_per_s"])
        out["ratio_vs_sb3"]["step_us_needed"] = need_us
        out["ratio_vs_sb3"]["step_us_now"] = step_us
        out["ratio_vs_sb3"]["update_us_now"] = update_us
        out["ratio_vs_sb3"]["update_us_at_roofline"] = 1e6 / r["roofline_updates_per_s"]
        out["ratio_vs_sb3"]["rest_of_step_us_now"] = step_us - update_us
    out["roofline_fraction"]["update_us_now"] = 1e6 / r["update_per_s"]
    out["roofline_fraction"]["update_us_needed"] = 1e6 / (TARGETS["roofline_fraction"] * r["roofline_updates_per_s"])
    return out


def format_results(r: dict) -> str:
    m = r["machine"]
    na = "not installed (pip install -e '.[bench]')"
    commit = (m.get("commit") or "no git checkout")[:10] + (" (dirty)" if m.get("dirty") else "")
    rows = [
        ("machine", f"{m['cpu']}, {m['cores']} cores, torch {m['torch']}, {r['threads']} thread(s) a process"),
        ("date, commit", f"{r['date']}, {commit}"),
        ("state measured", f"replay buffer of {r['prefill_rows']:,} rows, past the warm-up, "
                           f"{r['train_steps_timed']} steps timed, evaluation off"),
        ("FLOPs per update", f"{r['flops_per_update'] / 1e6:.0f} MFLOP"),
        ("matmul rate on the update's shapes", ", ".join(f"{k} {v:.1f}" for k, v in r["matmul_gflops_by_kind"].items())
         + f" GFLOP/s (best {r['matmul_gflops']:.1f})"),
        ("roofline", f"{r['roofline_updates_per_s']:.0f} updates/s ({1e6 / r['roofline_updates_per_s']:.0f} us)"),
        ("td3lab update alone (fast, trains)", f"{r['update_per_s']:.0f} updates/s ({r['roofline_fraction']:.0%} of "
                                               f"roofline)"),
        ("td3lab update alone (readable)", f"{r['readable_update_per_s']:.0f} updates/s "
                                           f"(fast = {r['update_per_s'] / r['readable_update_per_s']:.2f}x)"),
        ("td3lab end to end, BipedalWalker-v3", f"{r['td3lab_steps_per_s']:.1f} env steps/s ("
         + ", ".join(f"{x:.1f}" for x in r["samples"]["td3lab"]) + ")"),
        ("td3lab, train.update_every=episode", f"{r['episode_schedule_steps_per_s']:.1f} env steps/s ("
         + ", ".join(f"{x:.1f}" for x in r["samples"]["episode_schedule"])
         + f"); / per-step {r['episode_vs_step']:.2f}x (median of pairs)"),
        ("SB3 TD3 end to end, same state", (f"{r['sb3_steps_per_s']:.1f} env steps/s ("
                                            + ", ".join(f"{x:.1f}" for x in r["samples"]["sb3"]) + ")")
         if r["sb3_steps_per_s"] else na),
        ("td3lab / SB3 (median of pairs)", f"{r['ratio_vs_sb3']:.2f}x" if r["ratio_vs_sb3"] else "-"),
        ("two td3lab runs at once", f"{r['two_run_steps_per_s']:.1f} env steps/s aggregate, "
         f"{r['two_run_scaling']:.2f}x one run"),
    ]
    rows += [(f"real run {d}", f"{v:.1f} env steps/s between evaluations past 100k steps" if v else "too short")
             for d, v in r.get("real_runs", {}).items()]
    width = max(len(k) for k, _ in rows)
    lines = [f"{k.ljust(width)}  {v}" for k, v in rows]
    for title, key in (("one training step (one run), where the time goes:", "step_breakdown_us"),
                       ("one training step (two runs at once):", "two_run_step_breakdown_us")):
        parts = r[key]
        total = sum(parts.values())
        lines.append(f"{title} {total:.0f} us")
        lines += [f"  {k.ljust(32)} {v:8.0f} us  {v / total:6.1%}" for k, v in parts.items()]
    lines.append("targets:")
    for key, t in r["targets"].items():
        value = "-" if t["value"] is None else f"{t['value']:.2f}"
        line = f"  {key.ljust(18)} {value} (target {t['target']}): {'met' if t['met'] else 'not met'}"
        if key == "ratio_vs_sb3" and not t["met"] and "step_us_needed" in t:
            line += (f"; needs {t['step_us_needed']:.0f} us a step, is {t['step_us_now']:.0f}: the update "
                     f"{t['update_us_now']:.0f} us (its GEMMs alone at the measured rate "
                     f"{t['update_us_at_roofline']:.0f}), the rest {t['rest_of_step_us_now']:.0f} us")
        if key == "roofline_fraction" and not t["met"]:
            line += f"; needs {t['update_us_needed']:.0f} us an update, is {t['update_us_now']:.0f}"
        lines.append(line)
    return "\n".join(lines)


def bench_command(args) -> int:
    if args.envs:
        results = env_costs(args.envs.split(","), args.env_steps, args.threads)
        print(format_env_costs(results))
        if args.json:
            Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
        return 0
    results = run_bench(quick=args.quick, repeats=args.repeats, threads=args.threads, prefill=args.prefill,
                        run_dirs=args.run_dir)
    print(format_results(results))
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__" and len(sys.argv) == 5 and sys.argv[1] == "sb3":
    print(_sb3_worker(int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])))
