"""The references td3lab is timed against: Stable-Baselines3's TD3 end to end, with td3lab's hyperparameters and
its buffer filled alike, in a process of its own (this module is that process's entry point), at torch's defaults
and with denormal floats flushed to zero (as td3lab trains by default, ``flush_denormal=true``)."""

from __future__ import annotations

import sys
import time

import numpy as np
import torch

from td3lab.bench.common import ACT, ENV_ID, OBS, run_all, sb3_available
from td3lab.config import AgentConfig

__all__ = ["SB3_REFERENCES", "sb3_available", "sb3_end_to_end"]

# The SB3 references, by the name their figures go under (sb3_steps_per_s, ratio_vs_sb3, ...): whether the process
# flushes denormals (torch.set_flush_denormal). The same SB3 TD3 either way; td3lab flushes by default.
SB3_REFERENCES = {"sb3": False, "sb3_flushed": True}


def sb3_end_to_end(prefill: int, train_steps: int, threads: int, flush_denormal: bool = False) -> float:
    """SB3's TD3 with td3lab's hyperparameters, its buffer filled alike, in its own process, denormals flushed or
    not; env steps/s."""
    out = run_all([[sys.executable, "-m", "td3lab.bench.references", "sb3", str(prefill), str(train_steps),
                    str(threads), str(int(flush_denormal))]])[0]
    return float(out.strip().splitlines()[-1])


def _sb3_worker(prefill: int, train_steps: int, threads: int, flush_denormal: bool) -> float:
    import gymnasium as gym
    from stable_baselines3 import TD3 as SB3TD3
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.noise import NormalActionNoise

    torch.set_num_threads(threads)
    torch.set_flush_denormal(flush_denormal)  # the process's setting, before SB3 builds anything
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


if __name__ == "__main__" and len(sys.argv) == 6 and sys.argv[1] == "sb3":
    print(_sb3_worker(int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), bool(int(sys.argv[5]))))
