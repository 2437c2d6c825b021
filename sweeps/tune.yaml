# Tune one configuration: actor and critic learning rates and tau, log-uniform, 20 trials of Optuna's TPE
# (seeded), 2 at a time; the search lives in runs/tune_<name>/optuna.db, so the same command continues it.
# td3lab-train +sweep=tune ablation=no_target_noise train.total_steps=300000   (make the budget yours)
defaults:
  - override /hydra/sweeper: td3lab_optuna
  - override /hydra/launcher: local
study: tune_${name}
hydra:
  mode: MULTIRUN
  sweeper:
    n_trials: 20
    n_jobs: 2
    seed: 0
    study_name: ${name}
    params:
      agent.actor_lr: {low: 1.0e-4, high: 3.0e-3, log: true}
      agent.critic_lr: {low: 1.0e-4, high: 3.0e-3, log: true}
      agent.tau: {low: 1.0e-3, high: 2.0e-2, log: true}
