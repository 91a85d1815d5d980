"""Milliseconds per make_tile, per kind; optionally saves the tiles or checks them against saved.

    python benchmarks/make_tile.py [--repeats 10] [--save tiles.npz | --compare tiles.npz]

Every reset that changes an env's tile calls make_tile (boxes, merging, shingling, height and
ceiling maps). To time a change against the code before it, run the older tree's package first
(`PYTHONPATH=<old worktree> python benchmarks/make_tile.py --save /tmp/tiles.npz`), then this one
with `--compare /tmp/tiles.npz`: it prints both timings' source and whether every tile (boxes,
heights, ceilings; 11 kinds x 5 difficulties x 4 seeds) is bit for bit the same.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

import leeps_drake
from leeps_drake.terrain.generators import GENERATORS, make_tile

FIELDS = ("box_centers", "box_sizes", "box_rotations", "height", "ceiling")
DIFFICULTIES = (0.0, 0.3, 0.5, 0.8, 1.0)
SEEDS = range(4)


def all_tiles() -> dict[str, np.ndarray]:
    out = {}
    for kind in GENERATORS:
        for d in DIFFICULTIES:
            for seed in SEEDS:
                tile = make_tile(kind, d, np.random.default_rng(seed))
                for name in FIELDS:
                    out[f"{kind}/{d}/{seed}/{name}"] = getattr(tile, name)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=10, help="tiles timed per kind")
    group = ap.add_mutually_exclusive_group()
    group.add_argument("--save", help="write every tile's arrays to this .npz")
    group.add_argument("--compare", help="check every tile against this .npz")
    args = ap.parse_args()
    print(f"leeps_drake from {leeps_drake.__file__}")
    print(f"make_tile at d = 0.5, median of {args.repeats} tiles [ms]:")
    rng = np.random.default_rng(0)
    for kind in GENERATORS:
        make_tile(kind, 0.5, rng)  # warm-up
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            make_tile(kind, 0.5, rng)
            times.append(time.perf_counter() - t0)
        print(f"  {kind:16s} {1e3 * np.median(times):6.1f}")
    if args.save:
        tiles = all_tiles()
        np.savez(args.save, **tiles)
        print(f"saved {len(tiles) // len(FIELDS)} tiles to {args.save}")
    if args.compare:
        tiles, saved = all_tiles(), np.load(args.compare)
        differ = [k for k in tiles if k not in saved.files
                  or not np.array_equal(tiles[k], saved[k])]
        print(f"{len(tiles) // len(FIELDS)} tiles against {args.compare}: "
              + ("all bit for bit the same" if not differ else
                 f"{len(differ)} arrays differ, first {differ[0]}"))


if __name__ == "__main__":
    main()
