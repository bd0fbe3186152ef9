# RCMAC as the training recipe runs it (docs/algorithm.md#fixed-opponent): the critic's
# target bootstrapped on the others' actual next actions instead of rho's draw, and the
# actor's loss scored at the others' actual actions (in self-play the hunters then caught the
# potential-field evader in 92% of games where they had caught it in 11%,
# docs/training.md#recipe-results); rewards x 0.05
# for an l2 critic, with alpha and beta scaled alike (the paper's beta 1 at the paper's reward
# size is 0.05 here; docs/training.md#reward-scale).
defaults:
  - rcmac
  - _self_
target_other_action: buffer
actor_other_action: buffer  # J_pi scored at the others' actual actions (docs/algorithm.md#actor-other-action)
loss_function: l2
reward_scale: 0.05
alpha_init: 0.01
beta: 0.05
