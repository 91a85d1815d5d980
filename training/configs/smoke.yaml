# Seconds-long teacher run for CI: 4 envs, 2 iterations of 8 steps.
env:
  num_envs: 4
  curriculum:
    kinds: [flat, barrier]
teacher:
  runner:
    save_every: 1
    tensorboard: false
  policy:
    actor_hidden: [32, 32]
    critic_hidden: [32, 32]
  ppo:
    num_steps_per_env: 8
iterations: 2
workers: 1
plot_every: 1
