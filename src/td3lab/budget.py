"""A run's budget in its two units (``train.total_steps``, ``train.total_episodes``): when it is reached, and
which budgets one flat config raises over another."""

from __future__ import annotations

import math

from td3lab import schema
from td3lab.config import TrainConfig


def budget_reached(global_step: int, episode: int, t: TrainConfig) -> bool:
    """Whether a run at ``global_step`` steps and ``episode`` episodes has reached either of its budgets."""
    return global_step >= t.total_steps or (t.total_episodes is not None and episode >= t.total_episodes)


def budget_order(value) -> float:
    """A budget's value for comparing budgets: None (no budget in that unit) is larger than any number."""
    return math.inf if value is None else value


def grown_budgets(old: dict, new: dict) -> list[str]:
    """The budget keys (schema.BUDGET_KEYS) that the flat config ``new`` raises over the flat config ``old``."""
    return [k for k in schema.BUDGET_KEYS if budget_order(new.get(k)) > budget_order(old.get(k))]
