# @package _global_
# For the team scenarios B and C (docs/training.md#residual-results): the hunters' separation
# shield (docs/game.md#shield) and the hunters' learner as a correction of the scripted
# intercept hunters (algo.hunters.residual, docs/training.md#residual) in place of the
# guide of +preset=team (a residual learner does not imitate).
# rcmac-train '+preset=[make_train,hunt,evader_guided,team_residual]' algo=rcmac_hunt scenario=b
env:
  game:
    shield_radius: 2.0
algo:
  hunters:
    residual: intercept
