# rcmac-train: competitive training of both groups (docs/algorithm.md#competitive-training).
# Compose with overrides, e.g.
#   rcmac-train scenario=c algo=rcmac seed=3 train.episodes=200 env.num_envs=64 logger=csv
defaults:
  - config_schema
  - env: default
  - scenario: a
  - algo: rcmac
  - train: default
  - logger: csv
  - _self_

seed: 0
device: cpu
run_dir: ${hydra:runtime.output_dir}

hydra:
  run:
    dir: runs/${now:%Y-%m-%d_%H-%M-%S}_${scenario.name}_${rcmac.pid:}
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
