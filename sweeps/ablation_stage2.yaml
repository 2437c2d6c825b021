# The study's Stage 2 (issue 11): the baseline's three Stage-1 seeds extended from 300k to 1M steps, in their
# own run dirs runs/ablation/baseline/seed_<k> (their final checkpoints kept the replay buffer, so each run goes
# on as if it had had the 1M budget from the start). Ship them apart from Stage 1's 300k runs (make ship-stage2).
# td3lab-train +sweep=ablation_stage2     (make study-stage2)
defaults:
  - override /hydra/launcher: local
study: ablation
train:
  total_steps: 1000000
  checkpoint_every: 25000
  keep_buffer: true  # the 1M checkpoint keeps its buffer too (about 215 MB), so a run can go further again
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      ablation: baseline
      seed: range(3)
