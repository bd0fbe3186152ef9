# The batched game (docs/game.md). Units: metres, seconds, radians.
num_envs: 64          # games simulated at once
device: cpu           # or cuda
compile_step: false   # torch.compile the step's tensor maths (fast at large num_envs)
game:
  box: [500.0, 500.0, 200.0]        # x, y, z extent (m)
  target: [100.0, 502.0, 175.0]     # the evader's escape target T (m)
  escape_radius: 5.0                # escape within this of T (m)
  dt: 1.0                           # time step (s)
  du_max: 0.5                       # forward-speed change per step at action 1 (m/s)
  dw_max: 0.3                       # vertical-speed change per step at action 1 (m/s)
  dpsi_max: 0.5235987755982988      # heading change per step at action 1 (rad, pi/6)
  w_max: 1.0                        # vertical-speed limit (m/s)
  max_steps: 1024                   # steps before a timeout
  capture_rule: paper               # paper (three criteria) | contact
  capture_centroid_radius: 5.0      # criterion 1 (m)
  capture_ring_radius: 10.0         # criterion 2 (m)
  capture_contact_radius: 1.0       # criterion 3, closest approach (m)
  collision_radius: 1.0             # hunter-hunter collision (m)
  observe_velocity: false           # observations also hold the others' relative velocity
  observe_turn_rate: false          # ... and their turn rates (the last step's heading change)
  near_field_radius: null           # ... and min(d, R) / R to each other agent (m)
  near_field_vector: false          # ... and the vector to it, d_vec / max(d, R)
  body_frame: false                 # bearings and velocities from the agent's own heading
  state_relative: false             # the global state also holds each hunter's view of the evader
  shield_radius: 0.0                # the hunters' separation shield acts on a pair this close (m;
                                    # 0 = off, docs/game.md#shield)
  shield_push_radius: 4.0           # ... and pushes it apart with a push of this radius (m)
  shield_lookahead: 2.0             # ... looking this far ahead for a pair's closest approach (s)
  shield_gain: 2.0                  # ... this hard against the hunter's own direction
  shield_right_of_way: false        # ... except the hunter nearest the evader, which keeps its
                                    # action while the others give way (docs/game.md#right-of-way)
reward:
  encircle_radius: 10.0
  encircle_reward: 1.0
  holding_far: 15.0
  holding_near: 10.0
  holding_mid_penalty: -0.5
  holding_near_penalty: -1.0
  detect_radius: .inf               # the paper's preset is 20
  hunting_closer: 2.0
  hunting_team_closer: 1.0
  hunting_farther: -1.0
  finish_capture: 100.0
  finish_fail: -100.0
  evading_closer: 2.0
  evading_farther: -1.0
  # outcome and potential-based terms (docs/game.md#shaped-rewards); used by +preset=hunt
  shaping_gamma: 0.99               # gamma of F = gamma Phi(s') - Phi(s): the learners' own
  shaping_terminal_zero: true       # Phi = 0 at the end of a game (the invariant form)
  closing_gain: 1.0                 # hunters: Phi = -gain * D / closing_scale
  closing_scale: 10.0               # metres per unit of potential
  closing_own: 1.0                  # D = own d_i + centroid |c - e| + farthest max_j d_j
  closing_centroid: 0.0
  closing_farthest: 0.0
  intercept_gain: 1.0               # hunters' intercepting term: Phi = -gain * ZEM / closing_scale
  intercept_horizon: 60.0           # s: how far ahead the zero-effort miss (ZEM) looks
  intercept_log_scale: null         # rho (m): Phi = -gain * log(1 + ZEM / rho) instead
  escaping_gain: 1.0                # evader: Phi = -gain * |e - T| / closing_scale
  separation_radius: 3.0            # separation term: another hunter this close (m)
  separation_penalty: -1.0
  evader_captured: -100.0           # the evader's outcome term
  evader_escaped: 100.0
  evader_timeout: 50.0
  evader_collision: 100.0
  hunter_terms: {encircle: 1.0, holding: 1.0, hunting: 1.0, finish: 1.0}
  evader_terms: {evading: 1.0, opposed: 1.0}
