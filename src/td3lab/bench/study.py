"""``td3lab bench --study``: its one job is to time the mode a study trains in. Two real ``td3lab-train`` runs at
once (one process each, ``--threads`` torch threads each, 1 by default, as the studies run), each in a study's real
config: BipedalWalker-v3, the default replay buffer (1M rows) holding ``--prefill`` rows made by a real run, its
evaluations and checkpoints at the study's schedule inside the timed window, the loop timed phase by phase; under
each loop asked for (``protocol=per_step``, ``protocol=seed_study``), one after the other. Each run's steps/s and its
step split into groups (``phases.group_phases``) come from the run's own files.

``--train-cmd`` runs another checkout's ``td3lab-train`` (its venv's), so that two code versions can be timed on one
machine; each run's provenance.json says which code ran.
"""

from __future__ import annotations

import csv
import json
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from statistics import fmean

import yaml

from td3lab import schema
from td3lab.bench.phases import GROUPS, PHASE_GROUPS, group_phases
from td3lab.config import TrainConfig

# torch and the bench's measuring modules are imported where they are used: td3lab's parser adds this module's
# options (add_study_arguments), and every td3lab command starts without them.

PROTOCOLS = ("per_step", "seed_study")
SEEDS = (0, 1)  # two runs side by side, as a study's pairs: two seeds of one configuration
# The studies' schedule: evaluations at the schema's defaults (conf/config.yaml overrides neither), checkpoints as
# every BipedalWalker study sets them (sweeps/ablation_300k.yaml, ablation_seed_budget.yaml, ablation_stage2.yaml).
STUDY_EVAL_EVERY = TrainConfig.eval_every
STUDY_EVAL_EPISODES = TrainConfig.eval_episodes
STUDY_CHECKPOINT_EVERY = 25_000
GEMM_NOTE = ("an estimate: the update's FLOPs (roofline.update_flops) over the best GEMM rate on the update's shapes "
             "measured in this bench run, one update a step; 'update: rest' is the update's measured time less it")


class StudySizeError(ValueError):
    """Study sizes that would time a window out of a study's proportions."""


@dataclass(frozen=True)
class StudySizes:
    """The state and the timed window: ``prefill`` rows in the buffer at the start (a real run of that many steps,
    all warm-up), then ``steps`` steps timed, an evaluation of ``eval_episodes`` every ``eval_every`` steps and a
    checkpoint at the first episode end past every ``checkpoint_every`` steps among them."""

    prefill: int = 300_000
    steps: int = 25_000
    eval_every: int = STUDY_EVAL_EVERY
    eval_episodes: int = STUDY_EVAL_EPISODES
    checkpoint_every: int = STUDY_CHECKPOINT_EVERY

    def check(self) -> None:
        """The window holds evaluations and checkpoints in proportion: a whole number of evaluation periods, and
        at least one checkpoint period."""
        if min(asdict(self).values()) < 1:
            raise StudySizeError(f"every study size must be >= 1: {asdict(self)}")
        if self.prefill < 2:
            raise StudySizeError(f"--prefill must be >= 2 (the state's warm-up is its first prefill - 1 steps), "
                                 f"not {self.prefill}")
        if self.steps % self.eval_every:
            raise StudySizeError(f"--study-steps {self.steps} is not a multiple of --eval-every {self.eval_every}: the "
                                 "window would hold evaluations out of proportion")
        if self.steps < self.checkpoint_every:
            raise StudySizeError(f"--study-steps {self.steps} is shorter than --checkpoint-every "
                                 f"{self.checkpoint_every}: the window would span no checkpoint boundary")


def run_overrides(protocol: str, seed: int, sizes: StudySizes, threads: int) -> list[str]:
    """The keys a state and its timed run share (a resume may change no other): the study's config, the warm-up
    ending at the state's step (its prefill fills the buffer, one update at its last step), the study's evaluations and
    checkpoints, the buffer kept so that the state can be extended."""
    return [f"protocol={protocol}", f"seed={seed}", f"agent.start_steps={sizes.prefill - 1}",
            f"train.eval_every={sizes.eval_every}", f"train.eval_episodes={sizes.eval_episodes}",
            f"train.checkpoint_every={sizes.checkpoint_every}", "train.keep_buffer=true", f"threads={threads}"]


def run_dirs(protocols: tuple[str, ...], workdir: Path) -> dict[str, list[Path]]:
    """A run dir a seed of each protocol."""
    return {protocol: [workdir / f"{protocol}_seed{seed}" for seed in SEEDS] for protocol in protocols}


def make_states(dirs: dict[str, list[Path]], sizes: StudySizes, threads: int, train_cmd: str) -> None:
    """Every run's state, made at once (a process each, untimed): a real run of ``sizes.prefill`` steps of its
    protocol and seed, all warm-up, completed with its buffer, which its timed run extends."""
    from td3lab.bench.common import run_all

    run_all([[train_cmd, f"hydra.run.dir={d}", f"train.total_steps={sizes.prefill}",
              *run_overrides(protocol, seed, sizes, threads)]
             for protocol, ds in dirs.items() for seed, d in zip(SEEDS, ds, strict=True)])


def time_protocol(protocol: str, dirs: list[Path], sizes: StudySizes, threads: int, train_cmd: str,
                  gemm_us_per_step: float) -> dict:
    """Under ``protocol``: each seed's state extended by ``sizes.steps`` steps with its phases timed, the runs at
    once; each run's figures and their mean."""
    from td3lab.bench.common import run_all

    run_all([[train_cmd, f"hydra.run.dir={d}", f"train.total_steps={sizes.prefill + sizes.steps}",
              "train.time_phases=true", *run_overrides(protocol, seed, sizes, threads)]
             for seed, d in zip(SEEDS, dirs, strict=True)])
    runs = [run_figures(d, seed, sizes, gemm_us_per_step) for seed, d in zip(SEEDS, dirs, strict=True)]
    split = {g: fmean(r["split_us"][g] for r in runs) for g in GROUPS}
    step_us = sum(split.values())
    return {"runs": runs, "steps_per_s": [r["steps_per_s"] for r in runs],
            "steps_per_s_mean": fmean(r["steps_per_s"] for r in runs),
            "split_us": split, "split_pct": {g: 100 * v / step_us for g, v in split.items()}, "step_us": step_us,
            "config": runs[0]["config"]}


def run_figures(run_dir: Path, seed: int, sizes: StudySizes, gemm_us_per_step: float) -> dict:
    """One timed run's figures from its own files: steps/s over the whole window (phase_times.json's steps over the
    loop's wall time), between evaluations (episodes.csv), the step split into groups, the window's evaluations
    (evals.csv), the config it trained with and the code that ran (config.yaml, provenance.json)."""
    from td3lab.bench.end_to_end import episodes_steps_per_s

    phases = json.loads((run_dir / schema.PHASE_TIMES).read_text())
    if phases["steps"] != sizes.steps:
        raise RuntimeError(f"{run_dir}: the timed run made {phases['steps']} steps, not {sizes.steps}")
    with open(run_dir / schema.EVALS) as f:
        evals = [r for r in csv.DictReader(f) if int(r["global_step"]) > sizes.prefill
                 and int(r["global_step"]) % sizes.eval_every == 0]  # the loop's (the final one is off the clock)
    config = schema.flatten(yaml.safe_load((run_dir / schema.CONFIG).read_text()))
    launch = json.loads((run_dir / schema.PROVENANCE).read_text())["launches"][-1]
    eval_lengths = [float(r["eval_length_mean"]) for r in evals]
    eval_steps = sum(eval_lengths) * sizes.eval_episodes
    return {
        "seed": seed, "steps": phases["steps"], "wall_s": phases["wall_s"],
        "steps_per_s": phases["steps"] / phases["wall_s"],
        "between_evals_steps_per_s": episodes_steps_per_s(run_dir, after_step=sizes.prefill),
        "split_us": group_phases(phases, gemm_us_per_step),
        "phase_us_per_step": phases["us_per_step"],
        "evaluations": len(evals),
        "eval_length_mean": fmean(eval_lengths) if evals else None,
        "eval_us_per_eval_step": phases["seconds"].get("evaluation", 0.0) / eval_steps * 1e6 if eval_steps else None,
        "checkpoint_s": phases["seconds"].get("checkpoint", 0.0),
        "mirrors_s": {k: v for k, v in phases.items() if k.endswith("_s") and k != "wall_s"},
        "config": {k: config.get(k) for k in ("env.id", "agent.buffer_size", "agent.start_steps", "train.eval_every",
                                              "train.eval_episodes", "train.checkpoint_every", "train.update_every",
                                              "train.truncation_as_terminal", "train.warmup", "threads")},
        "code": {k: launch.get(k) for k in ("commit", "dirty", "source", "td3lab", "torch")},
    }


def run_study(sizes: StudySizes, protocols: tuple[str, ...] = PROTOCOLS, threads: int = 1,
              train_cmd: str | None = None, gemm_seconds: float = 8.0) -> dict:
    """The study mode's results dict: this machine and the GEMM rate (measured first, in this process), every run's
    state, then each protocol's pair of runs, one protocol after the other; ``train_cmd`` None is the td3lab-train
    beside this Python."""
    sizes.check()
    if not protocols or any(p not in PROTOCOLS for p in protocols):
        raise StudySizeError(f"protocols {list(protocols)}: each one of {list(PROTOCOLS)}")
    import torch

    from td3lab.bench.common import ENV_ID, TRAIN, machine
    from td3lab.bench.roofline import matmul_gflops, update_flops
    from td3lab.config import AgentConfig

    train_cmd = train_cmd or TRAIN
    torch.set_num_threads(threads)
    cfg = AgentConfig()
    r: dict = {"mode": "study", "machine": machine(), "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
               "threads": threads, "train_cmd": str(train_cmd), "env_id": ENV_ID, "seeds": list(SEEDS),
               "sizes": asdict(sizes), "protocols_timed": list(protocols)}
    r["flops_per_update"] = update_flops(cfg)
    r["matmul_gflops_by_kind"] = matmul_gflops(cfg, gemm_seconds)
    r["matmul_gflops"] = max(r["matmul_gflops_by_kind"].values())
    r["gemm_us_per_step"] = r["flops_per_update"] / (r["matmul_gflops"] * 1e9) * 1e6
    r["gemm_note"] = GEMM_NOTE
    r["phase_groups"] = dict(PHASE_GROUPS)
    r["protocols"] = {}
    with tempfile.TemporaryDirectory(prefix="td3lab-bench-study-") as tmp:
        dirs = run_dirs(protocols, Path(tmp))
        make_states(dirs, sizes, threads, train_cmd)
        for protocol in protocols:  # one after the other: only one pair of runs at a time is timed
            r["protocols"][protocol] = time_protocol(protocol, dirs[protocol], sizes, threads, train_cmd,
                                                     r["gemm_us_per_step"])
    return r


def add_study_arguments(p) -> None:
    """``td3lab bench``'s study-mode options (``--prefill``, ``--threads``, ``--quick`` and ``--json`` are the
    bench's own)."""
    p.add_argument("--study", action="store_true",
                   help="instead: the study's mode, two real td3lab-train runs at once, each in a study's config "
                        "(evaluations and checkpoints in the window, 1M-row buffer holding --prefill rows), under "
                        "each --protocol; their steps/s and the step split into groups")
    p.add_argument("--study-steps", type=int, default=StudySizes.steps,
                   help="with --study: steps timed a run (a multiple of --eval-every, at least --checkpoint-every)")
    p.add_argument("--protocol", action="append", choices=PROTOCOLS,
                   help="with --study: the loop timed (repeatable; default both, one after the other)")
    p.add_argument("--eval-every", type=int, default=STUDY_EVAL_EVERY, help="with --study: train.eval_every")
    p.add_argument("--eval-episodes", type=int, default=STUDY_EVAL_EPISODES, help="with --study: train.eval_episodes")
    p.add_argument("--checkpoint-every", type=int, default=STUDY_CHECKPOINT_EVERY,
                   help="with --study: train.checkpoint_every")
    p.add_argument("--train-cmd",
                   help="with --study: the td3lab-train to run (default: the one beside this Python), e.g. another "
                        "checkout's .venv/bin/td3lab-train to time two code versions on one machine")


def study_from_args(args) -> dict:
    sizes = StudySizes(prefill=args.prefill, steps=args.study_steps, eval_every=args.eval_every,
                       eval_episodes=args.eval_episodes, checkpoint_every=args.checkpoint_every)
    return run_study(sizes, tuple(args.protocol or PROTOCOLS), args.threads, args.train_cmd,
                     gemm_seconds=1.0 if args.quick else 8.0)
