# @package _global_
# `make reproduce`: one cell of the paper's comparison (docs/results.md). Each run trains both
# groups for train.max_minutes of wall time on one CPU thread (two runs side by side on a
# 2-core machine), then plays 500 test episodes and 200 against each scripted opponent.
# The algorithm, scenario and seed come from the sweep (see the Makefile).
env:
  num_envs: 32
train:
  episodes: 1000000       # the wall-time budget ends the run
  max_minutes: 5
  steps_per_batch: 8
  updates_per_batch: 8
  batch_size: 256
  buffer_size: 100000
  num_threads: 1
  progress: false
algo:
  hunters:
    num_cells: [128, 128]
  evader:
    num_cells: [128, 128]
eval:
  episodes: 500
  trajectories: 4
  scripted_opponents: true
  scripted_episodes: 200
