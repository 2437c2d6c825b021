# td3lab-train's config: the schema (src/td3lab/config.py) holds every default;
# the groups below only override it. Run `td3lab-train --help` for each field's meaning.
defaults:
  - td3lab_schema            # the structured config: types and defaults of every field
  - env: bipedal_walker      # the environment: bipedal_walker | pendulum (or env.id=<any Box-action id>)
  - ablation: baseline       # which part of TD3 to switch off: conf/ablation/*.yaml
  - override hydra/help: td3lab
  - override hydra/job_logging: stdout   # td3lab writes its own logs; no Hydra log file in the run dir
  - _self_

hydra:
  run:
    dir: runs/${study}/${name}/seed_${seed}
  sweep:
    dir: runs/${study}
    subdir: ${name}/seed_${seed}
  # td3lab writes .hydra/ itself once the config is validated, so a rejected launch changes nothing.
  output_subdir: null
  job:
    chdir: false
  callbacks:
    td3lab_sweep_report:   # a multirun ends with a table of every run, and fails if any run failed
      _target_: td3lab.sweep.SweepReport
