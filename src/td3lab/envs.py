"""Everything gymnasium-specific: making envs, their action bounds, their reset seeds."""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from td3lab.config import ConfigError


@dataclass(frozen=True)
class ActionBounds:
    """A Box action space as TD3 sees it: every noise scale is a multiple of ``scale``.

    ``scale`` is the half-width of the range (the paper's max_action, 1 for
    BipedalWalker, 2 for Pendulum) and ``center`` its midpoint (0 for both).
    """

    low: np.ndarray
    high: np.ndarray

    @property
    def scale(self) -> np.ndarray:
        return ((self.high - self.low) / 2.0).astype(np.float32)

    @property
    def center(self) -> np.ndarray:
        return ((self.high + self.low) / 2.0).astype(np.float32)


def make_env(env_id: str, render_mode: str | None = None) -> gym.Env:
    """Make ``env_id``; an unknown id or one without a bounded Box action space is a ConfigError."""
    try:
        env = gym.make(env_id, render_mode=render_mode)
    except gym.error.Error as e:
        known = ", ".join(sorted(k for k in gym.registry if "/" not in k and "-v" in k)[:12])
        raise ConfigError("env.id", env_id,
                          f"a registered gymnasium id ({type(e).__name__}: {e}; e.g. {known}, ...)") from None
    space = env.action_space
    if not isinstance(space, gym.spaces.Box):
        env.close()
        raise ConfigError("env.id", env_id, f"an env with a Box action space (this one has {type(space).__name__})")
    if not (np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))):
        env.close()
        raise ConfigError("env.id", env_id, "an env whose action bounds are finite")
    if not isinstance(env.observation_space, gym.spaces.Box) or len(env.observation_space.shape) != 1:
        env.close()
        raise ConfigError("env.id", env_id, "an env with a flat Box observation space")
    return env


class EpisodeEnv:
    """An env made anew at every reset, so that an episode depends on its reset seed alone.

    Box2D envs (BipedalWalker) keep their physics world across ``reset(seed=...)``;
    the same seed then gives another trajectory after other episodes than in a fresh
    env, and a run resumed from a checkpoint would drift from the one never stopped.
    For BipedalWalker a make costs no more than a reset (about 4 ms).
    """

    def __init__(self, env_id: str, render_mode: str | None = None) -> None:
        self.env_id, self.render_mode = env_id, render_mode
        self.env = make_env(env_id, render_mode)
        self.action_space, self.observation_space = self.env.action_space, self.env.observation_space

    def reset(self, seed: int) -> tuple[np.ndarray, dict]:
        self.env.close()
        self.env = gym.make(self.env_id, render_mode=self.render_mode)
        return self.env.reset(seed=seed)

    def step(self, action: np.ndarray):
        return self.env.step(action)

    def render(self):
        return self.env.render()

    def close(self) -> None:
        self.env.close()


def action_bounds(env: gym.Env | EpisodeEnv) -> ActionBounds:
    space = env.action_space
    return ActionBounds(low=space.low.astype(np.float32), high=space.high.astype(np.float32))


def dims(env: gym.Env | EpisodeEnv) -> tuple[int, int]:
    """(observation size, action size)."""
    return int(env.observation_space.shape[0]), int(env.action_space.shape[0])


def train_reset_seed(seed: int, episode: int) -> int:
    """Reset seed of training episode ``episode`` (0-based): a pure function of the run's seed."""
    return int(np.random.SeedSequence([seed, 1, episode]).generate_state(1)[0])


def eval_reset_seed(seed: int, episode: int) -> int:
    """Reset seed of evaluation episode ``episode``: the same at every evaluation of a run."""
    return int(np.random.SeedSequence([seed, 2, episode]).generate_state(1)[0])
