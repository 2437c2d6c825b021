# A smoke run of the real study: the six configurations on BipedalWalker-v3, 2 seeds, 20k steps each.
defaults:
  - override /hydra/launcher: local
study: quick_walker
train:
  total_steps: 20000
  eval_every: 5000
  eval_episodes: 5
  checkpoint_every: 10000
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      ablation: baseline,no_target_noise,no_exploration_noise,small_tau,policy_delay_1,policy_delay_3
      seed: range(2)
