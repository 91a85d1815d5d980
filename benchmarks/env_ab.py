"""The env at another git revision against the working tree, interleaved in one process.

    python benchmarks/env_ab.py --old REV [--envs 16] [--kind flat] [--actions random|zero]
        [--policy runs/teacher2/last.pt] [--rounds 24] [--chunk 25]

This machine's speed moves by 20-40% between processes minutes apart, so two versions timed
in turn in fresh processes cannot show a change of a few percent. Here both live in one
process: REV's `leeps_drake` is extracted (git archive) under the name `leeps_drake_old`, each
version builds the same envs from the same config, and the two step in alternating chunks of
`--chunk` policy steps (the order swapped every round; the first 2 rounds are warm-up). The
actions are the same for both: uniform random or zero (`--actions`, on `--kind` terrain), or
the teacher's Gaussian on each env's own observations with the same noise seed (`--policy`: the
checkpoint's env config and curriculum, worker 0's kinds and levels). Prints the time per
env-step of each, old / new, and whether the two kept bitwise the same states and gave bitwise
the same observations and rewards at the end of every chunk (a change that should not alter
them must print True twice).
"""
from __future__ import annotations

import argparse
import dataclasses
import importlib
import re
import shutil
import subprocess
import sys
import tempfile
import time
import typing
from pathlib import Path

import torch  # before pydrake, as train.py imports them
import numpy as np
import yaml

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))


def extract_old(rev: str, into: Path) -> str:
    """REV's leeps_drake as the package `leeps_drake_old` under `into` (its models/ beside it,
    as robot.py finds them); returns REV's short hash."""
    try:
        short = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", rev], check=True,
                               capture_output=True, text=True).stdout.strip()
    except subprocess.CalledProcessError:
        raise SystemExit(f"env_ab.py: error: {rev!r} is not a git revision of {REPO}")
    archive = subprocess.run(["git", "-C", str(REPO), "archive", short, "leeps_drake", "models"],
                             check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    (into / "leeps_drake").rename(into / "leeps_drake_old")
    for f in (into / "leeps_drake_old").rglob("*.py"):
        f.write_text(re.sub(r"\bleeps_drake\b", "leeps_drake_old", f.read_text()))
    return short


def _known_fields(data: dict, old_schema, new_default, prefix: str = ""):
    """`data` (a config as YAML data) without the fields old_schema lacks, and their names; a
    dropped field must hold new_default's value (else SystemExit: the versions differ)."""
    old_hints = typing.get_type_hints(old_schema)
    out, dropped = {}, []
    for key, value in data.items():
        default = getattr(new_default, key, None)
        if key not in old_hints:
            if dataclasses.is_dataclass(default):
                default = dataclasses.asdict(default)
            if value != default:
                raise SystemExit(f"env_ab.py: error: {prefix}{key} = {value!r} has no field in "
                                 f"the old version")
            dropped.append(prefix + key)
        elif dataclasses.is_dataclass(old_hints[key]) and isinstance(value, dict):
            out[key], more = _known_fields(value, old_hints[key], default, f"{prefix}{key}.")
            dropped += more
        else:
            out[key] = value
    return out, dropped


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", required=True, help="git revision to compare the working tree with")
    ap.add_argument("--envs", type=int, default=16)
    ap.add_argument("--kind", default="flat", help="terrain kind (without --policy)")
    ap.add_argument("--actions", choices=("random", "zero"), default="random")
    ap.add_argument("--policy", type=Path, default=None,
                    help="a teacher checkpoint: its actions on its env config instead")
    ap.add_argument("--rounds", type=int, default=24)
    ap.add_argument("--chunk", type=int, default=25)
    args = ap.parse_args(argv)
    if args.envs < 1 or args.rounds < 3 or args.chunk < 1:
        raise SystemExit("env_ab.py: error: need --envs >= 1, --rounds >= 3, --chunk >= 1")
    if args.policy is not None and not args.policy.is_file():
        raise SystemExit(f"env_ab.py: error: policy file {args.policy} does not exist")
    torch.set_num_threads(1)
    tmp = Path(tempfile.mkdtemp(prefix="env_ab_"))
    try:
        run(args, tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def run(args, tmp: Path) -> None:
    short = extract_old(args.old, tmp)
    sys.path.insert(0, str(tmp))
    from leeps_drake import env as new_env
    from leeps_drake.config import dump_config
    old_env = importlib.import_module("leeps_drake_old.env")
    old_config = importlib.import_module("leeps_drake_old.config")

    n = args.envs
    if args.policy is not None:
        from leeps_drake.systems.policy import load_policy_checkpoint
        ckpt = load_policy_checkpoint(args.policy)
        cfg = dataclasses.replace(ckpt.env_config, num_envs=n)
        what = f"the teacher's actions ({args.policy}, iteration {ckpt.iteration})"
    else:
        ckpt = None
        cfg = new_env.EnvConfig(num_envs=n,
                                curriculum=new_env.CurriculumConfig(kinds=[args.kind]))
        what = f"{args.actions} actions on {args.kind}"
    # The same config in the old version's classes, through its YAML; fields the old version
    # does not have are dropped only if they hold their defaults (it behaved so without them).
    data, dropped = _known_fields(yaml.safe_load(dump_config(cfg)), old_env.EnvConfig,
                                  new_env.EnvConfig())
    if dropped:
        print(f"fields {args.old} lacks, at their defaults here: {', '.join(dropped)}")
    old_cfg = old_config.override_config(old_env.EnvConfig(), yaml.safe_dump(data))
    envs = {"old": old_env.LeepsEnv(old_cfg, env_ids=np.arange(n)),
            "new": new_env.LeepsEnv(cfg, env_ids=np.arange(n))}
    obs = {k: e.reset() for k, e in envs.items()}
    noise = {k: torch.Generator().manual_seed(0) for k in envs}
    rng = np.random.default_rng(0)
    amp = 1.0 if args.actions == "random" else 0.0
    spent = {k: 0.0 for k in envs}
    rewards = {k: None for k in envs}
    same = same_out = True
    for r in range(args.rounds):
        actions = rng.uniform(-amp, amp, (args.chunk, n, 12))
        for k in (("old", "new") if r % 2 else ("new", "old")):
            env = envs[k]
            for i in range(args.chunk):
                a = (ckpt.teacher.act_on_env(obs[k], noise[k]).numpy() if ckpt is not None
                     else actions[i])
                t0 = time.perf_counter()
                obs[k], rewards[k], *_ = env.step(a)
                if r >= 2:
                    spent[k] += time.perf_counter() - t0
        # NaN equal to NaN: a broken env's state (reset at its next step) is no difference.
        same &= bool(np.array_equal(envs["old"].q_full, envs["new"].q_full, equal_nan=True))
        # Each chunk's last step: every observation group and the rewards.
        same_out &= obs["old"].keys() == obs["new"].keys() and all(
            np.array_equal(obs["old"][g], obs["new"][g], equal_nan=True) for g in obs["new"]
        ) and bool(np.array_equal(rewards["old"], rewards["new"], equal_nan=True))
    steps = (args.rounds - 2) * args.chunk * n
    old_us, new_us = (1e6 * spent[k] / steps for k in ("old", "new"))
    print(f"{n} envs, {what}; {args.rounds - 2} rounds of {args.chunk} steps after 2 warm-up")
    print(f"old ({short}) {old_us:.0f} us per env-step, new (working tree) {new_us:.0f}; "
          f"old / new {old_us / new_us:.3f}; states bitwise the same: {same}; observations "
          f"and rewards (each chunk's last step) bitwise the same: {same_out}")


if __name__ == "__main__":
    main()
