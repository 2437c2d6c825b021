# td3lab's TD3 beside the TD3 paper's own learning curves (make study-paper-tasks, td3lab paper): the baseline on
# HalfCheetah-v5 and Hopper-v5, 3 seeds x 300k steps, under the paper's loop (protocol=td3_paper) and, given
# protocol=per_step on the command line, under td3lab's; both into one study, told apart by their keys.
#   td3lab-train +sweep=td3_paper_tasks protocol=td3_paper
defaults:
  - override /hydra/launcher: local
study: td3_paper_tasks
train:
  total_steps: 300000
  checkpoint_every: 25000
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      ablation: baseline
      env: half_cheetah,hopper
      seed: range(3)
