# @package _global_
name: policy_delay_3
description: "A longer delay: the actor and the targets move every third critic update (d = 3)"
agent:
  policy_delay: 3
