# @package _global_
# The training recipe (docs/training.md#the-recipe): an outcome reward with potential-based
# shaping (distance and zero-effort miss), gamma 0.99, no gradient clipping, rewards scaled
# by 0.05 for an l2 critic, body-frame observations with the others' velocities and a 5 m
# near field (and the critics' state with each hunter's view of the evader),
# jittered training starts, the hunters learning alone for the first half, opponents drawn
# per game from the current learner, past snapshots and scripted players, and the
# fixed-opponent panel during and after training.
# Compose with a scenario and algorithm: rcmac-train +preset=hunt scenario=a algo=masac
env:
  game:
    observe_velocity: true
    body_frame: true         # bearings and velocities from the agent's own heading
    near_field_radius: 5.0   # the last metres, where contact (1 m) is decided, at 0.2 per m
    near_field_vector: true  # ... and where a near miss passes (above, beside), at 0.2 per m
    state_relative: true     # the critics' state holds each hunter's view of the evader
  reward:
    shaping_gamma: 0.99
    closing_gain: 5.0      # 0.5 per metre: the closing term that taught MASAC to capture
    intercept_gain: 5.0    # 0.5 per metre of zero-effort miss
    escaping_gain: 5.0
    # Hydra merges these maps into env/default's, so the paper's terms are switched off by
    # name (weight 0 drops a term); a map here cannot remove them
    hunter_terms: {encircle: 0.0, holding: 0.0, hunting: 0.0, closing: 1.0, intercepting: 1.0,
                   separation: 1.0, finish: 1.0}
    evader_terms: {evading: 0.0, opposed: 0.0, escaping: 1.0, outcome: 1.0}
scenario:
  start_jitter: 30.0
algo:
  # rewards x 0.05 (the +-100 outcomes become +-5) with an l2 critic: the critic learns the
  # mean of its target, captures included; alpha (and RCMAC's beta, conf/agent/rcmac_hunt)
  # scaled with the rewards (docs/training.md#reward-scale)
  hunters:
    gamma: 0.99
    grad_clip: null
    loss_function: l2
    reward_scale: 0.05
    alpha_init: 0.01
  evader:
    gamma: 0.99
    grad_clip: null
    loss_function: l2
    reward_scale: 0.05
    alpha_init: 0.01
train:
  # the hunters learn alone for the first half, against the evader's untrained policy (40%),
  # its snapshots (10%) and scripted evaders (50%); then both teams learn
  learn_from: {evader: 0.5}
  play:
    hunters: {current: 0.8, pool: 0.1, scripted: {intercept: 0.05, pursuit: 0.05}}
    evader: {current: 0.4, pool: 0.1, scripted: {straight: 0.2, potential: 0.2, evasive: 0.1}}
  snapshot_every_min: 1.0
  pool_size: 10
  panel_every_min: 2.0
  panel_episodes: 50
eval:
  start_jitter: 0.0
  panel: true
