# @package _global_
# The hunters keep what the fixed-opponent panel has seen them do (docs/training.md#anchor,
# measured: #anchor-results): their actor is pulled back towards their best policy by the
# panel once a panel has fallen more than 0.05 below it, and held there to the end (it
# still follows every new best), with the hunters' entropy target at -9 (-3 per action
# component), the pair measured together. Part of `make train` until `multistep` took its
# place (docs/training.md#multistep-15).
train:
  anchor:
    hunters: {weight: 10.0, margin: 0.05, hold: true}
algo:
  hunters:
    target_entropy: -9.0
