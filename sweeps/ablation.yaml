# The study: TD3 against its five ablations on BipedalWalker-v3, 5 seeds, 1M steps each.
# td3lab-train +sweep=ablation     (override anything: seed='range(10)' train.total_steps=300000)
defaults:
  - override /hydra/launcher: local
study: ablation
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      ablation: baseline,no_target_noise,no_exploration_noise,small_tau,policy_delay_1,policy_delay_3
      seed: range(5)
