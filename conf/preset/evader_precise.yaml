# @package _global_
# The evader's entropy target at -9 (-3 per action component), as the hunters' in
# `anchored`, reached from a temperature of 0.001 (docs/training.md#evader-precise,
# measured: #make-train-precise). At the default target (-3) the evader's heading action
# sits saturated (|loc| ~4 before the tanh) and SAC's entropy budget goes into its speed
# actions (a standard deviation of 0.76 on the surge change, whose mean is 0): sampled, its
# break turn was caught by the intercept hunters in every game while its mean action
# escaped; the noise was its actor's own, not its competitor model's
# (bench/noise_sources.py). From the recipe's temperature, 0.01, the entropy first reached
# -8 after 3.7-5.7 of the evader's 6 minutes of learning in `make train`; from 0.001, after
# 0.1-0.4. Part of `make train` through `evader_sampled`, which also scores the evader's
# pull on its draws and lowers the target to -12:
#   its command: the Makefile's `train` target (docs/quickstart.md#train)
algo:
  evader:
    target_entropy: -9.0
    alpha_init: 0.001
