"""What a reset's new tile costs: SceneGraph.ChangeShape per call against the world's size, and
EnvWorld.set_tile per kind, reshaping every slot (as before) against only the slots that change.

    python benchmarks/tile_swap.py [--robots 10] [--tiles 12]

A world holds robots_per_world robots (10 in the teacher config), each with its own pool; a
tile of one kind follows another of the same kind at the same or the next level, as in
training. Prints, per kind, the boxes per tile, the share of them already in place, and the
milliseconds per set_tile both ways.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from leeps_drake.config import SceneConfig
from leeps_drake.env import pool_size_for
from leeps_drake.env_instance import EnvWorld, box_hull, box_keys
from leeps_drake.terrain.generators import GENERATORS, make_tile


def pour_every_slot(world: EnvWorld, k: int, tile) -> None:
    """The former set_tile: slot j gets box j, every slot up to the larger of the two tiles."""
    held = world._slot_keys[k]
    used = sum(key is not None for key in held)
    keys = box_keys(tile)
    for j in range(max(tile.num_boxes, used)):
        if j < tile.num_boxes:
            world._reshape(k, j, box_hull(tile.box_centers[j] + world.offsets[k],
                                          tile.box_sizes[j], tile.box_rotations[j]))
            held[j] = keys[j]
        else:
            world._reshape(k, j, world._parked(k, j))
            held[j] = None


def tile_sequence(kind: str, n: int, rng) -> list:
    levels = np.clip(np.cumsum(rng.integers(-1, 2, n)) + 4, 0, 9)
    return [make_tile(kind, level / 9.0, rng) for level in levels]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=10, help="robots per world")
    ap.add_argument("--tiles", type=int, default=12, help="tiles poured per kind and method")
    args = ap.parse_args()

    print("ChangeShape per call against the world's size (one robot's box reshaped):")
    probe = make_tile("flat", 0.0, np.random.default_rng(0))
    hull = box_hull(probe.box_centers[0], probe.box_sizes[0], probe.box_rotations[0])
    for robots, pool in [(1, 24), (args.robots, 24), (args.robots, 112)]:
        world = EnvWorld(SceneConfig(), [pool] * robots)
        t0 = time.perf_counter()
        for r in range(200):
            world._reshape(0, r % pool, hull)
        dt = (time.perf_counter() - t0) / 200
        print(f"  {robots:3d} robots x {pool:3d} boxes: {dt * 1e6:7.0f} us")

    print(f"\nset_tile per kind, {args.robots} robots per world, {args.tiles} tiles each:")
    print(f"  {'kind':16s} {'boxes':>5s} {'in place':>8s} {'every slot':>10s} {'changed':>8s}"
          f" {'ratio':>6s}")
    total_old = total_new = 0.0
    for kind in GENERATORS:
        pool = pool_size_for(kind)
        world = EnvWorld(SceneConfig(), [pool] * args.robots)
        rng = np.random.default_rng(1)
        tiles = tile_sequence(kind, args.tiles, rng)
        times = {}
        methods = (("old", lambda k, tile: pour_every_slot(world, k, tile)),
                   ("new", world.set_tile))
        for name, pour in methods:
            for k in range(args.robots):  # every robot of the world holds a tile of the kind
                world.set_tile(k, tiles[-1 - k % len(tiles)])
            t0 = time.perf_counter()
            for tile in tiles:
                pour(0, tile)
            times[name] = (time.perf_counter() - t0) / len(tiles)
        shared = [len(set(box_keys(a)) & set(box_keys(b))) / b.num_boxes
                  for a, b in zip(tiles, tiles[1:])]
        total_old += times["old"]
        total_new += times["new"]
        boxes = np.mean([t.num_boxes for t in tiles])
        print(f"  {kind:16s} {boxes:5.0f} {np.mean(shared):8.2f} {times['old'] * 1e3:8.1f} ms"
              f" {times['new'] * 1e3:5.1f} ms {times['new'] / times['old']:6.2f}")
    print(f"  {'all kinds':16s} {'':5s} {'':8s} {total_old * 1e3:8.1f} ms {total_new * 1e3:5.1f} ms"
          f" {total_new / total_old:6.2f}")


if __name__ == "__main__":
    main()
