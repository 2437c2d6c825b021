"""How saturated a saved policy is, and where: its actor run through the run's own evaluation episodes (the
evaluator every run uses, one episode after the other), with every layer's output recorded on the way.

- ``eval_at_bounds``: the evaluator's fraction of action components sent at the env's bounds (evals.csv's column);
- each hidden ReLU layer: how many of its units never fire on any state the episodes visit (dead), and the mean
  fraction that fire on a state;
- the output layer: each action component's pre-tanh value u, and how often tanh(u) is within AT_BOUND_TOL of +-1
  (in float32, tanh(u) rounds to exactly 1 from about |u| = 9 on: a pinned actor's gradient through tanh is 0).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import torch

from td3lab.enjoy import load_actor
from td3lab.envs import EpisodeEnv
from td3lab.evaluation import AT_BOUND_TOL, Evaluator

BLOCK = "saturation"  # its block in a docs page: the results:saturation markers


class _Policy:
    """The deterministic actor as the evaluator acts with it; no critic is saved with a snapshot (its value
    estimates are left out)."""

    def __init__(self, actor: torch.nn.Module) -> None:
        self.actor = actor

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.actor(torch.as_tensor(obs, dtype=torch.float32).unsqueeze(0))[0].numpy()

    def q_value(self, obs: np.ndarray, action: np.ndarray) -> float:
        return math.nan


def measure(run_dir: str | Path, checkpoint: str, episodes: int | None = None) -> dict:
    """One checkpoint's saturation over the run's evaluation episodes (``episodes``: its config's, by default)."""
    run_dir = Path(run_dir)
    actor, cfg = load_actor(run_dir, checkpoint)
    linears = [m for m in actor.net if isinstance(m, torch.nn.Linear)]
    seen: list[list[np.ndarray]] = [[] for _ in linears]
    hooks = [lin.register_forward_hook(lambda _m, _i, out, k=k: seen[k].append(out.detach().numpy().copy()))
             for k, lin in enumerate(linears)]
    env = EpisodeEnv(cfg["env"]["id"])
    n = int(episodes or cfg["train"]["eval_episodes"])
    try:
        result = Evaluator(env, n, int(cfg["seed"]), float(cfg["agent"]["gamma"]), batched=False)(_Policy(actor))
    finally:
        for h in hooks:
            h.remove()
        env.close()
    # One forward a step, and one more after an episode the time limit cut, for its tail's value estimate: that
    # state is never stepped. Its estimate is NaN here (no critic), where a terminated episode's tail is 0.
    keep, at = [], 0
    for length, tail in zip(result.lengths, result.tails, strict=True):
        keep += range(at, at + length)
        at += length + (0 if tail == 0.0 else 1)
    steps = len(keep)
    outs = [np.concatenate(s)[keep] for s in seen]
    hidden = [{"layer": k + 1, "units": int(h.shape[1]), "dead": int((h <= 0).all(axis=0).sum()),
               "firing_fraction": float((h > 0).mean())} for k, h in enumerate(outs[:-1])]
    u = outs[-1].astype(np.float64)
    pinned = np.abs(np.tanh(u.astype(np.float32))) >= 1 - AT_BOUND_TOL
    return {"checkpoint": checkpoint, "episodes": n, "steps": steps, "eval_mean": result.mean,
            "eval_at_bounds": result.at_bounds_fraction,
            "hidden": hidden,
            "output": [{"component": j, "u_mean": float(u[:, j].mean()), "u_abs_min": float(np.abs(u[:, j]).min()),
                        "tanh_at_bound": float(pinned[:, j].mean()), "sign": int(np.sign(np.median(u[:, j])))}
                       for j in range(u.shape[1])]}


def markdown(rows: list[dict]) -> str:
    """A table of checkpoints: the score, how many actions sat at a bound, and layer by layer why."""
    # No "|" in a cell: it would split the markdown table's columns.
    head = ["checkpoint", "eval mean", "actions at a bound", "output u: smallest abs(u) by component",
            "tanh(u) at +-1 by component", *(f"layer {h['layer']}: dead of {h['units']}, firing" for h in
                                              rows[0]["hidden"])]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        lines.append("| " + " | ".join([
            r["checkpoint"], f"{r['eval_mean']:.1f}", f"{r['eval_at_bounds']:.3f}",
            ", ".join(f"{o['sign'] * o['u_abs_min']:+.1f}" for o in r["output"]),
            ", ".join(f"{o['tanh_at_bound']:.2f}" for o in r["output"]),
            *(f"{h['dead']}, {h['firing_fraction']:.2f}" for h in r["hidden"])]) + " |")
    return "\n".join(lines) + "\n"
