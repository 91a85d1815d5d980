# DAgger distillation of a teacher into the depth student (training/dagger_runner.py):
#   python training/train_student.py --teacher runs/teacher2/teacher.pt \
#       --config training/configs/student.yaml --run-dir runs/student1
# The env is the teacher's (its checkpoint's env config) with depth frames on; what this file
# names merges over it. With one robot per world (below) an env-step with depth frames costs
# ~1.4x one without (benchmarks/results/env_speed.txt, --depth, 6599ffe: 0.38x against 0.54x
# the bare plant per core) and ~24 MB per env.
env:
  num_envs: 20  # 10 per worker: one per curriculum kind of the teacher config
  # One robot per Drake world: a camera draws every robot of its world's camera diagram
  # (env_cameras.EnvCameras), so 16 envs step at 0.28x the bare plant with the teacher's 10 per
  # world against 0.33x with 1 (0.13x against 0.25x before the cameras had a diagram of their
  # own; benchmarks/results/env_speed.txt, --depth); the physics is no slower.
  robots_per_world: 1
dagger:
  num_steps_per_window: 120  # EP: 5 x 24 steps per BPTT window and Adam step
iterations: 3000
workers: 2
save_every: 10
