# td3lab-train's config: the schema (src/td3lab/config.py) holds every default;
# the groups below only override it. Run `td3lab-train --help` for each field's meaning.
defaults:
  - td3lab_schema            # the structured config: types and defaults of every field
  - env: bipedal_walker      # the environment: bipedal_walker | pendulum | half_cheetah | hopper | walker2d | ant (or env.id=<any Box-action id>)
  - ablation: baseline       # which part of TD3 to switch off: conf/ablation/*.yaml
  - protocol: per_step       # the training loop: per_step (td3lab's) | seed_study (the seed study's) | td3_paper (the TD3 paper's 2018 code)
  - override hydra/help: td3lab
  - override hydra/job_logging: stdout   # td3lab writes its own logs; no Hydra log file in the run dir
  - _self_

hydra:
  run:
    dir: runs/${study}/${name}/seed_${seed}
  sweep:
    dir: runs/${study}
    # One run dir a configuration: the name, then every other key given on the command line (sorted,
    # key=value,...; empty when there is none), then the seed. Keys that do not change what is computed
    # are left out, so a study resumes into the same dirs whatever threads or checkpoint schedule it uses.
    subdir: ${name}/${hydra.job.override_dirname}/seed_${seed}
  # td3lab writes .hydra/ itself once the config is validated, so a rejected launch changes nothing.
  output_subdir: null
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys: [seed, ablation, sweep, name, description, study, device, threads, flush_denormal,
                       train.progress_every_s, train.checkpoint_every, train.keep_buffer, train.time_phases,
                       train.tensorboard, train.wandb,
                       train.snapshot_after_episode, train.snapshot_every_episodes]
  callbacks:
    td3lab_sweep_report:   # a multirun ends with a table of every run, and fails if any run failed
      _target_: td3lab.sweep.SweepReport
