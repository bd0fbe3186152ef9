seed: 2
device: cpu
run_dir: /work/main/results/comparison/c/masac/seed2
resume: null
env:
  num_envs: 32
  device: cpu
  compile_step: false
  game:
    box:
    - 500.0
    - 500.0
    - 200.0
    target:
    - 100.0
    - 502.0
    - 175.0
    escape_radius: 5.0
    dt: 1.0
    du_max: 0.5
    dw_max: 0.3
    dpsi_max: 0.5235987755982988
    w_max: 1.0
    max_steps: 1024
    capture_rule: paper
    capture_centroid_radius: 5.0
    capture_ring_radius: 10.0
    capture_contact_radius: 1.0
    collision_radius: 1.0
    observe_velocity: true
    observe_turn_rate: false
    near_field_radius: 5.0
    near_field_vector: true
    body_frame: true
    state_relative: true
    shield_radius: 2.0
    shield_push_radius: 4.0
    shield_lookahead: 2.0
    shield_gain: 2.0
    shield_right_of_way: true
  reward:
    encircle_radius: 10.0
    encircle_reward: 1.0
    holding_far: 15.0
    holding_near: 10.0
    holding_mid_penalty: -0.5
    holding_near_penalty: -1.0
    detect_radius: .inf
    hunting_closer: 2.0
    hunting_team_closer: 1.0
    hunting_farther: -1.0
    finish_capture: 100.0
    finish_fail: -100.0
    evading_closer: 2.0
    evading_farther: -1.0
    shaping_gamma: 0.99
    shaping_terminal_zero: true
    closing_gain: 5.0
    closing_scale: 10.0
    closing_own: 1.0
    closing_centroid: 0.0
    closing_farthest: 0.0
    intercept_gain: 5.0
    intercept_horizon: 60.0
    intercept_log_scale: null
    escaping_gain: 5.0
    separation_radius: 3.0
    separation_penalty: -1.0
    evader_captured: -100.0
    evader_escaped: 100.0
    evader_timeout: 50.0
    evader_collision: 100.0
    hunter_terms:
      encircle: 0.0
      holding: 0.0
      hunting: 0.0
      finish: 1.0
      closing: 1.0
      intercepting: 1.0
      separation: 1.0
    evader_terms:
      evading: 0.0
      opposed: 0.0
      escaping: 1.0
      outcome: 1.0
scenario:
  name: C
  n_hunters: null
  start_jitter: 30.0
  random_margin: 20.0
  start_scale: 1.0
  hunter_v_max: null
  evader_v_max: null
  hunter_starts: null
  evader_start: null
algo:
  hunters:
    name: masac
    lr: 0.0003
    gamma: 0.99
    tau: 0.005
    alpha_init: 0.01
    fixed_alpha: false
    target_entropy: -9.0
    num_cells:
    - 128
    - 128
    activation: relu
    share_params: true
    grad_clip: null
    grad_clip_per_network: {}
    loss_function: l2
    reward_scale: 0.05
    n_step: 1
    residual: intercept
    residual_scale: 0.5
    imitate_at: sample
    frozen: false
  evader:
    name: masac
    lr: 0.0003
    gamma: 0.99
    tau: 0.005
    alpha_init: 0.01
    fixed_alpha: false
    target_entropy: auto
    num_cells:
    - 128
    - 128
    activation: relu
    share_params: true
    grad_clip: null
    grad_clip_per_network: {}
    loss_function: l2
    reward_scale: 0.05
    n_step: 1
    residual: null
    residual_scale: 0.5
    imitate_at: mean
    frozen: false
train:
  episodes: 100000
  max_frames: 400000
  max_minutes: null
  steps_per_batch: 8
  updates_per_batch: 8
  batch_size: 256
  buffer_size: 100000
  warmup_frames: 2048
  checkpoint_every_min: 2.0
  checkpoint_every_batches: null
  keep_checkpoints: 3
  checkpoint_buffers: true
  log_every_batches: 10
  progress: false
  num_threads: 1
  stop_capture_rate: null
  capture_window: 200
  play:
    hunters:
      current: 0.8
      pool: 0.1
      scripted:
        intercept: 0.05
        pursuit: 0.05
    evader:
      current: 0.4
      pool: 0.1
      scripted:
        straight: 0.2
        potential: 0.2
        evasive: 0.1
  snapshot_every_min: 1.0
  snapshot_every_batches: null
  pool_size: 10
  group_updates: {}
  freeze: {}
  learn_from:
    evader: 0.5
  jump_start: {}
  imitate:
    evader:
      policy: evasive
      weight: 10.0
      until: 1.0
      floor: 5.0
    hunters:
      policy: intercept
      weight: 10.0
      until: 0.5
      floor: 2.0
  lr_decay: {}
  curriculum: {}
  panel_every_min: 2.0
  panel_every_batches: null
  panel_episodes: 50
  panel_jitters:
  - 0.0
  - 10.0
eval:
  episodes: 500
  deterministic: false
  hunters: null
  evader: null
  trajectories: 4
  seed: 12345
  scripted_opponents: false
  scripted_episodes: 500
  panel: true
  panel_mean_jitter: null
  start_jitter: 0.0
logger:
  backend: csv
  project: rcmac
  entity: null
  mode: offline
  run_name: null
  tags: []
  group: null
  job_type: train
  init_timeout_s: 30.0
