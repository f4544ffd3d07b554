seed: 9
budget:
  generations: null
  evaluations: null
  env_steps: 1500000
  wall_time_s: null
optimizer:
  kind: snes
  sigma0: 0.05
  popsize: null
  eta_mu: 1.0
  eta_sigma: null
  mirrored: true
  tol_sigma: 1.0e-12
genome:
  init_low: -0.1
  init_high: 0.1
  body_start:
  - 1.5
  - 0.14
  - 1.5
  - 0.14
  - 1.5
  - 0.14
  - 1.5
  - 0.14
  - 1.5
  - 0.14
  - 1.5
  - 0.14
  - 1.5
  - 0.14
  - 1.5
  - 0.14
morphology:
  length:
  - 0.1
  - 1.5
  width:
  - 0.08
  - 0.2
encoder:
  kind: direct
  gene_range:
  - -0.1
  - 0.1
constraints:
  violation_cap: 1000.0
  kind: repair
  method: clip
  write_back: false
env:
  frame_skip: 5
  forward_reward_weight: 1.0
  ctrl_cost_weight: 0.1
  contact_cost_weight: 0.0
  contact_force_range:
  - -1.0
  - 1.0
  healthy_reward: 0.0
  main_body: 1
  terminate_when_unhealthy: false
  healthy_z_range: null
  reset_noise_scale: 0.1
  exclude_current_positions_from_observation: true
  include_cfrc_ext_in_observation: false
  stall_window: 100
  stall_distance: 0.01
  flip_threshold: -0.75
  spawn_margin: 0.02
  episode_steps: 500
training:
  suite: train
  terrains: null
  schedule: incremental
  fixed_index: 0
  validation_suite: null
  validation_terrains: null
  validate_from: 0
  validate_every: 10
  validation_steps: 1000
  validation_candidate: best
  envs_per_generation: 1
  partition:
    enabled: false
    patience: 300
  restart:
    enabled: false
    patience: 100
    popsize_factor: 2.0
    start: generalist
    max_restarts: 9
obs_norm:
  enabled: true
  min_std: 0.1
checkpoint_every: 1
