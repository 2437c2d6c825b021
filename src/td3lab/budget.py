"""A run's budget in its two units (``train.total_steps``, ``train.total_episodes``): when it is reached, and
which of two configs' budgets is the larger."""

from __future__ import annotations

import math

import yaml

from td3lab import schema
from td3lab.config import TrainConfig, with_added_keys


def budget_reached(global_step: int, episode: int, t: TrainConfig) -> bool:
    """Whether a run at ``global_step`` steps and ``episode`` episodes has reached either of its budgets."""
    return global_step >= t.total_steps or (t.total_episodes is not None and episode >= t.total_episodes)


def budget_order(value) -> float:
    """A budget's value for comparing budgets: None (no budget in that unit) is larger than any number."""
    return math.inf if value is None else value


def grown_budget(stored_yaml: str, new_yaml: str) -> str:
    """The budget key (schema.BUDGET_KEYS) that the new config raises over the stored one; the step budget when
    neither does."""
    old, new = (with_added_keys(schema.flatten(yaml.safe_load(y))) for y in (stored_yaml, new_yaml))
    grown = [k for k in schema.BUDGET_KEYS if budget_order(new.get(k)) > budget_order(old.get(k))]
    return grown[0] if grown else schema.BUDGET_KEYS[0]
