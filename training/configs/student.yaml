# DAgger distillation of a teacher into the depth student (training/dagger_runner.py):
#   python training/train_student.py --teacher runs/teacher2/teacher.pt \
#       --config training/configs/student.yaml --run-dir runs/student1
# The env is the teacher's (its checkpoint's env config) with depth frames on; what this file
# names merges over it. With one robot per world (below) an env-step with depth frames costs
# ~2x one without (benchmarks/results/env_speed.txt, --depth: 0.25x against 0.54x the bare
# plant per core) and ~36 MB per env.
env:
  num_envs: 20  # 10 per worker: one per curriculum kind of the teacher config
  # One robot per Drake world: a camera renders its whole world, so with 8 robots a frame took
  # 8.3 ms (stairs) against 2.6 with 1, and 16 envs stepped 0.13x (the teacher's 10 per world)
  # against 0.25x the bare plant (benchmarks/results/env_speed.txt, --depth); the physics is
  # no slower.
  robots_per_world: 1
dagger:
  num_steps_per_window: 120  # EP: 5 x 24 steps per BPTT window and Adam step
iterations: 3000
workers: 2
save_every: 10
