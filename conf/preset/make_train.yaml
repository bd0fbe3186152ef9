# @package _global_
# `make train`: RCMAC on both sides in scenario A, sized for about 12 minutes of training
# on a 2-core CPU, then 500 test episodes. The evidence behind each value: docs/training.md.
defaults:
  - override /scenario: a
  - override /algo: rcmac

env:
  num_envs: 32
train:
  episodes: 100000        # the wall-time budget below ends the run
  max_minutes: 12
  steps_per_batch: 8
  updates_per_batch: 8    # one update per group per env step (per 32 frames)
  batch_size: 256
  buffer_size: 100000
algo:
  hunters:
    num_cells: [128, 128]
  evader:
    num_cells: [128, 128]
eval:
  episodes: 500
