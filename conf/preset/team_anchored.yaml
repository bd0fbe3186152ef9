# @package _global_
# The recipe for the team scenarios B and C (docs/training.md#right-of-way-results): the
# hunters a residual on the scripted intercept (+preset=team_residual) whose correction is
# pulled towards 0 by the intercept as guide (+preset=guided: weight 10 falling to 2 at half
# the budget), behind the separation shield with the right of way for the hunter nearest the
# evader (docs/game.md#right-of-way).
# rcmac-train '+preset=[make_train,hunt,evader_guided,team_anchored]' algo=rcmac_hunt \
#     scenario=b train.max_frames=600000        # C: scenario=c train.max_frames=400000
defaults:
  - team_residual
  - guided
env:
  game:
    shield_right_of_way: true
