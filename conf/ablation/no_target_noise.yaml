# @package _global_
name: no_target_noise
description: "No target policy smoothing: the target action is the target actor's, unperturbed"
agent:
  target_policy_noise: 0.0
