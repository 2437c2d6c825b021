# Issue 17's attribution: the configurations whose verdict flips between td3lab's per-step loop (Stage 1) and the
# seed study's (Stage 3), run under td3lab's loop with one of the seed loop's three switches on at a time, so that
# the switch that turns the verdict shows. Stage 1's settings otherwise (300k steps, seeds as Stage 1's). Give the
# switch and its own study on the command line, one study a switch (make study-attribution runs all three):
#   td3lab-train +sweep=attribution study=attribution_warmup train.warmup=policy
#   td3lab-train +sweep=attribution study=attribution_update_every train.update_every=episode
#   td3lab-train +sweep=attribution study=attribution_truncation_as_terminal train.truncation_as_terminal=true
# Each study is compared with both loops by `make report-attribution` (results/attribution/loops.md).
defaults:
  - override /hydra/launcher: local
study: attribution  # the make target gives each switch its own; never Stage 1's dirs
train:
  total_steps: 300000
  checkpoint_every: 25000
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      ablation: no_exploration_noise,small_tau
      seed: range(3)
