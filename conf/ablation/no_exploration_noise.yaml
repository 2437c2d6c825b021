# @package _global_
name: no_exploration_noise
description: "No exploration noise after the random warm-up: the policy acts deterministically"
agent:
  exploration_noise: 0.0
