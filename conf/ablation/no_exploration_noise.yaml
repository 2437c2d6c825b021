# @package _global_
# Under protocol=seed_study (train.warmup=policy) the warm-up is the pure policy too: no exploration at all.
# (The description stays as it is: it is part of a run's stored config, and a changed one refuses to resume.)
name: no_exploration_noise
description: "No exploration noise after the random warm-up: the policy acts deterministically"
agent:
  exploration_noise: 0.0
