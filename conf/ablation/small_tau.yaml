# @package _global_
name: small_tau
description: "Ten times softer target updates: tau 0.0005 instead of 0.005"
agent:
  tau: 0.0005
