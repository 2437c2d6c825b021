"""TD3 learns: the check that a broken TD3 (a wrong sign, a missing bootstrap, no target) fails."""

from __future__ import annotations

import pandas as pd
import pytest
from helpers import compose_cfg

from td3lab import train

# Measured: baseline TD3, seed 0, reaches a final eval mean of about -180 on Pendulum-v1 in 15k steps,
# from about -1250 at the start; a random or broken policy stays near -1200.
FINAL_EVAL_BOUND = -400.0


@pytest.mark.slow
def test_baseline_learns_pendulum_in_15k_steps(tmp_path):
    cfg = compose_cfg(["env=pendulum", "seed=0", "train.total_steps=15000", "train.eval_every=5000"])
    status, _ = train.run(cfg, tmp_path)
    evals = pd.read_csv(tmp_path / "evals.csv")
    assert evals["global_step"].tolist() == [5000, 10000, 15000]
    assert status["last_eval"] >= FINAL_EVAL_BOUND, evals[["global_step", "eval_mean"]].to_string()
