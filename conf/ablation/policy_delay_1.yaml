# @package _global_
name: policy_delay_1
description: "No delay: the actor and the targets move at every critic update (d = 1)"
agent:
  policy_delay: 1
