# @package _global_
# The seed study's loop: an episode's updates in one block at its end, a time-limit cut stored as terminal
# (gym < 0.26's `done`), and a warm-up of the untrained policy plus exploration noise. See docs/study.md.
train:
  update_every: episode
  truncation_as_terminal: true
  warmup: policy
