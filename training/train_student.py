"""Distil a trained teacher into the depth student with DAgger on the batched Drake env.

    python training/train_student.py --teacher runs/teacher2/teacher.pt --run-dir runs/student1
                                     [--config training/configs/student.yaml ...] [--set "{yaml}"]
    python training/train_student.py --resume runs/student1 [--iterations N]

The env is the teacher's (the env config its checkpoint embeds) with depth frames on; the config
files (StudentRunConfig: env changes, backbone, DAgger settings, iterations) merge over that in
turn, then --set. The run directory holds the resolved config (config.yaml), the command lines
(commands.txt), its copy of the teacher (teacher.pt), progress.csv, learning_curves.png and
last.pt, a "student" checkpoint (`python -m leeps_drake.simulate --policy RUN_DIR/last.pt`).
SIGTERM ends the run after the current window, with last.pt written.
"""
import os

os.environ.setdefault("GOMP_SPINCOUNT", "30000")  # as training/train.py

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import shlex  # noqa: E402
import shutil  # noqa: E402
import signal  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # `python training/train_student.py` from a checkout
    sys.path.insert(0, str(REPO))

from leeps_drake.config import dump_config, load_config, override_config, save_config  # noqa
from leeps_drake.env import EnvConfig  # noqa: E402
from leeps_drake.malloc import check as check_malloc  # noqa: E402
from leeps_drake.malloc import preload_for  # noqa: E402
from training.dagger_runner import StudentRunConfig  # noqa: E402
from training.provenance import git_commit  # noqa: E402
from training.train import plot_run, with_counts  # noqa: E402

PROG = "train_student.py"


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    ap.add_argument("--teacher", type=Path, default=None,
                    help="teacher checkpoint to distil (or `teacher:` in a config file)")
    ap.add_argument("--config", type=Path, nargs="+", default=None,
                    help="YAML (StudentRunConfig) merged over the teacher's env; more files "
                    "merge in turn")
    ap.add_argument("--set", dest="overrides", default=None, help="YAML merged over the config")
    ap.add_argument("--run-dir", type=Path, default=None, help="new run directory")
    ap.add_argument("--resume", type=Path, default=None, help="run directory to continue")
    ap.add_argument("--workers", type=int, default=None, help="env worker processes")
    ap.add_argument("--iterations", type=int, default=None, help="total DAgger windows")
    return ap.parse_args(argv)


def teacher_env_config(path: Path) -> EnvConfig:
    """The env config a train.py checkpoint embeds."""
    from leeps_drake.systems.policy import checkpoint_env_config
    from training.checkpoint import load_checkpoint
    return checkpoint_env_config(load_checkpoint(path, "teacher"), path)


def _teacher_named(paths, overrides) -> Path | None:
    """The `teacher:` the config files or --set name (the last one wins), before they load."""
    import yaml
    found = None
    texts = [Path(p).read_text() for p in paths or []]
    for text in texts + ([overrides] if overrides else []):
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError:
            continue  # load_config names the problem
        if isinstance(data, dict) and isinstance(data.get("teacher"), str):
            found = Path(data["teacher"])
    return found


def resolve(args) -> tuple[StudentRunConfig, Path]:
    missing = [p for p in args.config or [] if not p.is_file()]
    if missing:
        raise ValueError(f"config file {missing[0]} does not exist")
    if args.resume is not None:
        if args.teacher is not None:
            raise ValueError("--teacher has no effect on --resume: a run labels with its own "
                             "teacher.pt")
        if not (args.resume / "last.pt").is_file():
            raise ValueError(f"{args.resume} holds no last.pt to resume")
        # The files and --set merge over the run's own resolved config.
        cfg = _merge(load_config(StudentRunConfig, args.resume / "config.yaml"), args.config,
                     args.overrides)
        run_dir = args.resume
    else:
        teacher = args.teacher or _teacher_named(args.config, args.overrides)
        if teacher is None:
            raise ValueError("no teacher: pass --teacher CHECKPOINT (or teacher: in a config)")
        if not teacher.is_file():
            raise ValueError(f"teacher checkpoint {teacher} does not exist")
        env = dataclasses.replace(teacher_env_config(teacher), depth_enabled=True)
        defaults = StudentRunConfig(teacher=str(teacher), env=env)
        cfg = _merge(defaults, args.config, args.overrides)
        if args.teacher is not None:
            cfg = dataclasses.replace(cfg, teacher=str(args.teacher))
        run_dir = args.run_dir or REPO / "runs" / "student"
        if (run_dir / "last.pt").exists():
            raise ValueError(f"{run_dir} already holds a run; pass --resume {run_dir} or "
                             f"another --run-dir")
    cfg = with_counts(cfg, args)
    check_malloc(cfg.malloc)
    if cfg.malloc == "tcmalloc" and cfg.workers > 1:
        preload_for(cfg.malloc)
    return cfg, run_dir


def _merge(cfg: StudentRunConfig, paths, overrides) -> StudentRunConfig:
    """The config files, then --set, merged over `cfg` (whose env is the teacher's)."""
    for p in map(Path, paths or []):
        cfg = override_config(cfg, p.read_text(), where=str(p))
    return override_config(cfg, overrides)


def make_env(cfg: StudentRunConfig):
    from leeps_drake.vec_env import make_vec_env
    return make_vec_env(cfg.env, cfg.workers, malloc=cfg.malloc)


def main(argv=None):
    args = parse_args(argv)
    try:
        cfg, run_dir = resolve(args)
    except (ValueError, FileNotFoundError) as e:
        raise SystemExit(f"{PROG}: error: {e}")
    from training.dagger_runner import DaggerRunner
    from training.teacher import load_teacher
    run_teacher = run_dir / "teacher.pt"  # the run's own copy (resume labels with it)
    try:
        teacher = load_teacher(run_teacher if args.resume is not None else cfg.teacher)
    except (ValueError, FileNotFoundError) as e:
        raise SystemExit(f"{PROG}: error: teacher: {e}")
    try:
        env = make_env(cfg)
    except (ValueError, FileNotFoundError) as e:
        raise SystemExit(f"{PROG}: error: {e}")
    try:
        try:
            runner = DaggerRunner(env, teacher, cfg, run_dir, extra_state=lambda: {
                "env_config": dump_config(cfg.env), "teacher_path": cfg.teacher,
                "curriculum": env.curriculum_state()})
            if args.resume is not None:
                runner.resume(run_dir / "last.pt")
        except ValueError as e:
            raise SystemExit(f"{PROG}: error: {e}")
        # Only a run that starts or resumes writes to its directory.
        run_dir.mkdir(parents=True, exist_ok=True)
        if args.resume is None and not (run_teacher.exists() and
                                        run_teacher.samefile(cfg.teacher)):
            shutil.copyfile(cfg.teacher, run_teacher)
        save_config(cfg, run_dir)
        with open(run_dir / "commands.txt", "a") as f:
            f.write(f"{git_commit()} python {' '.join(shlex.quote(a) for a in sys.argv)}\n")
        signal.signal(signal.SIGTERM, lambda *_: runner.request_stop())
        while runner.iteration < cfg.iterations and not runner.stop_requested:
            runner.learn(min(cfg.plot_every, cfg.iterations - runner.iteration))
            plot_run(run_dir, PROG)
        if runner.stop_requested:
            print(f"{PROG}: stopped at iteration {runner.iteration}; resume with --resume "
                  f"{run_dir}", flush=True)
    finally:
        env.close()


if __name__ == "__main__":
    main()
