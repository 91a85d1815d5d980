teacher: runs/teacher2/teacher.pt
env:
  num_envs: 20
  seed: 0
  scene:
    physics:
      time_step: 0.02
      discrete_contact_approximation: sap
      sap_near_rigid_threshold: 0.1
      friction: 1.0
      contact_model: point
    pd:
      kp: 40.0
      kd: 1.0
      action_scale: 0.25
      action_clip: 4.8
    terrain:
      kind: flat
      difficulty: 0.0
      seed: 0
    spawn_height: 0.32
  control_dt: 0.02
  episode_length: 8.0
  task_start: 6.0
  success_radius: 0.5
  target_distance: 0.0
  history_length: 10
  terrain_pool_size: 16
  robots_per_world: 10
  scan:
    terrain_grids:
    - x_min: -0.3
      x_max: 0.6
      y_min: -0.225
      y_max: 0.225
      spacing: 0.075
    - x_min: -0.6
      x_max: 1.8
      y_min: -0.8
      y_max: 0.8
      spacing: 0.2
    drop_overlap: false
    apex_grids:
    - x_min: 0.0
      x_max: 1.2
      y_min: -0.15
      y_max: 0.15
      spacing: 0.15
    - x_min: -0.3
      x_max: -0.15
      y_min: -0.15
      y_max: 0.15
      spacing: 0.15
    terrain_offset: 0.0
    terrain_min: -1.0
    terrain_max: 1.0
    apex_min: -1.0
    apex_max: 1.0
  rewards:
    action_rate: -0.005
    action_saturation: -0.1
    ang_vel_xy: -0.02
    check_contact: -0.5
    collision: -1.0
    dof_error: -0.05
    dof_pos_limits: -10.0
    exploration: 3.6
    feet_contact_forces: -0.005
    feet_edge: -1.0
    hip_pos: -0.5
    lin_vel_z: -1.0
    orientation: -5.0
    slip: -0.1
    stall: -1.0
    stumble: -1.0
    swing: -1.0
    task: 10.0
    termination: -10.0
    torques: -0.0001
    trunk_collision: 0.0
  reward_params:
    stall_speed: 0.1
    exploration_speed_cap: 1.2
    near_goal: 0.5
    near_goal_exploration: 1.0
    max_contact_force: 100.0
    max_stance: 0.5
    min_swing: 0.15
    soft_dof_pos_limit: 0.9
    edge_threshold: 0.1
  randomization:
    added_mass: [0.0, 3.0]
    added_mass_inertia: scaled
    motor_strength: [0.8, 1.2]
    friction: [0.6, 1.5]
    latency_steps: [0, 1]
    xy_noise: 0.2
    yaw_noise: 0.3
    joint_noise: 0.1
    camera_pitch_noise: 5.0
  termination:
    max_roll: 1.0
    max_pitch: 1.5
    min_base_height: 0.08
    min_base_z: -0.25
    lateral_margin: 1.5
    trunk_contact: true
    bootstrap_time_outs: false
  curriculum:
    kinds: [flat, rough, slope, stairs, rock_jumbles, stepping_stones, tunnel, barrier,
      gap, log_bridge]
    num_levels: 10
    max_init_level: 0
    tile_refresh_episodes: 4
    level_jitter: 1.0
    kind_weights:
      barrier: 2.0
      flat: 0.5
      gap: 2.0
      stairs: 2.0
      stepping_stones: 1.5
      tunnel: 2.0
    eval_difficulty: -1.0
    promote_failed: false
  depth_enabled: true
  depth:
    width: 106
    height: 60
    fov_x_deg: 87.0
    renderer_name: leeps_vtk
    render_near: 0.01
    near_clip: 0.0
    far_clip: 2.0
    crop_top: 0
    crop_bottom: 2
    crop_left: 4
    crop_right: 4
    out_width: 87
    out_height: 58
    update_rate: 10.0
    latency_frames: 1
  contact_tolerance: 0.25
  exact_contacts: false
depth:
  depth_group: depth
  proprio_group: proprio
  image_height: 58
  image_width: 87
  conv_channels: [16, 32]
  conv_kernels: [5, 3]
  conv_strides: [2, 1]
  pool_after_first: 2
  image_hidden: [128]
  image_latent: 32
  fuse_hidden: [128]
  fuse_latent: 32
  gru_hidden: 128
  activation: elu
dagger:
  num_steps_per_window: 120
  learning_rate: 0.001
  max_grad_norm: 1.0
  teacher_adapted_latent: true
  train_adaptation: true
  train_estimator: false
iterations: 9000
workers: 2
malloc: auto
seed: 1
save_every: 10
reward_window: 100
torch_threads: 1
tensorboard: false
print_progress: true
plot_every: 100
