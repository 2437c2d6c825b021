# The TD3 paper's own ablation (Fujimoto et al. 2018, its Table 2: each trick removed alone, and DDPG with TD3's
# networks), asked of Stage 1's per-step runs on BipedalWalker-v3: the two rows td3lab adds (single_critic,
# ddpg_like) run with Stage 1's settings into the same study (make study-td3paper), so every row is compared
# with the same baseline. Clipped double Q exists to stop the critic's overestimation: the rows without it are
# also checked for a higher value bias (the critic's estimate minus the return obtained).
title: Which part of TD3 matters here
source: the TD3 paper
studies: [ablation]
env: BipedalWalker-v3
outcomes:
  walk_return: 200
claims:
  - configuration: single_critic
    words: without clipped double Q (one critic), TD3 learns worse and its critic overestimates
    checks:
      - {label: still learns, measure: eval_reached, threshold: 0, holds: majority}
      - {label: lower final score, measure: final_vs_baseline, direction: lower}
      - {label: overestimates, measure: value_bias_vs_baseline, direction: higher}
  - configuration: policy_delay_1
    words: without delayed policy updates, TD3 learns worse
    checks:
      - {label: still learns, measure: eval_reached, threshold: 0, holds: majority}
      - {label: lower final score, measure: final_vs_baseline, direction: lower}
  - configuration: no_target_noise
    words: without target policy smoothing, TD3 learns worse
    checks:
      - {label: still learns, measure: eval_reached, threshold: 0, holds: majority}
      - {label: lower final score, measure: final_vs_baseline, direction: lower}
  - configuration: ddpg_like
    words: without all three (DDPG with TD3's networks), learning is worst and the critic overestimates
    checks:
      - {label: still learns, measure: eval_reached, threshold: 0, holds: majority}
      - {label: lower final score, measure: final_vs_baseline, direction: lower}
      - {label: overestimates, measure: value_bias_vs_baseline, direction: higher}
