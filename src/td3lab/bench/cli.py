"""``td3lab bench`` as a whole: every measurement in order, the end-to-end ones alternated repeat by repeat (td3lab,
its episode schedule, SB3 at torch's defaults, SB3 with denormals flushed, two td3lab runs at once), into one
results dict (printed, and written with ``--json``); or, with ``--envs`` or ``--study``, that measurement alone."""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from td3lab.bench.common import machine, sb3_available
from td3lab.bench.end_to_end import env_costs, episodes_steps_per_s, make_states, td3lab_end_to_end
from td3lab.bench.phases import median_breakdowns
from td3lab.bench.references import SB3_REFERENCES, sb3_end_to_end
from td3lab.bench.report import format_env_costs, format_results, format_study, targets
from td3lab.bench.roofline import matmul_gflops, update_flops, update_rates
from td3lab.config import AgentConfig


def run_bench(quick: bool, repeats: int, threads: int, prefill: int, run_dirs: list[Path] | None = None) -> dict:
    torch.set_num_threads(threads)
    cfg = AgentConfig()
    train_steps = 600 if quick else 4000
    seconds = 1.0 if quick else 8.0
    r: dict = {"machine": machine(), "threads": threads, "train_steps_timed": train_steps, "quick": quick,
               "prefill_rows": prefill, "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}
    r["sb3_references"] = {name: {"flush_denormal": flush} for name, flush in SB3_REFERENCES.items()}
    r["flops_per_update"] = update_flops(cfg)
    r["matmul_gflops_by_kind"] = matmul_gflops(cfg, seconds)
    r["matmul_gflops"] = max(r["matmul_gflops_by_kind"].values())
    r["roofline_updates_per_s"] = r["matmul_gflops"] * 1e9 / r["flops_per_update"]
    rates = update_rates(cfg, seconds, prefill)
    r["update_per_s"], r["readable_update_per_s"] = rates["fast"], rates["readable"]
    r["roofline_fraction"] = r["update_per_s"] / r["roofline_updates_per_s"]

    singles, episode_singles, pairs = [], [], []
    sb3: dict[str, list[float]] = {name: [] for name in SB3_REFERENCES}
    with tempfile.TemporaryDirectory(prefix="td3lab-bench-state-") as tmp:
        state, episode_state = Path(tmp) / "state", Path(tmp) / "episode_state"
        make_states({"step": state, "episode": episode_state}, prefill, train_steps, threads)
        for _ in range(repeats):  # alternate, so a drift of the machine hits every contender alike
            singles.append(td3lab_end_to_end(state, prefill, train_steps, 1, threads)[0])
            episode_singles.append(td3lab_end_to_end(episode_state, prefill, train_steps, 1, threads, "episode")[0])
            if sb3_available():
                for name, flush_denormal in SB3_REFERENCES.items():
                    sb3[name].append(sb3_end_to_end(prefill, train_steps, threads, flush_denormal))
            pairs.append(td3lab_end_to_end(state, prefill, train_steps, 2, threads))
    r.update(end_to_end_figures(singles, episode_singles, sb3, pairs))
    r["real_runs"] = {str(d): episodes_steps_per_s(d, after_step=100_000) for d in run_dirs or []}
    r["targets"] = targets(r)
    return r


def end_to_end_figures(singles: list[dict], episode_singles: list[dict], sb3: dict[str, list[float]],
                       pairs: list[list[dict]]) -> dict:
    """The end-to-end figures from the runs of every repeat, in the order they ran: td3lab's timed runs (phase
    times, as ``td3lab_end_to_end`` returns them) alone, under the episode schedule and two at once, and each SB3
    reference's env steps/s (empty lists where SB3 is not installed). Every ratio is the median over the repeats'
    pairs, each pair measured side by side."""
    td3lab = [p["steps_per_s"] for p in singles]
    episode = [p["steps_per_s"] for p in episode_singles]
    pair_sums = [sum(p["steps_per_s"] for p in pair) for pair in pairs]
    r: dict = {"td3lab_steps_per_s": float(np.median(td3lab)),
               "episode_schedule_steps_per_s": float(np.median(episode)),
               "episode_vs_step": float(np.median([e / s for e, s in zip(episode, td3lab, strict=True)]))}
    for name, rates in sb3.items():
        r[f"{name}_steps_per_s"] = float(np.median(rates)) if rates else None
        r[f"ratio_vs_{name}"] = float(np.median([a / b for a, b in zip(td3lab, rates, strict=True)])) if rates else None
    r["two_run_steps_per_s"] = float(np.median(pair_sums))
    r["two_run_scaling"] = float(np.median([p / s for p, s in zip(pair_sums, td3lab, strict=True)]))
    r["samples"] = {"td3lab": td3lab, "episode_schedule": episode, **sb3, "two_run_aggregate": pair_sums,
                    "td3lab_episodes_csv": [p["episodes_csv_steps_per_s"] for p in singles]}
    r.update(median_breakdowns(singles, pairs))
    return r


def bench_command(args) -> int:
    if args.study:
        from td3lab.bench.study import StudySizeError, study_from_args

        try:
            results = study_from_args(args)
        except StudySizeError as e:
            print(f"td3lab bench --study: {e}", file=sys.stderr)
            return 2
        print(format_study(results))
        if args.json:
            Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
        return 0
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
