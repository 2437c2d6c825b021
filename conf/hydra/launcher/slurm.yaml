# A study on a Slurm cluster: hydra/launcher=slurm (+ hydra.launcher.partition=<yours>).
# One task of one CPU a run; a run that hits the time limit is requeued and resumes from its
# checkpoints/latest.pt, up to max_num_timeout times (a 1M-step run is several hours on one core).
# td3lab's subclass of Hydra's submitit launcher (src/hydra_plugins/td3lab_launchers/slurm_launcher.py) submits
# alike and waits on every job with scontrol: a job that dies without a result fails the sweep instead of hanging it.
defaults:
  - submitit_slurm

_target_: hydra_plugins.td3lab_launchers.slurm_launcher.SlurmLauncher
nodes: 1
tasks_per_node: 1
cpus_per_task: 1
mem_gb: 4
timeout_min: 240
max_num_timeout: 20
array_parallelism: 64
# Slurm signals the job (USR2) this long before its time limit: td3lab finishes the episode (at most 1,600
# steps, a few minutes at worst), checkpoints, and hands over to submitit, which requeues the job.
signal_delay_s: 300
