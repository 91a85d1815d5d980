# The flat sprint: an overlay on teacher.yaml (keys not named here keep teacher.yaml's values),
# the SB3 reference's task of issue 5: a target 3 m ahead on flat ground, from scratch, against
# the reference's ~90% success after 11 min / 1.3M samples on this machine.
#
#     python training/train.py --config training/configs/teacher.yaml training/configs/flat_sprint.yaml --run-dir runs/flat_sprint
#
# Stop it (kill -TERM) once `python -m training.report runs/flat_sprint` shows 90%. The same
# overrides as runs/flat_sprint15, 16 and 19 (their --set strings; the empty learning_rate_steps
# below changes nothing before iteration 3420): 90% after 5.4, 5.6 and 5.4 min (0.62M, 0.62M,
# 0.69M samples; runs/flat_sprint15/NOTES.md; flat_sprint16 on env seed 5, torch seed 7); this file
# itself: 7.2 min, 0.77M (runs/flat_sprint20).
env:
  num_envs: 40                 # 2 workers of 20 (teacher: 56)
  seed: 2
  target_distance: 3.0         # [m] the reference's target (teacher: the tile's own, 6-6.6 m)
  curriculum:
    kinds: [flat]              # teacher.yaml's kind_weights name other kinds only: no effect
  rewards:
    exploration: 3.0
    trunk_collision: 0.0
  reward_params:
    exploration_speed_cap: 1.0
    near_goal_exploration: 1.0
  termination:
    max_roll: 1.0
    trunk_contact: true
    # Terminal time-outs (the default; teacher.yaml bootstraps them as runs/teacher2 trained):
    # 90% after 0.85M samples against 80% after 0.74M and no 90% in 0.86M bootstrapped, on the
    # same seeds (runs/flat_sprint21-22, one pair; runs/flat_sprint15-20 bootstrapped).
    bootstrap_time_outs: false
teacher:
  ppo:
    # 4e-4: 90% after 0.62M samples on two seed pairs, against 0.85M and 0.91M at 2e-4 (whose
    # KL per iteration stayed at 0.005-0.010) and 0.89M at 6e-4 (runs/flat_sprint15-18).
    learning_rate: 0.0004
    learning_rate_steps: []    # the teacher's later steps (from iteration 3420) do not apply
    # Off: it prices a left-right lean that matters over the teacher's long run, not here, and
    # it was most of the update's time (runs/flat_sprint13/NOTES.md).
    mirror_loss_coef: 0.0
  runner:
    seed: 3
iterations: 600
