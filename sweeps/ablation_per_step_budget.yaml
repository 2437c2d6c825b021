# Stage 5, priority 3 (issue 48): td3lab's loop (protocol=per_step) at the seed study's budget, 1,000 training
# episodes past the "by episode 850" its claims are read at, 1.6M env steps as a cap, in a study of its own, so that a
# "never" of td3lab's loop can be read at the horizon (small_tau's stopped at 774-923 episodes in Stage 1's 300k).
# Checkpointed every 25k steps, the buffer kept so that a finished run can be extended. The configurations and seeds
# come from the command line (make study-stage5-per-step):
#   td3lab-train +sweep=ablation_per_step_budget ablation=small_tau seed=0,1
defaults:
  - override /hydra/launcher: local
  - override /protocol: per_step
study: ablation_per_step_budget
train:
  total_steps: 1600000
  total_episodes: 1000
  checkpoint_every: 25000
  keep_buffer: true
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      ablation: small_tau
      seed: range(3)
