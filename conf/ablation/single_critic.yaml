# @package _global_
name: single_critic
description: "No clipped double Q: one critic, and the target uses its value alone"
agent:
  twin_critics: false
