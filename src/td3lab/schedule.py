"""The update schedule as data: when the loop runs TD3 updates, and which of them move the policy.

The agent's update is told whether the policy is due (``TD3.update(batch, policy_due)``) and knows nothing of how
the loop schedules it, as SB3's ``TrainFreq`` keeps its ``train()`` unaware. Two schedules, one a value of
``train.update_every``:

- ``PerStep`` (``step``): one update after each env step past the warm-up, the paper's Algorithm 1; the actor and
  the targets move every d-th update counted over the run (the 2nd, 4th, ... for d = 2, as sfujim's code counts).
- ``EpisodeBlock`` (``episode``): an episode's updates in one block at its end, one for each of its steps past the
  warm-up (``train.warmup_updates``: all its steps, as the 2018 code), the delay counted from the block's start
  (``i % d == 0``, the seed study's loop).

A schedule for a new ``train.update_every`` value is one class here with these two methods, its case in
``schedule_for``, and the value among the field's choices in config.py.
"""

from __future__ import annotations

from dataclasses import dataclass

from td3lab.config import Config


@dataclass(frozen=True)
class PerStep:
    start_steps: int
    policy_delay: int

    def updates_now(self, global_step: int, episode_length: int, episode_over: bool) -> int:
        """How many updates to run after the env step that made the run ``global_step`` steps long."""
        return 1 if global_step > self.start_steps else 0

    def policy_due(self, update: int, index: int) -> bool:
        """Whether the run's ``update``-th update, the ``index``-th of its round, also moves the actor and targets."""
        return update % self.policy_delay == 0


@dataclass(frozen=True)
class EpisodeBlock:
    start_steps: int
    policy_delay: int
    total_steps: int
    warmup_updates: bool

    def updates_now(self, global_step: int, episode_length: int, episode_over: bool) -> int:
        # The block also runs where the step budget cuts an episode: those steps are trained like any others.
        if not (episode_over or global_step == self.total_steps):
            return 0
        if self.warmup_updates:
            return episode_length
        return max(0, min(episode_length, global_step - self.start_steps))

    def policy_due(self, update: int, index: int) -> bool:
        return index % self.policy_delay == 0


def schedule_for(cfg: Config) -> PerStep | EpisodeBlock:
    """The schedule ``train.update_every`` names, with the run's warm-up, delay and budget."""
    a, t = cfg.agent, cfg.train
    if t.update_every == "step":
        return PerStep(a.start_steps, a.policy_delay)
    return EpisodeBlock(a.start_steps, a.policy_delay, t.total_steps, t.warmup_updates)
