# The study's six configurations on Pendulum-v1, 2 seeds: TD3 learns it in about 15k steps, so the
# curves and the gaps between ablations mean something; evaluated every 500 steps, so the final score
# (the mean of the last <=10 evaluations within the last 20% of steps) covers the last 3k steps, about 7 evaluations. About 6 minutes on 2 cores.
defaults:
  - override /env: pendulum
  - override /hydra/launcher: local
study: quick
train:
  total_steps: 15000
  eval_every: 500
  eval_episodes: 5
  checkpoint_every: 5000
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      ablation: baseline,no_target_noise,no_exploration_noise,small_tau,policy_delay_1,policy_delay_3
      seed: range(2)
