# @package _global_
name: ddpg_like
description: "All three tricks removed: one critic, no delay, no target smoothing (DDPG with TD3's networks)"
agent:
  twin_critics: false
  policy_delay: 1
  target_policy_noise: 0.0
