"""td3lab's Optuna sweeper for Hydra: ``hydra/sweeper=td3lab_optuna`` (Hydra finds plugins in ``hydra_plugins``)."""
