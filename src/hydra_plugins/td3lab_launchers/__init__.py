"""td3lab's Hydra launchers: ``hydra/launcher=local`` (joblib, this machine's cores), ``hydra/launcher=slurm``
(submitit) and ``hydra/launcher=ray``."""
