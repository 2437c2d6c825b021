# The TD3 paper's component ablation (its Table 2): each trick removed alone, and all three (DDPG-like).
defaults:
  - override /hydra/launcher: local
study: td3_paper
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      ablation: baseline,single_critic,no_target_noise,policy_delay_1,ddpg_like
      seed: range(5)
