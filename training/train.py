"""Train the LEEPS teacher with PPO on the batched Drake env.

    python training/train.py --config training/configs/teacher.yaml [OVERLAY.yaml ...]
                             [--set "{yaml}"] [--resume RUN_DIR] [--workers N] [--iterations N]

Config files after the first merge over it in turn (training/configs/flat_sprint.yaml: the flat
sprint on the teacher config), then --set.

A run directory holds the resolved config (config.yaml), the git commit and command line,
progress.csv, learning-curve PNGs and the checkpoints last.pt / best.pt (written atomically; each
embeds the resolved config, so `simulate --policy RUN_DIR/last.pt` needs no other file).
"""
import os

# Idle OpenMP threads spin briefly, then sleep. The teacher's PPO update on 2 threads, alone on
# this machine: 0.27 s with GOMP_SPINCOUNT 30000 or libgomp's default 300000, 0.58 s with
# OMP_WAIT_POLICY=PASSIVE (a wake-up per op); 0.39 s on 1 thread. Beside a busy process 2
# threads take 0.83 s (PASSIVE), 2.4 s (30000) or 5.0 s (300000), 1 thread 0.40 s: the teacher
# config lets the runner time 1 and 2 threads and keep the faster (runner.update_threads).
os.environ.setdefault("GOMP_SPINCOUNT", "30000")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import shlex
import signal  # noqa: E402
import sys  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from pathlib import Path  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # `python training/train.py` from a checkout
    sys.path.insert(0, str(REPO))

from leeps_drake.checks import check_number  # noqa: E402
from leeps_drake.config import dump_config, load_config, save_config  # noqa: E402
from leeps_drake.env import EnvConfig  # noqa: E402
from leeps_drake.malloc import check as check_malloc  # noqa: E402
from leeps_drake.malloc import describe as describe_malloc  # noqa: E402
from leeps_drake.malloc import preload_for  # noqa: E402
from training.provenance import git_commit  # noqa: E402
from training.train_config import TeacherTrainConfig  # noqa: E402


@dataclass
class TrainRunConfig:
    """A teacher training run: the env, the learner, and how long."""

    env: EnvConfig = field(default_factory=EnvConfig)
    teacher: TeacherTrainConfig = field(default_factory=TeacherTrainConfig)
    iterations: int = 1000  # PPO iterations to run (in total, counting resumed ones)
    workers: int = 1  # env worker processes
    # How rollouts are gathered: "chunked" (workers run the policy and return whole rollout
    # chunks; one message per iteration), "lockstep" (the learner acts for every env each step
    # over shared memory), or "serial" (all envs in the learner's process).
    rollout: str = "chunked"
    # The worker processes' malloc (leeps_drake/malloc.py): "auto" (tcmalloc if installed, else
    # the system's), "tcmalloc" or "system". Drake's SAP step allocates every step; on tcmalloc
    # 16 envs step 1.10-1.29x faster (benchmarks/results/malloc.txt). Results do not change.
    malloc: str = "auto"
    # [iterations] between learning-curve PNG refreshes. The plot stalls the learner and the
    # workers: `python -m training.plots` took 5.3 s (imports included) on a 6000-iteration
    # progress.csv; at every 20 iterations (~16 s of training) plotting was 43% of the
    # learner's busy py-spy samples. Plot rarely; `python -m training.plots RUN_DIR` on demand.
    plot_every: int = 500

    def validate(self):
        check_number("iterations", self.iterations, low=0, integer=True)
        check_number("workers", self.workers, low=1, integer=True)
        check_number("plot_every", self.plot_every, low=1, integer=True)
        if self.rollout not in ("chunked", "lockstep", "serial"):
            raise ValueError(f"unknown rollout {self.rollout!r}; known: chunked, lockstep, serial")
        check_malloc(self.malloc)
        if self.malloc == "tcmalloc":
            preload_for(self.malloc)  # missing: an error before the run directory is written


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, nargs="+", default=None,
                    help="YAML config (TrainRunConfig); more files merge over the first in turn")
    ap.add_argument("--set", dest="overrides", default=None, help="YAML merged over the config")
    ap.add_argument("--resume", type=Path, default=None, help="run directory to continue")
    ap.add_argument("--run-dir", type=Path, default=None, help="new run directory")
    ap.add_argument("--workers", type=int, default=None, help="env worker processes")
    ap.add_argument("--iterations", type=int, default=None, help="total PPO iterations")
    return ap.parse_args(argv)


def resolve(args) -> tuple[TrainRunConfig, Path]:
    if args.resume is not None:
        cfg_path = args.resume / "config.yaml"
        if not (args.resume / "last.pt").is_file():
            raise SystemExit(f"train.py: error: {args.resume} holds no last.pt to resume")
        cfg = load_config(TrainRunConfig, args.config or cfg_path, args.overrides)
        run_dir = args.resume
    else:
        cfg = load_config(TrainRunConfig, args.config, args.overrides)
        run_dir = args.run_dir or REPO / "runs" / "teacher"
        if (run_dir / "last.pt").exists():
            raise SystemExit(f"train.py: error: {run_dir} already holds a run; pass --resume "
                             f"{run_dir} or another --run-dir")
    return with_counts(cfg, args), run_dir


def with_counts(cfg, args):
    """cfg with the command line's --workers and --iterations, checked, where given."""
    if args.workers is not None:
        check_number("--workers", args.workers, low=1, integer=True)
        cfg = dataclasses.replace(cfg, workers=args.workers)
    if args.iterations is not None:
        check_number("--iterations", args.iterations, low=0, integer=True)
        cfg = dataclasses.replace(cfg, iterations=args.iterations)
    return cfg


def main(argv=None):
    args = parse_args(argv)
    try:
        cfg, run_dir = resolve(args)
    except (ValueError, FileNotFoundError) as e:
        raise SystemExit(f"train.py: error: {e}")
    from training.runner import OnPolicyRunner
    text = dump_config(cfg)
    try:
        env = make_rollout_env(cfg)
    except (ValueError, FileNotFoundError) as e:  # a loss the env cannot serve, no tcmalloc
        raise SystemExit(f"train.py: error: {e}")
    if cfg.rollout != "serial" and cfg.workers > 1:
        print(f"train.py: {cfg.workers} env workers on {describe_malloc(cfg.malloc)}", flush=True)
    try:
        runner = OnPolicyRunner(env, cfg.teacher, run_dir, config_text=text,
                                extra_state=lambda: {"curriculum": env.curriculum_state(),
                                                     "env_config": dump_config(cfg.env)})
    except ValueError as e:
        env.close()
        raise SystemExit(f"train.py: error: {e}")
    try:
        if args.resume is not None:
            try:
                extra = runner.resume(run_dir / "last.pt")
            except (ValueError, FileNotFoundError) as e:  # another layout, a torn file
                raise SystemExit(f"train.py: error: cannot resume {run_dir}: {e}")
            if "curriculum" in extra and not runner.env_restored:
                try:
                    env.load_curriculum_state(extra["curriculum"])
                except ValueError as e:  # kinds or levels changed in the config
                    print(f"train.py: warning: curriculum levels restart: {e}", flush=True)
        # Only a run that starts or resumes records its config and command: a failed resume
        # leaves the run directory as it was.
        run_dir.mkdir(parents=True, exist_ok=True)
        save_config(cfg, run_dir)
        with open(run_dir / "commands.txt", "a") as f:
            f.write(f"{git_commit()} python {' '.join(shlex.quote(a) for a in sys.argv)}\n")
        # SIGTERM (kill PID) ends the run after the current iteration, with last.pt written.
        signal.signal(signal.SIGTERM, lambda *_: runner.request_stop())
        while runner.iteration < cfg.iterations and not runner.stop_requested:
            runner.learn(min(cfg.plot_every, cfg.iterations - runner.iteration))
            plot_run(run_dir)
        if runner.stop_requested:
            print(f"train.py: stopped at iteration {runner.iteration}; resume with --resume "
                  f"{run_dir}", flush=True)
    finally:
        env.close()


def make_rollout_env(cfg: TrainRunConfig, env_factory=None):
    """The env (or rollout workers) the runner drives, per cfg.rollout. env_factory: for the
    chunked workers, a picklable `(num_envs, env_ids) -> env` in place of cfg.env's LeepsEnv
    (benchmarks/worker_split.py lays the envs out by hand)."""
    from leeps_drake.vec_env import SerialVecEnv, make_vec_env
    if env_factory is not None and not (cfg.rollout == "chunked" and cfg.workers > 1):
        raise ValueError(f"an env factory needs chunked rollout workers (workers > 1); this run "
                         f"has rollout {cfg.rollout!r} on {cfg.workers} worker(s)")
    if cfg.rollout == "serial" or (cfg.rollout == "chunked" and cfg.workers <= 1):
        return SerialVecEnv(cfg.env)
    if cfg.rollout == "lockstep":
        return make_vec_env(cfg.env, cfg.workers, malloc=cfg.malloc)
    import functools

    from leeps_drake.env import LeepsEnv
    from leeps_drake.symmetry import mirror_spec
    from leeps_drake.systems.pd_controller import effective_action_range
    from leeps_drake.vec_env import check_covered, leeps_env_factory, split_envs
    from training.ppo import PPO
    from training.rollout_workers import ChunkedRolloutWorkers
    from training.teacher import build_teacher, required_groups
    t = cfg.teacher
    obs_sizes = LeepsEnv.observation_sizes(cfg.env)
    ac, est, adapt = build_teacher(obs_sizes, 12, t.policy, t.estimator, t.adaptation,
                                   t.ppo.roa.enabled)
    bounds = effective_action_range(cfg.env.scene.pd)
    mirror = mirror_spec(cfg.env) if t.ppo.mirror_loss_coef > 0 else None
    ppo = PPO(ac, t.ppo, estimator=est, adaptation=adapt, action_bounds=bounds, mirror=mirror,
              obs_sizes=obs_sizes)
    if env_factory is None:
        check_covered(cfg.env, split_envs(cfg.env.num_envs, cfg.workers))
        env_factory = functools.partial(leeps_env_factory, cfg.env)
    return ChunkedRolloutWorkers(env_factory,
                                 cfg.env.num_envs, cfg.workers, t, obs_sizes, 12,
                                 ppo.override_sizes(), required_groups(ac, est, adapt),
                                 action_bounds=bounds, mirror=mirror, malloc=cfg.malloc)


def plot_run(run_dir: Path, prog: str = "train.py") -> None:
    """Refreshes learning_curves.png; a plotting problem never stops training."""
    from training.plots import plot_progress
    try:
        plot_progress(run_dir / "progress.csv")
    except (OSError, ValueError) as e:
        print(f"{prog}: warning: learning curves not plotted: {e}", flush=True)


if __name__ == "__main__":
    main()
