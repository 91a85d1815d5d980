# Seconds-long DAgger run for CI: 2 envs, 3 windows of 4 steps, a small depth backbone.
env:
  num_envs: 2
  curriculum:
    kinds: [flat, barrier]
depth:
  conv_channels: [4]
  conv_kernels: [5]
  conv_strides: [4]
  image_hidden: [16]
  image_latent: 8
  fuse_hidden: [16]
  fuse_latent: 8
  gru_hidden: 16
dagger:
  num_steps_per_window: 4
iterations: 3
workers: 1
save_every: 1
plot_every: 2
