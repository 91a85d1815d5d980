"""How often a landing foot sinks into ground built of Boxes or of Convex hulls, by layout.

    python benchmarks/hull_contact.py [--landings 40]

The env's terrain boxes are Convex hulls (env_instance: SceneGraph.ChangeShape does not move a
Box), `simulate`'s are Boxes. Drake's point contact of a sphere with a Convex measures a
penetration deeper than the sphere's radius along the line from the hull's centre, not to the
nearest face, so near the end of a long hull a deep foot is pushed sideways or through it. Here a
2 cm, 1 kg foot sphere lands (SAP, dt 0.02) at x in [0.03, 1.5] m from the end of 8 m of ground,
moving 1 m/s forward, once at 1 m/s down under a 30 N press and once at 2 m/s under 60 N, and the
count is of landings that end more than 3 cm under the top after 0.4 s. Layouts: one 8 m box; 0.5
m or 1 m pieces that abut (seams); pieces that overlap by 0.1 m (layout.shingle, what the tiles
use). First, the measurement itself: Drake's penetration of a foot 3 cm into a 3 m ground box, 10
cm from its end, for a Box and for its Convex hull. Then the price of the pieces: feet landing
straight down (2 m/s, 60 N; 2.5 m/s, 150 N) at 41 points over x in [2.0, 2.8] m, which holds two
joints of the 0.5 m pieces; a foot inside one piece near the end of the other is pushed sideways
by that one (the same measured penetration), so the count is of landings that end more than 1 cm
from where they came down.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from tests.terrain.test_terrain_seams import foot_after, foot_world  # noqa: E402
from leeps_drake.terrain.layout import shingle, slab  # noqa: E402

LENGTH, WIDTH = 8.0, 2.4  # [m] the ground


def abutting(piece: float) -> list:
    n = int(round(LENGTH / piece))
    return [slab(piece * i, piece * (i + 1), WIDTH) for i in range(n)]


LAYOUTS = {
    "one 8 m box": lambda: [slab(0.0, LENGTH, WIDTH)],
    "0.5 m pieces, abutting": lambda: abutting(0.5),
    "1 m pieces, abutting": lambda: abutting(1.0),
    "1 m pieces, 0.1 m overlap": lambda: shingle([slab(0.0, LENGTH, WIDTH)], 1.0, 0.1),
    "0.5 m pieces, 0.1 m overlap": lambda: shingle([slab(0.0, LENGTH, WIDTH)], 0.5, 0.1),
}
LANDINGS = ((-1.0, 30.0), (-2.0, 60.0))  # (vertical speed [m/s], press [N])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--landings", type=int, default=40, help="landing points along x")
    args = ap.parse_args(argv)
    if args.landings < 1:
        raise SystemExit("hull_contact.py: error: --landings must be >= 1")
    penetration_near_an_end()
    xs = np.linspace(0.03, 1.5, args.landings)
    total = len(xs) * len(LANDINGS)
    print(f"{total} landings per row: x in [0.03, 1.5] m from the ground's end, vx 1 m/s, "
          f"(vz, press) in {LANDINGS}")
    print(f"{'layout':30s} {'boxes':>5s} {'Box: sunk':>10s} {'Convex: sunk':>13s} "
          f"{'Convex: through':>16s}")
    for name, make in LAYOUTS.items():
        boxes = make()
        row = {}
        for shape in ("box", "hull"):
            ends = [foot_after(boxes, [x, 0.3, 0.021], [(0.4, [0.0, 0.0, -press])], shape,
                               velocity=[1.0, 0.0, vz])[2]
                    for x in xs for vz, press in LANDINGS]
            row[shape] = np.asarray(ends)
        print(f"{name:30s} {len(boxes):5d} {np.sum(row['box'] < -0.03):6d}/{total} "
              f"{np.sum(row['hull'] < -0.03):9d}/{total} {np.sum(row['hull'] < -0.5):12d}/{total}",
              flush=True)
    joint_kicks()


def penetration_near_an_end() -> None:
    from pydrake.math import RigidTransform
    c, s = np.array([1.5, 0.0, -0.5]), np.array([3.0, 2.4, 1.0])
    print("a foot 3 cm into a 3 m ground box, 10 cm from its end (true: depth 0.05 m, up):")
    for name, shape in (("Box", "box"), ("Convex hull", "hull")):
        builder, plant, _, foot, _ = foot_world([(c, s, np.eye(3))], shape)
        context = plant.GetMyMutableContextFromRoot(builder.Build().CreateDefaultContext())
        plant.SetFreeBodyPose(context, foot, RigidTransform([0.1, 0.0, -0.03]))
        pair = plant.get_geometry_query_input_port().Eval(context).ComputePointPairPenetration()[0]
        n = pair.nhat_BA_W * np.sign(pair.nhat_BA_W[2] or 1.0)  # the sign depends on the order
        print(f"  {name:12s} depth {pair.depth:.3f} m along ({n[0]:+.2f}, {n[1]:+.2f}, "
              f"{n[2]:+.2f})")


def joint_kicks() -> None:
    xs = np.linspace(2.0, 2.8, 41)
    print(f"\nstraight-down landings at {len(xs)} points over x in [2.0, 2.8] m "
          f"(two joints of the 0.5 m pieces), Convex hulls:")
    print(f"{'layout':30s} {'landing':>16s} {'moved > 1 cm':>13s} {'most [cm]':>10s}")
    for name in ("one 8 m box", "0.5 m pieces, 0.1 m overlap"):
        boxes = LAYOUTS[name]()
        for vz, press in ((-2.0, 60.0), (-2.5, 150.0)):
            dx = np.abs([foot_after(boxes, [x, 0.3, 0.021], [(0.3, [0.0, 0.0, -press])], "hull",
                                    velocity=[0.0, 0.0, vz])[0] - x for x in xs])
            print(f"{name:30s} {vz:5.1f} m/s {press:4.0f} N {np.sum(dx > 0.01):8d}/{len(xs)} "
                  f"{100 * dx.max():10.1f}", flush=True)


if __name__ == "__main__":
    main()
