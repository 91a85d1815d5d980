# The LEEPS teacher on 2 CPU cores: PPO with privileged scans, 48 envs in 2 worker processes.
# Unlisted keys keep their defaults (leeps_drake/env.py EnvConfig, training/train_config.py).
env:
  # 48 from runs/teacher2 iteration 49830 (40 before): the 8 new envs go to the barrier (+4),
  # the stepping stones (+2) and the stairs (+2); every other kind keeps its number of envs
  # (kind_weights). 56 from iteration 60319: the 8 new go to the gap (+4) and the tunnel (+4).
  num_envs: 56
  seed: 0
  # scan: the defaults (ScanDotConfig). From runs/teacher2 iteration 38890 they include 6 apex
  # dots behind the base (scan_dots._apex_rear_grid: 33 apex dots, 27 before), added to the
  # trained teacher by training/grow_obs.py (zero weights on the new inputs, so the policy was
  # unchanged at the switch). Why: leaving a tunnel, the forward-only apex grid read open sky once
  # the base passed the roof's end, and the robots stood up with the trunk still under it (38100,
  # tunnel d = 0.44, 16 episodes: 5 of the 11 failures, base 0.08-0.17 m past the roof's end).
  scene:
    physics:
      time_step: 0.02        # [s] SAP + built-in PD is stable here and 1 step per policy step
  rewards:
    # After 470k samples the normalization terms outweighed the exploration reward
    # (action_rate -3.1, ang_vel_xy -3.2, feet_contact_forces -1.7 vs exploration +3.6 per
    # episode); halve them so that moving toward the goal pays.
    action_rate: -0.005
    ang_vel_xy: -0.02
    feet_contact_forces: -0.005
    # At 1.2M samples the robots still crept (exploration +0.95 per episode against -5.7 of
    # shaping and normalization terms); triple the pull toward the goal.
    # From iteration 18267 4.5 with the speed cap at 1.5 m/s: the same pay per m/s up to
    # 1 m/s toward or away from the goal, more up to 1.5 m/s, and 1.5x inside near_goal.
    # Why: courses are 6-6.6 m and the task reward starts at 6 s, so the robot must average
    # ~1 m/s, but the term stopped paying at 1.0 m/s. At iteration 18100 (16 episodes, d = 0.5) most
    # slope and stairs failures were time-outs short of the target (slope: success 0.50, 88%
    # time-outs, median end 0.44 m away; stairs: median 1.18 m); on slope d = 0.5 the robots
    # averaged ~0.8 m/s and slowed on the ramp.
    # From iteration 34893 3.6 with the cap at 1.2 m/s: the same pay per m/s up to 1.2 m/s,
    # and inside near_goal 3.6 instead of 4.5 per second. At iteration 34414 (32 episodes each
    # at d = 0.5; the diagnosis is in runs/teacher/NOTES.md, row 34893) the robots peaked at
    # 2.0-2.5 m/s and reached the target after 3.5-5 s of the 8, and most falls came at speed
    # (slope: 8 tilts of 32, at 0.9-3.2 m/s, 5 of them at the crest or on the way down; stairs:
    # 14 of 32, 7 at the first steps up at 0.5-1.4 m/s, 6 just past the foot of the flight down
    # at 0.8-2.2 m/s). A 6-6.6 m course needs ~1.1 m/s to be at the target at 6 s.
    exploration: 3.6
    # From runs/teacher2 (branched from teacher.pt, iteration 24413) -5 (default -1). On flat
    # ground (8 episodes, t = 0.5-3 s) teacher.pt walked with a constant lean, mean roll -0.30
    # rad in every episode (-0.24 at iteration 54845), at 1.5-1.6 m/s; at -1 a 0.3 rad lean
    # costs sin^2(0.3) ~ 0.09 per second, and the whole orientation term averaged ~0.12 per
    # second against ~2.6 of exploration (iterations 54000-54799: orientation -0.65,
    # exploration +14.8 per 5.6 s episode). Stairs d = 0.5 failures at 54845 included a robot
    # standing still on the steps at roll -0.47 for the last 5 s.
    orientation: -5.0
    # hip_pos -0.5 (EP) and dof_pos_limits -10 (LG's A1 value) are defaults (env_config.py)
    # since runs/teacher2 iteration 25077; before, neither term existed. Why: on flat ground
    # (8 episodes, t = 0.5-3 s) teacher.pt held its rear-left hip on its upper stop (mean
    # q - q_default +0.70 rad, std 0.011; mean action +7.9 against the 4.8 clip) with its calf
    # nearly still (std 0.11): a three-legged gait on a splayed strut, the cause of the lean.
    # Orientation -5 over 24413-25076 left both as they were (roll -0.28, hip +0.70).
    # action_saturation -0.1 (a default since runs/teacher2 iteration 25765): over 25077-25764
    # the two terms above left the hip where it was too (+0.70, std 0.010, mean action +8.7)
    # although they cost ~1.4 per second: its mean action lies beyond the range that moves the
    # target (the joint stop at +2.8 action units), so no sample of its noise (std 0.3) moved
    # the leg and PPO had no gradient to follow. The new term prices the excess (teacher.pt:
    # ~17 action units over 4 joints, ~-1.7 per second at -0.1) and vanishes once every mean
    # action moves its joint again.
  # runs/teacher2 bootstraps time-outs (rsl_rl's rule), as it has from its first iteration;
  # the default since 2026-12-25 is a terminal time-out, the time left being an input
  # (env_config.TerminationConfig.bootstrap_time_outs).
  termination:
    bootstrap_time_outs: true
  reward_params:
    exploration_speed_cap: 1.2   # [m/s] (1.5 from iteration 18267 to 34892)
    # Iterations 44338-50991 ran with near_goal_exploration 0.5 (1 before and after), EP's
    # termination (roll 1.5 rad, trunk contact does not end an episode) and trunk_collision -1
    # per second. Why: at iteration 44200 (barrier d = 0, 16 episodes) the robots peaked at
    # 1.6-2.3 m/s; under EP's termination 6 of 16 ended by tilt (roll 1.5-1.7 rad, at
    # 0.8-2.1 m/s), under the run's own 9 of 16; with exploration 1 inside near_goal a robot
    # at the goal earned the full rate without the walking penalties (~1.7 per second), so
    # every second saved past the cap paid ~1.7.
    # Result at 50992 (training/evaluate.py at d = 0.5): median peak speeds 0.2-0.4 m/s lower
    # (16 episodes: stairs 2.13 -> 1.79, slope 2.34 -> 1.96 m/s); success mixed, stairs lower:
    # on the 16-episode grid's seeds rough 0.81, slope 0.75, stairs 0.38 (42693: 0.75, 0.62,
    # 0.50), on 32 other episodes (--num-envs 16) 0.72, 0.56, 0.34. Tunnel d = 0.5 rose to 0.94
    # only because trunk contact no longer ended episodes (0.22 under the old rules: the robots
    # scraped the roof). Reverted at 50992.
  curriculum:
    # Blocks of envs per kind (4 each); every env starts at level 0 (difficulty 0). Until
    # 5.4M samples only the walking kinds trained: with all ten from the start (first 1.7M
    # samples) no episode reached its target. The cause was found at 5.4M: seams between
    # abutting ground boxes snagged the feet (the robots stopped 1.5 m out, where every
    # obstacle begins); with the boxes fused, the parkour kinds rejoin.
    kinds: [flat, rough, slope, stairs, rock_jumbles, stepping_stones, tunnel, barrier, gap,
            log_bridge]
    # Iterations 11993-16120: {flat: 0.5, rough: 0.75, slope: 0.75, stairs: 2.5} (per worker of
    # 20 envs: flat, rough, slope 1 each, stairs 5, every parkour kind 2), for stairs (0.12
    # success at d = 0.5 then). By 16120 stairs was at 0.25 but rough had fallen from 0.88 to
    # 0.62 and slope from 0.81 to 0.69 (training/evaluate.py, 16 episodes each). From 16120:
    # flat 1, rough 2, slope 2, stairs 3, every other kind 2 per worker. From 49830, of 24 envs
    # per worker: flat 1, stairs 4, barrier 4, stepping stones 3, every other kind 2. The
    # barrier's mean level had sat at 1.2-1.4 and the stones' at 2.0-2.1 over 43243-49466
    # (6200 iterations, report --level-window 500) on 2 envs each per worker; stairs is the
    # thinnest of the goal cells (0.81-0.84 at d = 0.5 at 42960).
    # From runs/teacher2 iteration 60319, of 28 envs per worker: the gap and the tunnel 4 each
    # (2 before), every other kind as before. Over 49830-60318 the kinds that got more envs at
    # 49830 rose (mean level, first -> last 500 iterations: barrier 1.3 -> 1.5, stones 2.2 ->
    # 2.9, stairs 6.6 -> 6.8) and the two left at 2 per worker did not (gap 1.9 -> 1.8-2.1,
    # tunnel 5.6 -> 4.2-4.5); at 60100 the gap at d = 0.22 succeeded 10 of 16 (training.trace:
    # in 4 of the 6 failures the front feet got across and the hind feet dropped into the pit,
    # in 1 a leap landed a front and a hind foot short of the far edge, in 1 a front foot went in).
    kind_weights: {flat: 0.5, stairs: 2.0, barrier: 2.0, stepping_stones: 1.5, gap: 2.0,
                   tunnel: 2.0}
    num_levels: 10
    max_init_level: 0
    # From iteration 26455 a fall past 60 % of the course demotes instead of promoting. Stairs
    # at d = 0.5 (iteration 26360, 16 episodes): success 0.31, 50% of episodes ended by tilt,
    # 5 of those 8 on the descent (x = 4.2-4.9 m of a 6.2 m course, at 1.5-2.0 m/s); each of
    # them was a promotion, and the stairs level (5.8 mean) sat above the skill (training
    # success at its level 0.23).
    promote_failed: false
    # From runs/teacher2 iteration 43243 each new tile's difficulty is drawn from a band one
    # level wide around its level (terrain/curriculum.py; 0 before: the level's own). Why: the
    # barrier moves 7.8 cm per level (0.178 m at level 1, 0.256 m at level 2) and its mean level
    # sat at 0.8-1.2 over iterations 34704-42915; at 42960 (16 episodes) level 1 succeeded 0.88
    # and level 2 0.12 (14 of 16 ran into the wall at 1.6-2.2 m/s with the front feet below its
    # top). With the band a robot at level 1 or 2 also meets every height between the two.
    level_jitter: 1.0
teacher:
  runner:
    save_every: 20
    # The learner's threads outside the PPO update (1 from iteration 18801). History: until
    # 26156 the update ran on these too; in the run at the time, 1 thread took 0.24-0.27 s per
    # update with or without a busy process beside it, 2 threads with OMP_WAIT_POLICY=PASSIVE
    # (train.py then) 0.37-0.43 s, spinning threads 0.17 s alone but 4.8 s beside a busy
    # process (/tmp/runcopy A/B from iteration 18580: 1800-1900 -> 2100-2400 samples/s).
    torch_threads: 1
    # From iteration 26156 the update runs on whichever of 1 and 2 threads is faster, timed as
    # it runs (training/threads.py; train.py sets GOMP_SPINCOUNT=30000): 2 while the machine is
    # otherwise idle (the workers wait during the update), 1 beside a busy process. In the run:
    # 0.27-0.30 s on 1 thread, 0.18-0.23 s on 2; runs/flat_sprint6: median 0.195 s on 2
    # against 0.265 s on 1 in flat_sprint5.
    update_threads: [1, 2]
  policy:
    # Half of EP's widths: on one CPU core the PPO update of [512, 256, 128] networks cost as
    # much wall time per sample as the simulation (0.4-0.6 s per 960-sample iteration).
    actor_hidden: [256, 128, 64]
    critic_hidden: [256, 128, 64]
    # From runs/teacher2 (branched from teacher.pt, iteration 24413): every joint's action std
    # stays >= 0.3. At 24413 the 12 stds were 0.16-0.62 (mean 0.295; 8 of 12 below 0.3, raised
    # at the branch: mean 0.345). In runs/teacher, with no floor and no entropy bonus, the mean
    # std fell 0.30 -> 0.13 from 24413 to 54845 (per joint 0.03-0.40, three hips at 0.03-0.05)
    # while the KL per iteration rose 0.036 -> 0.094 (means over the 100-150 iterations before
    # each), and everything measured got worse: 32 episodes at d = 0.5 (same seeds) rough
    # 0.81 -> 0.56, slope 0.81 -> 0.72, stairs 0.66 -> 0.25; mean training levels (iterations
    # 24000-24799 against 54000-54799) barrier 0.5 -> 0.2, gap 1.1 -> 0.9, tunnel 3.6 -> 3.1,
    # log bridge 2.9 -> 1.7, stones 1.1 -> 0.9.
    min_noise_std: 0.3
  ppo:
    # 48: A/B flat sprints from scratch (runs/flat_sprint vs runs/flat_sprint48): 1205 vs
    # 1688 samples/s, 90% flat success at 10.8 vs 7.0 min (0.78M vs 0.69M samples).
    num_steps_per_env: 48
    # Fixed: with ~1k samples per iteration the adaptive-KL rule drove the rate to its 1e-5
    # floor within one iteration (KL 0.015-0.02 at 3e-4 here).
    schedule: fixed
    # 3e-4 until 3.2M samples (KL 0.018 per iteration by then), then 2e-4; 1e-4 from iteration
    # 12532 (17M samples): as the action std fell from 0.96 to 0.51 the KL per iteration at
    # 2e-4 rose from 0.019 to 0.032, and stairs and every parkour level had plateaued. The run
    # changed these by hand at those iterations; the steps below replay it from scratch.
    # 5e-5 from iteration 34446 (59.1M samples): at 1e-4 the KL per iteration had kept rising
    # as the action std fell (0.019 at std 0.45, 0.048 at 0.25, 0.076 at 0.19), and the
    # evaluated success at d = 0.5 swung between checkpoints (stairs 0.31, 0.44, 0.19, 0.31 at
    # 26360, 31422, 33341, 34414).
    learning_rate: 0.0003
    learning_rate_steps: [[3420, 0.0002], [12532, 0.0001], [34446, 0.00005]]
    num_mini_batches: 2      # 480-sample minibatches: the update took 0.25 s of 0.72 s with 4
    # 0.01 grew the action std from 1.0 to 1.13 in 490 iterations; at 0.005 it still grew to
    # 1.31 by 3.2M samples while success fell back from 7% to 1%: no entropy bonus (EP skills).
    entropy_coef: 0.0
    # From runs/teacher2 iteration 26166: the squared excess of each mean action beyond the
    # actions that move its joint target (LeepsEnv.action_bounds) enters the loss. Over
    # 25765-26165 the action_saturation reward term alone brought the excess per episode
    # only from -12.3 to -11.1 (first and last 60 iterations): the signal reaches the mean only
    # through the advantages of noise samples that all act the same. At 25765 the excess was
    # ~6 action units on the rear-left hip and calf each (loss ~86 x coef).
    bounds_loss_coef: 0.01
    # Off (0). Tried in runs/teacher2 over iterations 30361-30596 at 0.1 (rsl_rl's mirror loss;
    # its configs' usual value), against the lean: at 30361 the robots walked flat ground at roll
    # -0.16 rad with a mirror error of 7.5 (gait tool: this loss on the deterministic policy;
    # teacher.pt 60.1, runs/flat_sprint8 3.1). In 236 iterations the lean went (roll -0.00,
    # mirror error 1.6, the loss in training 4.1 -> 1.5) but the robots slowed (1.35 -> 0.93 m/s
    # on flat) and training success fell from 0.50 to 0.32 (means over 30000-30360 and
    # 30540-30596; log bridge level 3.9 -> 1.0, stairs 4.1 -> 3.2), and the update took 0.58-0.86
    # s instead of 0.44. The run went back to 30361 without it (runs/teacher2/mirror_trial/).
    # From iteration 31691 0.01, a tenth: at 30361 most failures at d = 0.5 were roll tilts of
    # robots that leaned (32 episodes each: 7 of 8 stairs, 5 of 7 rough failures ended past
    # roll 1 rad; mean roll in them -0.06 to -0.26), so the lean is worth removing, if slowly
    # enough for PPO to keep the skills. Over 31691-33396 the loss fell 4.2 -> 2.3 and training
    # success held at 0.49-0.50; at 33397 the robots walk flat at roll -0.02 rad (mirror error
    # 3.1, -0.12 and 6.9 at 31691) and d = 0.5 (32 episodes) gave rough 0.91, slope 0.84,
    # stairs 0.72 (31691: 0.91, 0.84, 0.69).
    mirror_loss_coef: 0.01
    # From runs/teacher2 iteration 43571 on a random quarter of each minibatch (1 before): on
    # the teacher config the mirror loss took 0.11 s of the 0.36 s update (benchmarks/
    # ppo_update.py's setup, 2 threads, training paused: 0.36 s with it, 0.25 s without, 0.30 s
    # on a quarter), and the update is ~31% of the run's wall time.
    mirror_loss_fraction: 0.25
# 150000 from 2026-12-24 (100000 before): runs/teacher2 was at 88100 and still moving (gap
# d = 0.5 0.06 -> 0.50 between 75300 and 87440 in the promotion grid) at 2-3 iterations/s.
iterations: 150000
workers: 2
rollout: chunked             # workers run the policy; one message per iteration
plot_every: 500            # a plot took 4-5 s: at every 20 iterations ~20% of the wall time
