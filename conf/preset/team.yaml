# @package _global_
# For the team scenarios B and C (docs/training.md#shield-results): the hunters' separation
# shield (docs/game.md#shield) and the guide of +preset=guided (the hunters imitate the
# scripted intercept, weight 10 falling to a floor of 2 at half the budget). One seed each,
# 30 minutes: in C the hunters caught their co-trained evader in 83.4% of test games and the
# potential-field evader in 55.6% (without both: 0% and 0%); in B 55.0% and 24.0% (3.6% and
# 2.0%). In A (one hunter) the shield does nothing and the guide holds the hunters back.
# rcmac-train '+preset=[make_train,hunt,team]' algo=rcmac_hunt scenario=c train.max_minutes=30
defaults:
  - guided
env:
  game:
    shield_radius: 2.0
