# A study on a running Ray cluster: hydra/launcher=ray (pip install -e '.[ray]'). One Ray task of one CPU a run
# (src/hydra_plugins/td3lab_launchers/ray_launcher.py). address: auto finds the cluster this machine belongs to
# (or RAY_ADDRESS); hydra.launcher.address=HOST:PORT names one. A run's task is not retried by Ray: a run killed
# mid-run fails the sweep, and the same command resumes it from its checkpoint.
_target_: hydra_plugins.td3lab_launchers.ray_launcher.RayLauncher
address: auto
num_cpus: 1
max_retries: 0
# Any other keyword of ray.init, e.g. hydra.launcher.init.namespace=td3lab
init: {}
