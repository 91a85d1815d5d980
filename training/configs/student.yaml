# DAgger distillation of a teacher into the depth student (training/dagger_runner.py):
#   python training/train_student.py --teacher runs/teacher2/teacher.pt \
#       --config training/configs/student.yaml --run-dir runs/student1
# The env is the teacher's (its checkpoint's env config) with depth frames on; what this file
# names merges over it. With the teacher's 10 robots per world an env-step with depth frames
# costs ~1.45x one without (benchmarks/results/env_speed.txt, 2026-12-25 11:33: 0.42x against
# 0.61x the bare plant per core) and ~16 MB per env: the robots of a world share one camera diagram,
# engine and camera robot (env_cameras.EnvCameras), faster and smaller than one world per robot
# (0.36x, ~21 MB per env).
env:
  num_envs: 20  # 10 per worker: one per curriculum kind of the teacher config
dagger:
  num_steps_per_window: 120  # EP: 5 x 24 steps per BPTT window and Adam step
iterations: 3000
workers: 2
save_every: 10
