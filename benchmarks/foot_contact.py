"""How a teacher's robots touch the terrain: what sends env-steps to ContactResults, how deep feet sink.

    python benchmarks/foot_contact.py [--policy runs/teacher2/last.pt] [--kinds flat,stairs]
        [--envs 10] [--steps 300] [--set "{scene: {physics: {sap_near_rigid_threshold: 0.03}}}"]

Per terrain kind (one Drake world of `--envs` robots, every tile at the difficulty of the kind's
mean training level in the checkpoint's curriculum, no level changes; actions sampled from the
teacher's Gaussian as in training), at every env-step's contact read (just before its last
physics step, whose contacts SAP solves from the geometry there and ContactResults report):

* "exact": the share of env-steps whose generalized contact forces the feet alone do not explain
  (contacts.py residual above the env's contact_tolerance), which LeepsEnv then reads from
  ContactResults, split into "body" (ContactResults has a trunk, thigh or calf pair carrying
  more than BODY_CONTACT_FORCE, as the env counts one: the fallback was needed; before
  2026-12-25 any pair counted) and "feet only" (a false alarm), and of the false alarms the share where a
  foot touched two terrain pieces at once (layout.MAX_PIECE cuts; their contact normals are not
  vertical near a piece's end);
* foot penetration: the depth Drake reports for every foot-terrain contact pair, and the height
  of every touching foot's centre above the height-map cell under it (quantiles, mm; at rest
  on flat ground the centre is at the 20 mm radius);
* calf contacts: the share of env-steps with a calf touching the terrain, and the height of that
  leg's foot centre above the terrain under it then (the foot sphere's radius is 20 mm: a centre
  below 20 mm is a foot sunk into the ground).

The figures depend on the policy (its touchdown speeds) and on the physics time step; training
need not be paused for them, only for the timing figures of other benchmarks.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import torch  # before pydrake, as train.py imports them
import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

import leeps_drake.env as env_module  # noqa: E402
from leeps_drake import observations as obs_mod  # noqa: E402
from leeps_drake.env import LeepsEnv  # noqa: E402
from leeps_drake.env_instance import BODY_CONTACT_FORCE, FOOT_SLOTS  # noqa: E402
from leeps_drake.robot import CALF_NAMES, FOOT_RADIUS  # noqa: E402
from leeps_drake.systems.scan_dots import sample_maps  # noqa: E402

# EnvWorld._slot: (robot, j), j < FOOT_SLOTS a foot, FOOT_SLOTS the trunk, + 1 a thigh or calf


def kind_levels(state: dict) -> dict[str, int]:
    """The rounded mean level of each kind over a checkpoint's curriculum parts."""
    levels: dict[str, list[int]] = {}
    for part in state:
        kinds = list(part["kinds"])
        for k, lv in zip(np.asarray(part["kind_index"]), np.asarray(part["levels"])):
            levels.setdefault(kinds[int(k)], []).append(int(lv))
    return {k: int(round(float(np.mean(v)))) for k, v in levels.items()}


def step_start_feet(env) -> np.ndarray:
    """(N, 4, 3) foot centres (tile frame) at the start of the control period's last physics
    step, whose geometry SAP's contact set and ContactResults belong to (LeepsEnv reads them
    just before that step: env._q_start)."""
    q = env._q_start
    R, q_j, p = obs_mod.quat_to_matrix(q[:, 0:4]), q[:, env._qi], q[:, 4:7]
    return np.einsum("nij,nkj->nki", R, obs_mod.foot_positions_base(q_j)) + p[:, None, :]


class Tally:
    """What `measure` counts, filled at each env-step's contact read (before its last step)."""

    def __init__(self):
        self.counts = dict(steps=0, exact=0, body=0, two_pieces=0, calf_steps=0)
        self.depths, self.foot_heights, self.calf_heights = [], [], []
        self._calf_world, self._calf = None, {}  # calf body index -> (robot, leg)

    def calf_bodies(self, world) -> dict[int, tuple[int, int]]:
        if world is not self._calf_world:  # a world rebuilt for a bigger pool has new bodies
            plant = world.plant
            self._calf_world, self._calf = world, {
                int(plant.GetBodyByName(name, h.model).index()): (k, j)
                for k, h in enumerate(world.handles) for j, name in enumerate(CALF_NAMES)}
        return self._calf

    def add(self, env, residual: np.ndarray, failed: np.ndarray) -> None:
        if failed.any():  # the world's contact solve failed: nothing to read (or count)
            return
        world = env.worlds[0]
        slot, calf = world._slot, self.calf_bodies(world)
        n = env.num_envs
        results = world._contact_port.Eval(world.plant_context)
        body = np.zeros(n, bool)
        feet = [dict() for _ in range(n)]  # foot -> number of terrain pairs it is in
        calf_legs = [set() for _ in range(n)]
        for c in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(c)
            for b in (int(info.bodyA_index()), int(info.bodyB_index())):
                s = slot[b]
                if s is None:
                    continue
                k, j = s
                if j < FOOT_SLOTS:
                    feet[k][j] = feet[k].get(j, 0) + 1
                    self.depths.append(info.point_pair().depth)
                elif np.linalg.norm(info.contact_force()) > BODY_CONTACT_FORCE:  # as the env
                    body[k] = True
                if b in calf:
                    calf_legs[k].add(calf[b][1])
        exact = ~(residual <= env.cfg.contact_tolerance)  # as LeepsEnv._read_contacts
        foot_w = step_start_feet(env)
        ground = sample_maps(env.height_maps, env.grid, foot_w[..., 0], foot_w[..., 1])
        c = self.counts
        for k in range(n):
            c["steps"] += 1
            if exact[k]:
                c["exact"] += 1
                c["body"] += int(body[k])
                c["two_pieces"] += int(not body[k] and max(feet[k].values(), default=0) > 1)
            self.foot_heights += [foot_w[k, j, 2] - ground[k, j] for j in feet[k]]
            if calf_legs[k]:
                c["calf_steps"] += 1
                self.calf_heights += [foot_w[k, j, 2] - ground[k, j] for j in calf_legs[k]]


def measure(ckpt, kind: str, level: int, num_envs: int, steps: int, seed: int = 0) -> dict:
    cur = ckpt.env_config.curriculum
    # Every tile at the level's difficulty, no level changes (the evaluation path).
    cur = dataclasses.replace(cur, kinds=[kind], kind_weights={}, level_jitter=0.0,
                              eval_difficulty=level / max(cur.num_levels - 1, 1))
    cfg = dataclasses.replace(ckpt.env_config, num_envs=num_envs, robots_per_world=num_envs,
                              curriculum=cur, seed=seed)
    if cfg.exact_contacts:
        raise ValueError("exact_contacts is on: every env-step reads ContactResults, there is "
                         "no foot-force estimate to measure")
    env = LeepsEnv(cfg, env_ids=np.arange(num_envs))
    noise = torch.Generator().manual_seed(seed)
    tally = Tally()
    residual = np.full(num_envs, np.nan)  # NaN (-> exact) if the solve raised, as in the env
    solve = env_module.foot_forces_from_generalized
    read = env._read_contacts

    def keep_residual(*args, **kwargs):
        out, res = solve(*args, **kwargs)
        residual[:] = res
        return out, res

    def read_and_tally(failed):
        residual[:] = np.nan
        read(failed)
        tally.add(env, residual, failed)

    env_module.foot_forces_from_generalized = keep_residual
    env._read_contacts = read_and_tally
    try:
        obs = env.reset()
        for _ in range(steps):
            a = ckpt.teacher.act_on_env(obs, noise)
            obs, *_ = env.step(a.numpy())
    finally:
        env_module.foot_forces_from_generalized = solve
    return {**tally.counts, "depths": np.asarray(tally.depths),
            "foot_heights": np.asarray(tally.foot_heights),
            "calf_heights": np.asarray(tally.calf_heights)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", type=Path, default=REPO / "runs/teacher2/last.pt")
    ap.add_argument("--kinds", default=None, help="comma list; default: the run's kinds")
    ap.add_argument("--envs", type=int, default=10)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--set", dest="overrides", default=None,
                    help="YAML merged over the checkpoint's env config (EnvConfig keys)")
    args = ap.parse_args(argv)
    if args.envs < 1 or args.steps < 1:
        raise SystemExit("foot_contact.py: error: --envs and --steps must be >= 1")
    if not args.policy.is_file():
        raise SystemExit(f"foot_contact.py: error: policy file {args.policy} does not exist")
    torch.set_num_threads(1)
    from leeps_drake.systems.policy import load_policy_checkpoint
    from training.checkpoint import load_checkpoint
    try:
        ckpt = load_policy_checkpoint(args.policy, args.overrides)
    except ValueError as e:
        raise SystemExit(f"foot_contact.py: error: {e}")
    parts = load_checkpoint(args.policy, "teacher").get("extra", {}).get("curriculum")
    if not parts:
        raise SystemExit(f"foot_contact.py: error: {args.policy} holds no curriculum state "
                         f"(not written by training/train.py)")
    levels = kind_levels(parts)
    kinds = args.kinds.split(",") if args.kinds else list(levels)
    unknown = [k for k in kinds if k not in levels]
    if unknown:
        raise SystemExit(f"foot_contact.py: error: kinds {unknown} are not in the checkpoint's "
                         f"curriculum {sorted(levels)}")
    print(f"{args.policy} (iteration {ckpt.iteration}); {args.envs} envs in one world, "
          f"{args.steps} steps, sampled actions; physics time step "
          f"{ckpt.env_config.scene.physics.time_step} s, SAP near-rigid threshold "
          f"{ckpt.env_config.scene.physics.sap_near_rigid_threshold}; foot radius "
          f"{1000 * FOOT_RADIUS:.0f} mm" + (f"; --set {args.overrides}" if args.overrides else ""))
    print(f"{'kind':16s} {'level':>5s} {'exact':>6s} {'body':>5s} {'feet only':>9s} "
          f"{'2 pieces':>8s} | {'foot depth mm q50/q90/q99':>25s} | "
          f"{'foot centre mm q1/q10/q50':>25s} | {'calf':>5s} "
          f"{'foot centre mm q10/q50':>22s}")
    for kind in kinds:
        try:
            r = measure(ckpt, kind, levels[kind], args.envs, args.steps)
        except ValueError as e:
            raise SystemExit(f"foot_contact.py: error: {e}")
        n = max(r["steps"], 1)
        d = np.quantile(r["depths"], [0.5, 0.9, 0.99]) * 1000 if len(r["depths"]) else [np.nan] * 3
        f = (np.quantile(r["foot_heights"], [0.01, 0.1, 0.5]) * 1000 if len(r["foot_heights"])
             else [np.nan] * 3)
        h = (np.quantile(r["calf_heights"], [0.1, 0.5]) * 1000 if len(r["calf_heights"])
             else [np.nan] * 2)
        false_alarms = r["exact"] - r["body"]
        print(f"{kind:16s} {levels[kind]:5d} {r['exact'] / n:6.2f} {r['body'] / n:5.2f} "
              f"{false_alarms / n:9.2f} {r['two_pieces'] / max(false_alarms, 1):8.2f} | "
              f"{d[0]:7.1f} {d[1]:7.1f} {d[2]:9.1f} | {f[0]:7.1f} {f[1]:7.1f} {f[2]:9.1f} | "
              f"{r['calf_steps'] / n:5.2f} "
              f"{h[0]:10.1f} {h[1]:11.1f}", flush=True)


if __name__ == "__main__":
    main()
