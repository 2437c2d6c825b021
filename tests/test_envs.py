"""Env helpers: bounds, seeds, and episodes that depend on their reset seed alone."""

from __future__ import annotations

import numpy as np

from td3lab.envs import EpisodeEnv, action_bounds, eval_reset_seed, train_reset_seed


def _trajectory(env: EpisodeEnv, seed: int, actions: np.ndarray) -> np.ndarray:
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, _, terminated, truncated, _ = env.step(a)
        out.append(obs)
        if terminated or truncated:
            break
    return np.array(out)


def test_bipedal_walker_episode_depends_on_its_seed_alone():
    actions = np.random.default_rng(0).uniform(-1, 1, (300, 4)).astype(np.float32)
    fresh = _trajectory(EpisodeEnv("BipedalWalker-v3"), 5, actions)
    used = EpisodeEnv("BipedalWalker-v3")
    _trajectory(used, 1, actions)
    _trajectory(used, 2, actions)
    # A plain gymnasium env keeps its Box2D world across resets and drifts here.
    assert np.array_equal(_trajectory(used, 5, actions), fresh)


def test_bounds_and_seed_sequences():
    env = EpisodeEnv("Pendulum-v1")
    b = action_bounds(env)
    assert b.scale.tolist() == [2.0] and b.center.tolist() == [0.0]
    assert action_bounds(EpisodeEnv("BipedalWalker-v3")).scale.tolist() == [1.0] * 4
    train_seeds = [train_reset_seed(0, k) for k in range(100)]
    assert len(set(train_seeds)) == 100 and train_seeds == [train_reset_seed(0, k) for k in range(100)]
    assert train_reset_seed(1, 0) != train_reset_seed(0, 0) != eval_reset_seed(0, 0)
