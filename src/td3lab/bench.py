"""``td3lab bench``: training speed on this machine, every figure measured side by side in one run.

- ``update_per_s``: TD3.update alone on the study's shapes (batch 100, 400-300, twin critics, delay 2).
- ``td3lab_steps_per_s``: a real ``td3lab-train`` run on BipedalWalker-v3, env steps/s after
  ``start_steps`` (acting, env step, buffer, update, logging: everything a run does but the final eval).
- ``two_run_scaling``: two such runs at once (one thread each), aggregate steps/s over one run alone.
"""

from __future__ import annotations

import csv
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

from td3lab.buffer import Batch
from td3lab.config import AgentConfig
from td3lab.td3 import TD3

TRAIN = str(Path(sys.executable).with_name("td3lab-train"))


def update_per_s(seconds: float, threads: int = 1, obs_dim: int = 24, act_dim: int = 4) -> float:
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    cfg = AgentConfig()
    agent = TD3(obs_dim, act_dim, -np.ones(act_dim), np.ones(act_dim), cfg)
    b = cfg.batch_size
    batch = Batch(torch.randn(b, obs_dim), torch.rand(b, act_dim) * 2 - 1, torch.randn(b, 1),
                  torch.randn(b, obs_dim), torch.ones(b, 1))
    for _ in range(20):
        agent.update(batch)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(10):
            agent.update(batch)
        n += 10
    return n / (time.perf_counter() - t0)


def _train_cmd(run_dir: Path, train_steps: int, threads: int) -> list[str]:
    start = AgentConfig().start_steps
    return [TRAIN, f"hydra.run.dir={run_dir}", f"train.total_steps={start + train_steps}",
            f"train.eval_every={10 * (start + train_steps)}", "train.eval_episodes=1", f"threads={threads}"]


def _steps_per_s_after_warmup(run_dir: Path) -> float:
    """Env steps/s between the first and the last episode that ended after start_steps."""
    start = AgentConfig().start_steps
    with open(run_dir / "episodes.csv") as f:
        rows = [(int(r["global_step"]), float(r["wall_s"])) for r in csv.DictReader(f)]
    after = [r for r in rows if r[0] > start]
    if len(after) < 2:
        raise RuntimeError(f"too few episodes in {run_dir} to time; use more steps")
    (s0, t0), (s1, t1) = after[0], after[-1]
    return (s1 - s0) / (t1 - t0)


def end_to_end(train_steps: int, copies: int, threads: int = 1) -> list[float]:
    """Launch ``copies`` identical training runs at once; each one's steps/s after warm-up."""
    with tempfile.TemporaryDirectory(prefix="td3lab-bench-") as tmp:
        dirs = [Path(tmp) / f"run{i}" for i in range(copies)]
        procs = [subprocess.Popen(_train_cmd(d, train_steps, threads), stdout=subprocess.DEVNULL,
                                  stderr=subprocess.PIPE, text=True) for d in dirs]
        for p in procs:
            _, err = p.communicate()
            if p.returncode != 0:
                raise RuntimeError(f"benchmark run failed: {err[-2000:]}")
        return [_steps_per_s_after_warmup(d) for d in dirs]


def machine() -> dict:
    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(), "torch": torch.__version__}


def run_bench(quick: bool, repeats: int) -> dict:
    train_steps = 600 if quick else 4000
    results: dict = {"machine": machine(), "train_steps_timed": train_steps, "threads": 1}
    results["update_per_s"] = update_per_s(2.0 if quick else 10.0)
    singles, pairs = [], []
    for _ in range(repeats):  # alternate, so a drift of the machine hits both alike
        singles.append(end_to_end(train_steps, copies=1)[0])
        pairs.append(sum(end_to_end(train_steps, copies=2)))
    results["td3lab_steps_per_s"] = float(np.median(singles))
    results["two_run_steps_per_s"] = float(np.median(pairs))
    results["two_run_scaling"] = float(np.median([p / s for p, s in zip(pairs, singles, strict=True)]))
    results["samples"] = {"single": singles, "pair_aggregate": pairs}
    return results


def format_results(r: dict) -> str:
    m = r["machine"]
    rows = [
        ("machine", f"{m['cpu']}, {m['cores']} cores, torch {m['torch']}"),
        ("TD3 update alone (1 thread)", f"{r['update_per_s']:.1f} updates/s"),
        ("td3lab end to end, BipedalWalker-v3", f"{r['td3lab_steps_per_s']:.1f} env steps/s"),
        ("two runs at once (aggregate)", f"{r['two_run_steps_per_s']:.1f} env steps/s"),
        ("two-run scaling (pair / single, median)", f"{r['two_run_scaling']:.2f}x"),
    ]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k.ljust(width)}  {v}" for k, v in rows)


def bench_command(args) -> int:
    results = run_bench(quick=args.quick, repeats=args.repeats)
    print(format_results(results))
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    return 0
