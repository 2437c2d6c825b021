# @package _global_
# The TD3 paper's own loop (Fujimoto et al. 2018, its 2018 code): every update of an episode in one block at its
# end, as many as the episode's steps, from the first episode on (the warm-up's included); a time-limit cut
# bootstrapped; uniformly random actions for the paper's start steps of the task (10,000 on HalfCheetah and Ant,
# 1,000 on the others). See docs/training.md.
train:
  update_every: episode
  warmup_updates: true
  truncation_as_terminal: false
  warmup: uniform
agent:
  start_steps: ${td3lab_paper_start_steps:${env.id}}
