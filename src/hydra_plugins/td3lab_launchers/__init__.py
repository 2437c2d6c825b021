"""td3lab's Hydra launchers for clusters: ``hydra/launcher=slurm`` (submitit) and ``hydra/launcher=ray``."""
