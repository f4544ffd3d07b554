seed: 3
budget:
  generations: null
  evaluations: null
  env_steps: 5000000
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
  episode_steps: 500
  forward_reward_weight: 1.0
  ctrl_cost_weight: 0.1
  contact_cost_weight: 0.0
  healthy_reward: 0.0
  terminate_when_unhealthy: false
  healthy_z_range: null
  reset_noise_scale: 0.1
  stall_window: 100
  stall_distance: 0.01
  flip_threshold: -0.75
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
  envs_per_generation: 1
  partition:
    enabled: false
    patience: 300
obs_norm:
  enabled: true
  min_std: 0.1
checkpoint_every: 1
