# The seed study's claims (docs/study.md), as data: `td3lab report` and `td3lab compare` check them on the runs of
# the studies listed here (Stage 1 per-step, Stage 3 under the seed study's loop, Stage 2 at 1M steps, Stage 4
# under the seed study's loop to its budget, Stage 5's per-step runs to that budget, and the attribution runs:
# td3lab's loop with one switch of the seed study's on, sweeps/attribution.yaml). The words are the study's; each verdict is computed from the checks below
# (their rules: src/td3lab/analysis/measures.py).
studies: [ablation, ablation_seed_study, ablation_1m, ablation_seed_budget, ablation_per_step_budget,
          attribution_warmup, attribution_update_every, attribution_truncation_as_terminal]
env: BipedalWalker-v3
# How a BipedalWalker-v3 episode ends, for the outcome fractions of summary_runs.csv. Reaching the end of the course
# terminates an episode with about 344 of forward reward, less the torque costs; a fall terminates it with -100 on
# top, so a fall returns at most about 244 less the same costs. A terminated episode at or above walk_return counts
# as a walk to the end, below it as a fall: Stage 1's terminated returns leave a gap between about 150 and 220.
outcomes:
  walk_return: 200
# "higher" or "lower" than the baseline needs this many runs of each: below it the interval is one point.
min_runs: 3
# The seed reads its claims over at least its baseline's "by episode 850": a "never" is confirmed only where every
# run trained past it and the same study's baseline (the positive control) rose on the same measure within it.
horizon: 850
control: baseline
claims:
  - configuration: baseline
    words: 301.9 average test score by episode ~850, every test episode above 300
    checks:
      - {label: average test score, measure: eval_reached, threshold: solved, by_episode: 850,
         holds: all}
      - {label: every test episode, measure: eval_reached, of: min, threshold: solved, by_episode: 850,
         holds: all}
      - {label: training average, measure: solved_in_training, by_episode: 850, holds: all}
  - configuration: no_target_noise
    words: never rises above 0 reward
    checks:  # the seed's Figure 2 (the evaluations) and Figure 1 (the 100-episode training average)
      - {label: evaluations, measure: eval_reached, threshold: 0, holds: none}
      - {label: training average, measure: train_reached, threshold: 0, holds: none}
  - configuration: no_exploration_noise
    words: never rises above 0
    checks:  # the seed's Figure 2 (the evaluations) and Figure 1 (the 100-episode training average)
      - {label: evaluations, measure: eval_reached, threshold: 0, holds: none}
      - {label: training average, measure: train_reached, threshold: 0, holds: none}
  - configuration: small_tau
    words: never rises above 0
    checks:  # the seed's Figure 2 (the evaluations) and Figure 1 (the 100-episode training average)
      - {label: evaluations, measure: eval_reached, threshold: 0, holds: none}
      - {label: training average, measure: train_reached, threshold: 0, holds: none}
  - configuration: policy_delay_1
    words: learns, at times faster; test score slightly higher but with several dips
    checks:
      - {label: learns, measure: eval_reached, threshold: 0, holds: majority}
      - {label: at times faster, measure: earlier_than_baseline, threshold: 0, holds: any}
      - {label: slightly higher, measure: final_vs_baseline, direction: higher}
      - {label: several dips, measure: dips_vs_baseline, direction: more}
  - configuration: policy_delay_3
    words: learns; several dips in testing
    checks:
      - {label: learns, measure: eval_reached, threshold: 0, holds: majority}
      - {label: several dips, measure: dips_vs_baseline, direction: more}
