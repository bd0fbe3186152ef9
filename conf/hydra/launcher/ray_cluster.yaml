# Runs each job of a --multirun sweep as a Ray task (needs `pip install -e '.[ray]'`).
# Locally this starts a Ray instance on this machine; to use a running cluster, set
# hydra.launcher.ray.init.address=auto (or ray://HEAD:10001).
#   rcmac-train --multirun hydra/launcher=ray_cluster seed=0,1,2
defaults:
  - ray

ray:
  init:
    address: null
    num_cpus: null
  remote:
    num_cpus: 1
