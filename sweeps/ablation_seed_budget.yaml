# Stage 4: the seed study's loop (protocol=seed_study) at the seed study's budget: 1,000 training episodes, past the
# "by episode 850" its claims are read at, with 1.6M env steps as a cap; in a study of its own. Checkpointed every
# 25k steps, the buffer kept so that a finished run can be extended: by a sweep file of its own with a larger
# train.total_episodes (on the command line the key would land in the run dir's path: another run).
# The configurations and seeds come from the command line, in the order of priority (make study-stage4):
#   td3lab-train +sweep=ablation_seed_budget ablation=baseline,no_exploration_noise seed=0,1,2
defaults:
  - override /hydra/launcher: local
  - override /protocol: seed_study
study: ablation_seed_budget
train:
  total_steps: 1600000
  total_episodes: 1000
  checkpoint_every: 25000
  keep_buffer: true
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      ablation: baseline,no_exploration_noise
      seed: range(3)
