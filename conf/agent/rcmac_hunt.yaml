# RCMAC as the training recipe runs it (docs/algorithm.md#fixed-opponent): the critic
# regressed with Huber (smooth_l1, as MASAC's SACLoss) and its target bootstrapped on the
# others' actual next actions instead of rho's draw.
defaults:
  - rcmac
  - _self_
loss_function: smooth_l1
target_other_action: buffer
