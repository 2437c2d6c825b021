"""``td3lab bench``: training speed on this machine, every figure measured side by side in one run.

1. FLOPs of one update from the configured sizes; this machine's matrix-multiply rate on the
   update's own GEMM shapes; the roofline in updates/s.
2. td3lab's update alone (updates/s) and as a fraction of the roofline.
3. td3lab end to end: a real ``td3lab-train`` run on BipedalWalker-v3, env steps/s after
   ``start_steps`` (acting, env step, buffer, update, logging: all a run does but the final eval).
4. Stable-Baselines3's TD3 end to end with identical hyperparameters, if installed (the ``bench``
   extra); td3lab / SB3 pair by pair over alternating runs, and the median.
5. Two td3lab runs at once (one thread each): aggregate steps/s over one run alone.
6. Where one training step's time goes.
Every process uses the same number of torch threads (``--threads``, 1 by default).
"""

from __future__ import annotations

import csv
import importlib.util
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from td3lab.buffer import Batch, ReplayBuffer
from td3lab.config import AgentConfig
from td3lab.provenance import cpu_model, source_commit
from td3lab.td3 import TD3, polyak_update

TRAIN = str(Path(sys.executable).with_name("td3lab-train"))
ENV_ID = "BipedalWalker-v3"
OBS, ACT = 24, 4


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


def matmul_gflops(cfg: AgentConfig, seconds: float, obs_dim: int = OBS, act_dim: int = ACT) -> float:
    """GFLOP/s of this machine on the update's own GEMMs: every layer's forward and both backward shapes."""
    b = cfg.batch_size
    shapes = layers(obs_dim, cfg.hidden_sizes, act_dim) + layers(obs_dim + act_dim, cfg.hidden_sizes, 1)
    gemms = []
    for i, o in shapes:
        x, w, g = torch.randn(b, i), torch.randn(i, o), torch.randn(b, o)
        gemms += [(lambda x=x, w=w: x @ w), (lambda g=g, w=w: g @ w.T), (lambda x=x, g=g: x.T @ g)]
    flops = sum(3 * 2 * b * i * o for i, o in shapes)
    for f in gemms:
        f()
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for f in gemms:
            f()
        n += 1
    return n * flops / (time.perf_counter() - t0) / 1e9


# -- 2. the update alone ------------------------------------------------------------------------------

def _agent_and_batch(cfg: AgentConfig) -> tuple[TD3, Batch]:
    torch.manual_seed(0)
    agent = TD3(OBS, ACT, -np.ones(ACT), np.ones(ACT), cfg)
    b = cfg.batch_size
    batch = Batch(torch.randn(b, OBS), torch.rand(b, ACT) * 2 - 1, torch.randn(b, 1), torch.randn(b, OBS),
                  torch.ones(b, 1))
    return agent, batch


def update_per_s(cfg: AgentConfig, seconds: float) -> float:
    agent, batch = _agent_and_batch(cfg)
    for _ in range(20):
        agent.update(batch)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(10):
            agent.update(batch)
        n += 10
    return n / (time.perf_counter() - t0)


# -- 3-5. end to end ----------------------------------------------------------------------------------

def _td3lab_cmd(run_dir: Path, train_steps: int, threads: int) -> list[str]:
    total = AgentConfig().start_steps + train_steps
    return [TRAIN, f"hydra.run.dir={run_dir}", f"train.total_steps={total}", f"train.eval_every={10 * total}",
            "train.eval_episodes=1", f"threads={threads}"]


def _td3lab_steps_per_s(run_dir: Path) -> float:
    """Env steps/s between the first and the last training episode that ended after start_steps."""
    start = AgentConfig().start_steps
    with open(run_dir / "episodes.csv") as f:
        rows = [(int(r["global_step"]), float(r["wall_s"])) for r in csv.DictReader(f)]
    after = [r for r in rows if r[0] > start]
    if len(after) < 2:
        raise RuntimeError(f"too few episodes in {run_dir} to time; use more steps")
    (s0, t0), (s1, t1) = after[0], after[-1]
    return (s1 - s0) / (t1 - t0)


def _run_all(cmds: list[list[str]]) -> list[str]:
    procs = [subprocess.Popen(c, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for c in cmds]
    outs = []
    for p in procs:
        out, err = p.communicate()
        if p.returncode != 0:
            raise RuntimeError(f"benchmark run failed: {err[-2000:]}")
        outs.append(out)
    return outs


def td3lab_end_to_end(train_steps: int, copies: int, threads: int) -> list[float]:
    """``copies`` identical training runs at once; each one's env steps/s after the warm-up."""
    with tempfile.TemporaryDirectory(prefix="td3lab-bench-") as tmp:
        dirs = [Path(tmp) / f"run{i}" for i in range(copies)]
        _run_all([_td3lab_cmd(d, train_steps, threads) for d in dirs])
        return [_td3lab_steps_per_s(d) for d in dirs]


def sb3_available() -> bool:
    return importlib.util.find_spec("stable_baselines3") is not None


def sb3_end_to_end(train_steps: int, threads: int) -> float:
    """SB3's TD3 with td3lab's hyperparameters, in its own process; env steps/s after learning_starts."""
    out = _run_all([[sys.executable, "-m", "td3lab.bench", "sb3", str(train_steps), str(threads)]])[0]
    return float(out.strip().splitlines()[-1])


def _sb3_worker(train_steps: int, threads: int) -> float:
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
    clock = Clock()
    model.learn(total_timesteps=cfg.start_steps + train_steps, callback=clock)
    return (train_steps - 1) / (time.perf_counter() - clock.t0)


# -- 6. where a step's time goes ----------------------------------------------------------------------

def step_breakdown(cfg: AgentConfig, steps: int) -> dict[str, float]:
    """Mean microseconds a training step spends in each part, timed piece by piece outside the real loop."""
    from td3lab.envs import EpisodeEnv

    env = EpisodeEnv(ENV_ID)
    agent, _ = _agent_and_batch(cfg)
    buf = ReplayBuffer(OBS, ACT, 10_000)
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    for _ in range(1000):
        a = rng.uniform(-1, 1, ACT).astype(np.float32)
        nxt, r, term, trunc, _ = env.step(a)
        buf.add(obs, a, float(r), nxt, term)
        obs = nxt if not (term or trunc) else env.reset(seed=1)[0]
    parts = dict.fromkeys(["env step", "acting", "buffer add", "batch sampling", "critic update",
                           "actor update", "target update", "loss logging"], 0.0)
    sums = torch.zeros(3)
    for k in range(steps):
        t = time.perf_counter()
        a = np.clip(agent.act(obs) + rng.normal(0.0, 0.1, ACT), -1, 1).astype(np.float32)
        t1 = time.perf_counter()
        nxt, r, term, trunc, _ = env.step(a)
        t2 = time.perf_counter()
        buf.add(obs, a, float(r), nxt, term)
        obs = nxt if not (term or trunc) else env.reset(seed=k)[0]
        t3 = time.perf_counter()
        batch = buf.sample(cfg.batch_size)
        t4 = time.perf_counter()
        out = agent.update(batch)
        t5 = time.perf_counter()
        sums[0] += out["critic_loss"]
        t6 = time.perf_counter()
        parts["acting"] += t1 - t
        parts["env step"] += t2 - t1
        parts["buffer add"] += t3 - t2
        parts["batch sampling"] += t4 - t3
        parts["actor update" if "actor_loss" in out else "critic update"] += t5 - t4
        parts["loss logging"] += t6 - t5
    # A delayed step is critic + actor + targets: split it with the means of each kind of step.
    delayed = steps // cfg.policy_delay
    critic_only = parts["critic update"] / max(steps - delayed, 1)
    t0 = time.perf_counter()
    for _ in range(200):
        polyak_update(agent.critic_target, agent.critic, cfg.tau)
        polyak_update(agent.actor_target, agent.actor, cfg.tau)
    target = (time.perf_counter() - t0) / 200
    actor_total = parts["actor update"] - delayed * critic_only
    parts["critic update"] = critic_only * steps
    parts["target update"] = target * delayed
    parts["actor update"] = actor_total - target * delayed
    env.close()
    return {k: v / steps * 1e6 for k, v in parts.items()}


# -- the whole benchmark ------------------------------------------------------------------------------

def machine() -> dict:
    versions = {"python": platform.python_version(), "torch": torch.__version__, "numpy": np.__version__}
    if sb3_available():
        import stable_baselines3

        versions["stable_baselines3"] = stable_baselines3.__version__
    return {"cpu": cpu_model(), "cores": os.cpu_count(), **versions, **source_commit()}


def run_bench(quick: bool, repeats: int, threads: int) -> dict:
    torch.set_num_threads(threads)
    cfg = AgentConfig()
    train_steps = 600 if quick else 4000
    seconds = 1.0 if quick else 8.0
    r: dict = {"machine": machine(), "threads": threads, "train_steps_timed": train_steps, "quick": quick}
    r["flops_per_update"] = update_flops(cfg)
    r["matmul_gflops"] = matmul_gflops(cfg, seconds)
    r["roofline_updates_per_s"] = r["matmul_gflops"] * 1e9 / r["flops_per_update"]
    r["update_per_s"] = update_per_s(cfg, seconds)
    r["roofline_fraction"] = r["update_per_s"] / r["roofline_updates_per_s"]

    td3lab, sb3, pairs = [], [], []
    for _ in range(repeats):  # alternate, so a drift of the machine hits every contender alike
        td3lab.append(td3lab_end_to_end(train_steps, 1, threads)[0])
        if sb3_available():
            sb3.append(sb3_end_to_end(train_steps, threads))
        pairs.append(sum(td3lab_end_to_end(train_steps, 2, threads)))
    r["td3lab_steps_per_s"] = float(np.median(td3lab))
    r["sb3_steps_per_s"] = float(np.median(sb3)) if sb3 else None
    r["ratio_vs_sb3"] = float(np.median([a / b for a, b in zip(td3lab, sb3, strict=True)])) if sb3 else None
    r["two_run_steps_per_s"] = float(np.median(pairs))
    r["two_run_scaling"] = float(np.median([p / s for p, s in zip(pairs, td3lab, strict=True)]))
    r["samples"] = {"td3lab": td3lab, "sb3": sb3, "two_run_aggregate": pairs}
    r["step_breakdown_us"] = step_breakdown(cfg, 200 if quick else 1500)
    return r


def format_results(r: dict) -> str:
    m = r["machine"]
    na = "not installed (pip install -e '.[bench]')"
    rows = [
        ("machine", f"{m['cpu']}, {m['cores']} cores, torch {m['torch']}, {r['threads']} thread(s) a process"),
        ("FLOPs per update", f"{r['flops_per_update'] / 1e6:.0f} MFLOP"),
        ("matmul rate on the update's shapes", f"{r['matmul_gflops']:.1f} GFLOP/s"),
        ("roofline", f"{r['roofline_updates_per_s']:.0f} updates/s"),
        ("td3lab update alone", f"{r['update_per_s']:.0f} updates/s ({r['roofline_fraction']:.0%} of roofline)"),
        ("td3lab end to end, BipedalWalker-v3", f"{r['td3lab_steps_per_s']:.1f} env steps/s"),
        ("SB3 TD3 end to end, same settings", f"{r['sb3_steps_per_s']:.1f} env steps/s" if r["sb3_steps_per_s"]
         else na),
        ("td3lab / SB3 (median of pairs)", f"{r['ratio_vs_sb3']:.2f}x" if r["ratio_vs_sb3"] else "-"),
        ("two td3lab runs at once", f"{r['two_run_steps_per_s']:.1f} env steps/s aggregate, "
         f"{r['two_run_scaling']:.2f}x one run"),
    ]
    width = max(len(k) for k, _ in rows)
    lines = [f"{k.ljust(width)}  {v}" for k, v in rows]
    parts = r["step_breakdown_us"]
    total = sum(parts.values())
    lines.append("one training step, where the time goes:")
    lines += [f"  {k.ljust(16)} {v:8.0f} us  {v / total:5.1%}" for k, v in parts.items()]
    return "\n".join(lines)


def bench_command(args) -> int:
    results = run_bench(quick=args.quick, repeats=args.repeats, threads=args.threads)
    print(format_results(results))
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__" and len(sys.argv) == 4 and sys.argv[1] == "sb3":
    print(_sb3_worker(int(sys.argv[2]), int(sys.argv[3])))
