"""Env steps/s on the system malloc against tcmalloc: pairs of processes run side by side.

    python benchmarks/malloc_ab.py [--rounds 4] [--envs 16] [--steps 500] [--kind flat]

This machine's speed drifts by 1.5x within minutes (other tenants), so one process after another
compares the drift, not the allocators. Each round here starts two fresh processes at once, one
per core, each building LeepsEnv(N envs) and timing `--steps` policy steps of random actions
after a warm-up: "system vs tcmalloc" pairs, then "system vs system" control pairs (how far two
equal processes differ side by side). Printed: every pair's rates and ratio, the median ratios.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from leeps_drake.malloc import find_tcmalloc  # noqa: E402


def child(envs: int, steps: int, kind: str) -> None:
    import dataclasses

    import numpy as np

    from leeps_drake.env import CurriculumConfig, EnvConfig, LeepsEnv
    cfg = dataclasses.replace(EnvConfig(curriculum=CurriculumConfig(kinds=[kind])),
                              num_envs=envs)
    env = LeepsEnv(cfg)
    env.reset()
    rng = np.random.default_rng(1)
    acts = rng.uniform(-1, 1, size=(64, envs, 12)).astype(np.float32)
    for i in range(max(steps // 5, 20)):
        env.step(acts[i % 64])
    t0 = time.perf_counter()
    for i in range(steps):
        env.step(acts[i % 64])
    rate = envs * steps / (time.perf_counter() - t0)
    with open("/proc/self/maps") as f:
        on_tc = "tcmalloc" in f.read()
    print(json.dumps({"rate": rate, "tcmalloc": on_tc}))


def pair(a_preload: str | None, b_preload: str | None, args) -> tuple[dict, dict]:
    cmd = [sys.executable, __file__, "--child", "--envs", str(args.envs), "--steps",
           str(args.steps), "--kind", args.kind]
    procs = []
    for preload in (a_preload, b_preload):
        env = {k: v for k, v in os.environ.items() if k != "LD_PRELOAD"}
        if preload:
            env["LD_PRELOAD"] = preload
        procs.append(subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, text=True))
    outs = [json.loads(p.communicate()[0].strip().splitlines()[-1]) for p in procs]
    return outs[0], outs[1]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--envs", type=int, default=16)
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--kind", default="flat")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(args.envs, args.steps, args.kind)
        return
    tc = find_tcmalloc()
    if tc is None:
        raise SystemExit("malloc_ab.py: error: tcmalloc not installed "
                         "(apt-get install libtcmalloc-minimal4)")
    print(f"{args.envs} {args.kind} envs per process, {args.steps} policy steps timed; "
          f"tcmalloc = {tc}")
    ab, aa = [], []
    for r in range(args.rounds):
        # Alternate which side starts first, so a start-order bias would show in the controls.
        if r % 2 == 0:
            s, t = pair(None, tc, args)
        else:
            t, s = pair(tc, None, args)
        assert t["tcmalloc"] and not s["tcmalloc"]
        ab.append(t["rate"] / s["rate"])
        x, y = pair(None, None, args)
        aa.append(y["rate"] / x["rate"])
        print(f"round {r + 1}: system {s['rate']:.0f} | tcmalloc {t['rate']:.0f} env-steps/s "
              f"({ab[-1]:.2f}x);  control: system {x['rate']:.0f} | system {y['rate']:.0f} "
              f"({aa[-1]:.2f}x)", flush=True)
    print(f"median tcmalloc / system {statistics.median(ab):.2f}x (range {min(ab):.2f}-"
          f"{max(ab):.2f}); control system / system {statistics.median(aa):.2f}x (range "
          f"{min(aa):.2f}-{max(aa):.2f})")


if __name__ == "__main__":
    main()
