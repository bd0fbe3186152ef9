# @package _global_
# The team recipe for B and C with the hunters' samples held at the intercept
# (docs/training.md#low-entropy-results): +preset=team_anchored (the residual on the scripted
# intercept, pulled towards it, behind the shield with the right of way), the pull scored on
# the actor's own draws (algo.hunters.imitate_at=sample, docs/training.md#imitation) and an
# entropy target of -9 for the hunters (-3 per action component), so that SAC's entropy
# weight does not push back the spread the pull takes away. Measured with RCMAC (B and C); it composes
# for MASAC too. MADDPG's actor is deterministic: remove the two keys (~algo.hunters.imitate_at ~algo.hunters.target_entropy).
# rcmac-train '+preset=[make_train,hunt,evader_guided,team_sampled]' algo=rcmac_hunt \
#     scenario=b train.max_frames=480000        # C: scenario=c train.max_frames=400000
defaults:
  - team_anchored
algo:
  hunters:
    imitate_at: sample
    target_entropy: -9.0
