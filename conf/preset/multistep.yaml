# @package _global_
# The hunters learn from 3-step returns and take 12 gradient steps a batch where the evader
# takes 8; the evader learns from 2-step returns (docs/training.md#n-step); the hunters'
# entropy target at -9 (-3 per action component), as in `anchored`, but no anchor
# (docs/training.md#multistep-15). In place of `anchored` in `make train`:
#   its command: the Makefile's `train` target (docs/quickstart.md#train)
train:
  group_updates: {hunters: 12}
algo:
  hunters:
    n_step: 3
    target_entropy: -9.0
  evader:
    n_step: 2
