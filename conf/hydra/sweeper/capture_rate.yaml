# Hyperparameter search with Optuna on the test capture rate (the value rcmac-train returns,
# read from the run's eval/summary.json). Each trial is a whole training run:
#   rcmac-train --multirun hydra/sweeper=capture_rate hydra.sweeper.n_trials=20 \
#       'algo.hunters.lr=tag(log, interval(1e-4, 3e-3))' 'train.updates_per_batch=range(4, 16, 4)'
# Search spaces can also go under `params:` here; see docs/training.md.
defaults:
  - optuna

direction: maximize
study_name: rcmac_capture_rate
storage: null
n_trials: 20
n_jobs: 1
sampler:
  seed: 0
params: {}
