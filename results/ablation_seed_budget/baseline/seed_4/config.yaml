name: baseline
description: 'TD3 as in the paper: twin critics, policy delay 2, target smoothing
  N(0, 0.2) clipped to 0.5'
study: ablation_seed_budget
seed: 4
device: cpu
threads: 1
flush_denormal: true
agent:
  hidden_sizes:
  - 400
  - 300
  actor_lr: 0.001
  critic_lr: 0.001
  batch_size: 100
  buffer_size: 1000000
  gamma: 0.99
  tau: 0.005
  policy_delay: 2
  target_policy_noise: 0.2
  target_noise_clip: 0.5
  exploration_noise: 0.1
  start_steps: 1000
  twin_critics: true
  impl: fast
env:
  id: BipedalWalker-v3
  solve_threshold: 300.0
  solve_window: 100
train:
  total_steps: 1600000
  total_episodes: 1000
  eval_every: 5000
  eval_episodes: 10
  checkpoint_every: 25000
  snapshot_after_episode: 300
  snapshot_every_episodes: 50
  keep_buffer: true
  log_losses_every: 1000
  progress_every_s: 30.0
  tensorboard: false
  wandb: false
  time_phases: false
  update_every: episode
  truncation_as_terminal: true
  warmup_updates: false
  warmup: policy
