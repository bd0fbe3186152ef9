# @package _global_
# `make train`'s size: RCMAC on both sides in scenario A, about 12 minutes of training on a
# 2-core CPU, then 500 test episodes against the co-trained opponent and the
# fixed-opponent panel. Alone it keeps the paper's rewards and observations; `make train`
# composes it with the recipe and 15 minutes (the Makefile's `train` target,
# docs/quickstart.md#train). The evidence behind each value: docs/training.md.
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
  panel_every_min: 2.0    # the fixed-opponent panel during training: checkpoints/best.pt
algo:
  hunters:
    num_cells: [128, 128]
  evader:
    num_cells: [128, 128]
eval:
  episodes: 500
  panel: true             # final.pt and best.pt against every scripted opponent, 500 games
  scripted_episodes: 500  # per cell, at the fixed start and at 10 m jitter
  # ... and with the policies' mean actions at 10 m jitter, as the scripted baselines are
  # measured (docs/training.md#mean-action): final_mean and best_mean in eval/panel.json
  panel_mean_jitter: 10.0
