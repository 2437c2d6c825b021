# The study's Stage 1 (issue 11): the six configurations x 3 seeds x 300k steps on BipedalWalker-v3, into
# runs/ablation/<name>/seed_<k> like the full study, checkpointed every 25k steps, the buffer kept so
# that a finished run can be extended (+sweep=ablation ablation=baseline seed='range(3)' runs them to 1M).
# td3lab-train +sweep=ablation_300k     (make study)
defaults:
  - override /hydra/launcher: local
study: ablation
train:
  total_steps: 300000
  checkpoint_every: 25000
  keep_buffer: true
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      ablation: baseline,no_target_noise,no_exploration_noise,small_tau,policy_delay_1,policy_delay_3
      seed: range(3)
