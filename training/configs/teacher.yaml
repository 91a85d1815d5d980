# The LEEPS teacher on 2 CPU cores: PPO with privileged scans, 40 envs in 2 worker processes.
# Unlisted keys keep their defaults (leeps_drake/env.py EnvConfig, training/train_config.py).
env:
  num_envs: 40
  seed: 0
  scene:
    physics:
      time_step: 0.02        # [s] SAP + built-in PD is stable here and 1 step per policy step
  curriculum:
    # Blocks of envs per kind; every env starts at level 0 (difficulty 0).
    kinds: [flat, rough, slope, stairs, barrier, gap, tunnel, log_bridge, stepping_stones,
            rock_jumbles]
    num_levels: 10
    max_init_level: 0
teacher:
  runner:
    save_every: 20
  ppo:
    num_steps_per_env: 24
    # Fixed: with ~1k samples per iteration the adaptive-KL rule drove the rate to its 1e-5
    # floor within one iteration (KL 0.015-0.02 at 3e-4 here).
    schedule: fixed
    learning_rate: 0.0003
iterations: 100000
workers: 2
plot_every: 20
