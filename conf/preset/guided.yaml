# @package _global_
# The hunters imitate the scripted intercept to the end of training (docs/training.md#imitation):
# the guide labels every state the hunters meet, and the actor's loss keeps a pull towards
# its action whose weight falls from 10 to a floor of 2 at half the budget. Without the floor
# the hunters of `make train` lost the potential-field evader late in training; with it they
# kept more of it in each of 3 seeds; with rcmac_hunt's actors scored at the others' actual
# actions (as now) it holds them back instead (49% and 40% against 92% without it), so it is
# not part of `make train` (docs/training.md#recipe-results):
# rcmac-train '+preset=[make_train,hunt,guided]' algo=rcmac_hunt
train:
  imitate:
    hunters: {policy: intercept, weight: 10.0, until: 0.5, floor: 2.0}
