# A study on this machine's cores: Hydra's joblib launcher (n_jobs runs at once, default all cores), whose every
# worker keeps a stop signal for its job (src/hydra_plugins/td3lab_launchers/joblib_launcher.py): a SIGTERM to the
# sweep's process group stops its runs checkpointed instead of breaking the pool.
defaults:
  - joblib

_target_: hydra_plugins.td3lab_launchers.joblib_launcher.JoblibLauncher
