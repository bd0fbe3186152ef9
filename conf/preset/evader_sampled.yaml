# @package _global_
# The evader's pull towards the evasive evader (`evader_guided`) scored on the actor's own
# draws (algo.evader.imitate_at=sample, docs/training.md#imitation) with an entropy target of
# -12 (-4 per action component), from `evader_precise`'s temperature of 0.001
# (docs/training.md#evader-draws-15). Scored at the actor's mean (the default), the pull
# leaves the draws wide: in four 15-minute runs on a slow day the sampled evader was caught
# by the intercept hunters in every game, its mean action in 0-58%. Scored on the draws,
# its panel games began to escape within one or two minutes of its learning. With -9, the
# target of `evader_precise`, SAC's entropy weight pushed the spread back up as the pull
# weakened. Part of `make train`:
#   its command: the Makefile's `train` target (docs/quickstart.md#train)
defaults:
  - evader_precise
algo:
  evader:
    imitate_at: sample
    target_entropy: -12.0
