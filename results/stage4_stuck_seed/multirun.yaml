hydra:
  run:
    dir: runs/${study}/${name}/seed_${seed}
  sweep:
    dir: runs/stuck_replay
    subdir: ${name}/${hydra.job.override_dirname}/seed_${seed}
  launcher:
    _target_: hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher
    n_jobs: -1
    backend: null
    prefer: processes
    require: null
    verbose: 0
    timeout: null
    pre_dispatch: 2*n_jobs
    batch_size: auto
    temp_folder: null
    max_nbytes: null
    mmap_mode: r
  sweeper:
    _target_: hydra._internal.core_plugins.basic_sweeper.BasicSweeper
    max_batch_size: null
    params:
      ablation: baseline,no_exploration_noise
      seed: range(3)
  help:
    app_name: td3lab-train
    header: 'td3lab-train: train TD3 (Fujimoto et al. 2018) or one of its ablations.

      Override any key as key=value; pick a group option as group=option.

      Examples: td3lab-train ablation=no_target_noise seed=3 | td3lab-train env=pendulum
      train.total_steps=20000

      '
    footer: 'Hydra''s own options: td3lab-train --hydra-help'
    template: "${hydra.help.header}\n== Config groups ==\n$APP_CONFIG_GROUPS\n== Fields\
      \ ==\n  name (set by its config group)\n      The ablation's name: its run directory\
      \ and its label in every figure legend.\n  description (set by its config group)\n\
      \      One line saying what the ablation changes.\n  study = $\\${env.id}\n\
      \      The study a run belongs to: the first level of its run directory (runs/<study>/<name>/seed_<seed>).\n\
      \  seed = 0\n      Seeds torch, numpy, exploration and every env reset.\n  device\
      \ = cpu\n      Torch device: cpu, or cuda / cuda:N when present.\n  threads\
      \ = 1\n      Torch intra-op threads of this run (one per run keeps parallel\
      \ runs from oversubscribing cores).\n  flush_denormal = True\n      Flush denormal\
      \ floats (below 1.2e-38) to zero on the CPU: Adam's moments of dead units decay\
      \ into that\n    range, where every operation on them is ~15x slower (the fused\
      \ Adam step, 0.2 ms -> 3-4 ms).\nagent: TD3's hyperparameters (Fujimoto et al.\
      \ 2018, Table 3).\n  agent.hidden_sizes = [400, 300]\n      Widths of the hidden\
      \ ReLU layers of the actor and of each critic.\n  agent.actor_lr = 0.001\n \
      \     Adam learning rate of the actor.\n  agent.critic_lr = 0.001\n      Adam\
      \ learning rate of the critic(s).\n  agent.batch_size = 100\n      Transitions\
      \ per gradient step, sampled uniformly from the replay buffer.\n  agent.buffer_size\
      \ = 1000000\n      Replay buffer capacity (transitions); the oldest are overwritten\
      \ first.\n  agent.gamma = 0.99\n      Discount factor, in [0, 1).\n  agent.tau\
      \ = 0.005\n      Polyak rate: target <- tau * online + (1 - tau) * target, in\
      \ (0, 1].\n  agent.policy_delay = 2\n      d: the actor and all target networks\
      \ are updated once every d critic updates.\n  agent.target_policy_noise = 0.2\n\
      \      Std of the noise added to the target actor's action (fraction of the\
      \ action half-range); 0: no smoothing.\n  agent.target_noise_clip = 0.5\n  \
      \    The target smoothing noise is clipped to +-this (fraction of the action\
      \ half-range).\n  agent.exploration_noise = 0.1\n      Std of the Gaussian noise\
      \ added to the actor's action when acting (fraction of the action half-range).\n\
      \  agent.start_steps = 1000\n      Warm-up env steps before the first update\
      \ (steps); what acts during them is train.warmup.\n  agent.twin_critics = True\n\
      \      Clipped double Q: two critics and min(Q1', Q2') in the target; false\
      \ is a single critic.\n  agent.impl = fast\n      Which update trains: fast\
      \ (td3_fast.FastTD3, hand-written passes, the same numbers) or autograd (td3.TD3,\n\
      \    the readable one). A switch the fast update does not implement, away from\
      \ its default, needs autograd: the\n    run is refused in one line naming it,\
      \ never trained without it.\nenv: The gymnasium environment: any registered\
      \ id with a bounded Box action space.\n  env.id (set by its config group)\n\
      \      gymnasium environment id, e.g. BipedalWalker-v3.\n  env.solve_threshold\
      \ = $\\${td3lab_reward_threshold:$\\${env.id}}\n      Return that counts as\
      \ solved (null: no solved bookkeeping). By default gymnasium's reward_threshold\
      \ of\n    env.id (300 for BipedalWalker-v3, 200 for LunarLanderContinuous-v3),\
      \ null where gymnasium sets none.\n  env.solve_window = 100\n      Episodes\
      \ in the moving average of training returns that must reach solve_threshold\
      \ (episodes).\ntrain: The schedule of a run.\n  train.total_steps = 1000000\n\
      \      Environment steps to train for (steps); with train.total_episodes, a\
      \ cap: the run stops at whichever\n    budget it reaches first.\n  train.total_episodes\
      \ = None\n      Training episodes to train for (episodes): the run stops at\
      \ the end of this episode, or at\n    train.total_steps if that comes first\
      \ (under train.update_every=episode, after the episode's block).\n    null:\
      \ no episode budget. A budget like total_steps: a larger one extends a completed\
      \ run.\n  train.eval_every = 5000\n      Deterministic evaluation every this\
      \ many env steps, and once at the end (steps).\n  train.eval_episodes = 10\n\
      \      Episodes per evaluation, each reset from a fixed seed sequence (episodes).\n\
      \  train.checkpoint_every = 50000\n      Save the full resumable state at the\
      \ first episode end after every this many env steps (steps).\n  train.snapshot_after_episode\
      \ = 300\n      Policy snapshots start after this many training episodes (episodes).\n\
      \  train.snapshot_every_episodes = 50\n      Then one policy snapshot every\
      \ this many training episodes (episodes).\n  train.keep_buffer = False\n   \
      \   Keep the replay buffer in the final checkpoint (about 200 bytes a step on\
      \ disk), so a completed run can be\n    extended: the same command with a larger\
      \ train.total_steps continues it.\n  train.log_losses_every = 1000\n      One\
      \ losses.csv row, the mean over the window, every this many gradient updates\
      \ (updates).\n  train.progress_every_s = 30.0\n      Seconds between plain status\
      \ lines when stderr is not a terminal (seconds).\n  train.tensorboard = False\n\
      \      Also write every CSV row into TensorBoard event files in the run dir\
      \ (needs the tensorboard extra); the\n    CSVs stay the source of truth.\n \
      \ train.wandb = False\n      Also mirror every CSV row and the resolved config\
      \ into a Weights & Biases run (needs the wandb extra):\n    offline into <run\
      \ dir>/wandb unless you are logged in (or WANDB_MODE says otherwise); project\
      \ td3lab-<study>,\n    group the configuration's name; a resume continues the\
      \ same W&B run.\n  train.time_phases = False\n      Time each phase of the loop\
      \ (acting, env step, buffer, update, logging, ...) into phase_times.json.\n\
      \  train.update_every = step\n      When TD3 updates. step: one update after\
      \ every env step past the warm-up (sfujim's current code, SB3,\n    CleanRL).\
      \ episode: none during an episode, then one block of as many updates as the\
      \ episode had steps past\n    the warm-up, the policy delay counted from the\
      \ block's start (i % d == 0), as in the seed study (the TD3 paper's\n    2018\
      \ code also trained at each episode's end). Both make the same number of updates\
      \ over a run\n    (total_steps - start_steps).\n  train.truncation_as_terminal\
      \ = False\n      Store a time-limit cut (truncated) as terminal, never bootstrapped:\
      \ what code that stores gym < 0.26's\n    `done` did (the seed study's). false:\
      \ only termination stops the target, as TD3 defines it.\n  train.warmup_updates\
      \ = False\n      Under train.update_every=episode: an episode's block is as\
      \ many updates as all its steps, the warm-up's\n    included, from the first\
      \ episode's end on (the TD3 paper's 2018 code); false: only its steps past the\
      \ warm-up\n    (the seed study's reading), so that both schedules make total_steps\
      \ - start_steps updates. Refused with\n    train.update_every=step, where it\
      \ would do nothing.\n  train.warmup = uniform\n      What acts during the agent.start_steps\
      \ warm-up. uniform: uniformly random actions (sfujim's code).\n    policy: the\
      \ untrained policy plus the exploration noise (the seed study's), the pure policy\
      \ when\n    agent.exploration_noise is 0.\n\n== Composed config ==\n$CONFIG\n\
      ${hydra.help.footer}\n"
  hydra_help:
    template: 'Hydra (${hydra.runtime.version})

      See https://hydra.cc for more info.


      == Flags ==

      $FLAGS_HELP


      == Configuration groups ==

      Compose your configuration from those groups (For example, append hydra/job_logging=disabled
      to command line)


      $HYDRA_CONFIG_GROUPS


      Use ''--cfg hydra'' to Show the Hydra config.

      '
    hydra_help: ???
  hydra_logging:
    version: 1
    formatters:
      simple:
        format: '[%(asctime)s][HYDRA] %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
    root:
      level: INFO
      handlers:
      - console
    loggers:
      logging_example:
        level: DEBUG
    disable_existing_loggers: false
  job_logging:
    version: 1
    formatters:
      simple:
        format: '%(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
    root:
      level: INFO
      handlers:
      - console
    disable_existing_loggers: false
  env: {}
  mode: MULTIRUN
  searchpath: []
  callbacks:
    td3lab_sweep_report:
      _target_: td3lab.sweep.SweepReport
  output_subdir: null
  overrides:
    hydra:
    - hydra.sweep.dir=runs/stuck_replay
    task:
    - +sweep=ablation_seed_budget
    - ablation=no_exploration_noise
    - seed=2
    - train.total_steps=20000
    - train.snapshot_after_episode=0
    - train.snapshot_every_episodes=1
  job:
    name: cli
    chdir: false
    override_dirname: train.total_steps=20000
    id: ???
    num: ???
    config_name: config
    env_set: {}
    env_copy: []
    config:
      override_dirname:
        kv_sep: '='
        item_sep: ','
        exclude_keys:
        - seed
        - ablation
        - sweep
        - name
        - description
        - study
        - device
        - threads
        - flush_denormal
        - train.progress_every_s
        - train.checkpoint_every
        - train.keep_buffer
        - train.time_phases
        - train.tensorboard
        - train.wandb
        - train.snapshot_after_episode
        - train.snapshot_every_episodes
  runtime:
    version: 1.3.8
    version_base: '1.3'
    cwd: /work/stage4
    config_sources:
    - path: hydra.conf
      schema: pkg
      provider: hydra
    - path: /work/stage4/conf
      schema: file
      provider: main
    - path: ''
      schema: structured
      provider: schema
    output_dir: ???
    choices:
      sweep: ablation_seed_budget
      protocol: seed_study
      ablation: no_exploration_noise
      env: bipedal_walker
      hydra/env: default
      hydra/callbacks: null
      hydra/job_logging: stdout
      hydra/hydra_logging: default
      hydra/hydra_help: default
      hydra/help: td3lab
      hydra/sweeper: basic
      hydra/launcher: joblib
      hydra/output: default
  verbose: false
name: no_exploration_noise
description: 'No exploration noise after the random warm-up: the policy acts deterministically'
study: ablation_seed_budget
seed: 2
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
  exploration_noise: 0.0
  start_steps: 1000
  twin_critics: true
  impl: fast
env:
  id: BipedalWalker-v3
  solve_threshold: ${td3lab_reward_threshold:${env.id}}
  solve_window: 100
train:
  total_steps: 20000
  total_episodes: 1000
  eval_every: 5000
  eval_episodes: 10
  checkpoint_every: 25000
  snapshot_after_episode: 0
  snapshot_every_episodes: 1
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
