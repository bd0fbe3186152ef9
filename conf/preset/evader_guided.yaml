# @package _global_
# The evader imitates the scripted evasive evader (docs/training.md#imitation): the guide
# labels every state the evader meets, and its actor's loss keeps a pull towards the guide's
# action, weight 10 falling to 5 over the whole budget (the evader learns in the second half
# of make train's budget only, at weights 7.5 -> 5). Part of `make train`
# (docs/training.md#recipe-results): with it the hunters of make train caught the
# potential-field evader at the end of training in 4 seeds of 4.
train:
  imitate:
    evader: {policy: evasive, weight: 10.0, until: 1.0, floor: 5.0}
