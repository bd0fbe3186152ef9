# @package _global_
# The paper's Table 1: learning rate 3e-4 (all networks), gamma 0.97, minibatch 256,
# replay buffer 1024 transitions (as printed), 5000 training episodes, 500 test episodes,
# at most 1024 steps per episode. Everything else is ours (docs/training.md).
env:
  game:
    max_steps: 1024
train:
  episodes: 5000
  batch_size: 256
  buffer_size: 1024
  warmup_frames: 1024
algo:
  hunters:
    lr: 3.0e-4
    gamma: 0.97
  evader:
    lr: 3.0e-4
    gamma: 0.97
eval:
  episodes: 500
