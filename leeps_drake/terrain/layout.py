"""Box helpers and the course layout: start platform, obstacles chained along +x, landing.

An `Obstacle` is a set of boxes in a local frame whose x = 0 is its entry edge (where the platform
before it ends) and x = ``length`` its exit edge; it enters and leaves at ground height z = 0 and
spans the course width centred on y = 0. `assemble_tile` puts a start platform before it, a
landing platform after it and the target on the landing; the same call chains several obstacles
with flat spacers for a combined course.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from leeps_drake.terrain.heightmap import FLOOR_Z, GridSpec
from leeps_drake.terrain.tile import TILE_GRID, Tile

IDENTITY = np.eye(3)
# [m] How far a lower box reaches under the higher box at a riser or wall. A lower box that ends
# at the foot of a higher one leaves a seam there: a foot that sinks into the lower box deeper
# than its distance to the higher one's face is pushed sideways by both boxes and never up, and
# stays. The teacher's stairs episodes ended so, a foot 3 cm down in the seam at the bottom of a
# riser (at iteration 33397, 2 of the 9 failures in 32 episodes at d = 0.5); in Drake a 2 cm,
# 1 kg foot sphere 3 cm down in such a seam stays there against a 60 N lift, and rises out at
# 15 N where the lower box goes on under the riser (tests/terrain/test_terrain_seams.py). The
# lower box's own end then lies buried in the higher box.
UNDERLAP = 0.04
# [m] Longest box along its own x, and how much neighbouring pieces of a longer one overlap. The
# env's terrain boxes are Convex hulls (env_instance), and Drake's point contact of a sphere with
# a Convex measures a penetration deeper than the sphere's radius along the line from the hull's
# centre, not to the nearest face: a foot 3 cm into a 3 m ground box 10 cm from its end got depth
# 0.124 m along (-0.95, 0, 0.32) instead of 0.05 m straight up. Feet at dt 0.02 sink that far on
# hard landings. Dropped at 1-2 m/s onto the first 1.5 m of an 8 m ground box, 19 of 80 foot
# spheres fell through it (a Box: 0 of 80); cut into 0.5 m pieces that abut, 3 of 80 sank more
# than 3 cm (9 of 80 for Boxes: the seams trap); cut into 0.5 m pieces that overlap by 0.1 m, 0 of
# 80 for both (benchmarks/hull_contact.py). Pieces overlap, so a foot crosses no seam.
# (Layout.max_piece and piece_overlap.) The teacher at iteration 34120, unchanged, did better on
# the cut tiles (16 episodes each, d = 0.11 and 0.22): stepping stones 0.12, 0.25 -> 0.50, 0.31,
# gap 0.56, 0.19 -> 0.88, 0.56, barrier 0.56, 0.19 -> 0.75, 0.12. The price: a foot inside one
# piece near the other's end at a joint is pushed sideways by that one (up to 8 cm; flat training
# success 0.99 -> 0.92-0.95). Exact contact needs Boxes (README's physics notes).
MAX_PIECE = 0.5
PIECE_OVERLAP = 0.1
# Bottom of a box that a lower one reaches under: a millimetre above the floor (within
# heightmap.SUPPORT_GAP, so no map changes), so that merge_coplanar does not drop the lower box's
# piece under it as lying inside it before fusing that piece with the rest of the lower box.
RAISED_BOTTOM = FLOOR_Z + 0.001


@dataclass(frozen=True)
class Layout:
    """Where the platforms, start and target go around the obstacles."""

    start_back: float = 1.0  # [m] start platform behind the start point (x = 0)
    run_up: float = 1.5  # [m] flat ground from the start point to the first obstacle
    spacer: float = 1.5  # [m] flat ground between chained obstacles
    landing: float = 2.5  # [m] landing platform after the last obstacle
    target_past_exit: float = 1.5  # [m] target distance past the last obstacle's exit edge
    width: float = 2.4  # [m] course width, y in [-width/2, width/2]; beyond it lies the pit
    grid_margin: float = 0.5  # [m] grid beyond the landing's end when a course outgrows TILE_GRID
    max_piece: float = MAX_PIECE  # [m] longest box along its own x; inf: no cuts
    piece_overlap: float = PIECE_OVERLAP  # [m] overlap of neighbouring pieces of a cut box


LAYOUT = Layout()


@dataclass(frozen=True)
class Obstacle:
    """Boxes of one obstacle, local frame: x from the entry edge, ground z = 0, y centred."""

    centers: np.ndarray  # (K, 3) [m] box centres
    sizes: np.ndarray  # (K, 3) [m] full box sizes
    rotations: np.ndarray  # (K, 3, 3) R_WB
    length: float  # [m] entry edge to exit edge along +x
    critical_name: str  # e.g. "gap width [m]"
    critical_dimension: float  # [m] or [rad], see ranges.py


def column(x0: float, x1: float, y0: float, y1: float, top: float,
           bottom: float = FLOOR_Z) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An axis-aligned box over [x0, x1] x [y0, y1] x [bottom, top]: (centre, size, R)."""
    lo, hi = np.array([x0, y0, bottom]), np.array([x1, y1, top])
    return 0.5 * (lo + hi), hi - lo, IDENTITY


def slab(x0: float, x1: float, width: float, top: float = 0.0):
    """A solid ground block across the course, standing on the floor, top at ``top``."""
    return column(x0, x1, -0.5 * width, 0.5 * width, top)


def rot_y(angle: float) -> np.ndarray:
    """R_WB of a rotation about +y; rot_y(-a) tilts the box's +x axis upward by a."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R_WB = Rz(yaw) Ry(pitch) Rx(roll), Drake's RollPitchYaw convention."""
    cr, sr, cp, sp, cy, sy = (np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch),
                              np.cos(yaw), np.sin(yaw))
    Rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    Ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return Rz @ Ry @ Rx


def top_height(center, size, rotation) -> float:
    """Highest z of a (possibly rotated) box: its highest corner."""
    return float(center[2] + 0.5 * np.abs(rotation[2]) @ size)


def stack(boxes: list) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(K, 3) centres, (K, 3) sizes, (K, 3, 3) rotations from (centre, size, R) triples."""
    return (np.array([b[0] for b in boxes], dtype=float).reshape(-1, 3),
            np.array([b[1] for b in boxes], dtype=float).reshape(-1, 3),
            np.array([b[2] for b in boxes], dtype=float).reshape(-1, 3, 3))


def merge_coplanar(boxes: list, tol: float = 1e-9) -> list:
    """Fuses axis-aligned boxes that touch along x or y and share the other two extents, and
    drops those inside another.

    Two ground slabs that abut at the same height leave a seam whose edge contact normals point
    back against a foot sliding over it: at dt 0.02 a foot sphere sinks about a centimetre and
    snags there (our first teacher stopped at the seam 1.5 m ahead on flat ground). The union,
    and so every height and ceiling map, is unchanged; rotated boxes are kept as they are.
    """
    rotated = [b for b in boxes if not np.array_equal(b[2], IDENTITY)]
    lohi = np.array([np.concatenate([c - 0.5 * s, c + 0.5 * s]) for c, s, R in boxes
                     if np.array_equal(R, IDENTITY)]).reshape(-1, 6)
    # A box inside another (a zero-height rough cell in its slab) only adds seams. inside[j, k]:
    # box k lies in box j; of two equal boxes the later one goes.
    lo, hi = lohi[:, :3], lohi[:, 3:]
    inside = (np.all(lo[:, None] <= lo[None] + tol, axis=2)
              & np.all(hi[None] <= hi[:, None] + tol, axis=2))
    equal = np.all(np.abs(lohi[:, None] - lohi[None]) <= tol, axis=2)
    earlier = np.tri(len(lohi), k=-1, dtype=bool).T  # earlier[j, k]: j < k
    np.fill_diagonal(inside, False)
    lohi = split_t_junctions(list(lohi[~np.any(inside & (earlier | ~equal), axis=0)]), tol)
    merged = True
    while merged:
        merged = False
        for axis in (0, 1):
            # Boxes that may fuse along `axis` share their extents on the other two axes (a
            # fusion leaves those unchanged, so the keys hold for the whole pass).
            others = [k for k in range(6) if k % 3 != axis]
            keys = [tuple(np.round(b[others], 9)) for b in lohi]
            order = sorted(range(len(lohi)), key=lambda i: (keys[i], lohi[i][axis]))
            out, out_keys = [], []
            for i in order:
                b = lohi[i]
                if out and out_keys[-1] == keys[i] and b[axis] <= out[-1][axis + 3] + tol:
                    out[-1][axis + 3] = max(out[-1][axis + 3], b[axis + 3])
                    merged = True
                else:
                    out.append(b)
                    out_keys.append(keys[i])
            lohi = out
    return [(0.5 * (b[:3] + b[3:]), b[3:] - b[:3], IDENTITY) for b in lohi] + rotated


def shingle(boxes: list, max_piece: float = MAX_PIECE, overlap: float = PIECE_OVERLAP) -> list:
    """Cuts every box longer than ``max_piece`` along its own x axis (a rotated one, such as a
    ramp, along its tilted x) into equal pieces at most that long that overlap their neighbours
    by ``overlap``; the union, and so every map, is unchanged."""
    if not max_piece > overlap >= 0.0:
        raise ValueError(f"shingle needs max_piece > overlap >= 0, got {max_piece}, {overlap}")
    out = []
    for c, s, R in boxes:
        if s[0] <= max_piece + 1e-9:
            out.append((c, s, R))
            continue
        n = int(np.ceil((s[0] - overlap) / (max_piece - overlap) - 1e-9))
        step = (s[0] - overlap) / n  # piece k covers [k step, (k + 1) step + overlap] of [0, s_x]
        axis = np.asarray(R)[:, 0]
        for k in range(n):
            a, b = k * step, min(s[0], (k + 1) * step + overlap)
            out.append((c + (0.5 * (a + b) - 0.5 * s[0]) * axis,
                        np.array([b - a, s[1], s[2]]), R))
    return out


def split_t_junctions(lohi: list, tol: float = 1e-9) -> list:
    """Splits boxes ([lo(3), hi(3)] rows) at a T-junction so that the pieces can fuse.

    Where two boxes with the same z extent abut along x (or y) but one is narrower across (a log
    meeting a platform at its height), the wider one is cut at the narrower one's side edges.
    merge_coplanar then fuses the matching strips into one box through the junction, so a foot
    crossing it meets no face; the cuts leave seams along the direction of travel instead.
    """
    boxes = [np.array(b, dtype=float) for b in lohi]
    while True:
        pair = _first_t_junction(np.array(boxes).reshape(-1, 6), tol)
        if pair is None:
            return boxes
        axis, i, j = pair
        across = 1 - axis
        a, b = boxes[i], boxes[j]
        lo = max(a[across], b[across])
        hi = min(a[across + 3], b[across + 3])
        for k in (i, j):  # cut each box at the other's edges inside its span
            box = boxes[k]
            cuts = [c for c in (lo, hi) if box[across] + tol < c < box[across + 3] - tol]
            if cuts:
                edges = [box[across], *cuts, box[across + 3]]
                pieces = []
                for e0, e1 in zip(edges[:-1], edges[1:]):
                    piece = box.copy()
                    piece[across], piece[across + 3] = e0, e1
                    pieces.append(piece)
                boxes[k] = pieces[0]
                boxes.extend(pieces[1:])


def _first_t_junction(B: np.ndarray, tol: float):
    """(axis, i, j) of the first pair, in (axis, i, j) order, where box i abuts box j along
    axis with the same z extent and one of them needs a cut at the other's edges; else None."""
    same_z = ((np.abs(B[:, None, 2] - B[None, :, 2]) <= tol)
              & (np.abs(B[:, None, 5] - B[None, :, 5]) <= tol))
    np.fill_diagonal(same_z, False)
    for axis in (0, 1):
        across = 1 - axis
        abut = same_z & (np.abs(B[:, None, axis + 3] - B[None, :, axis]) <= tol)
        if not abut.any():
            continue
        b_lo, b_hi = B[:, across], B[:, across + 3]
        lo = np.maximum(b_lo[:, None], b_lo[None])
        hi = np.minimum(b_hi[:, None], b_hi[None])
        cut = np.zeros_like(abut)
        for k_lo, k_hi in ((b_lo[:, None], b_hi[:, None]), (b_lo[None], b_hi[None])):  # i, j
            for c in (lo, hi):
                cut |= (k_lo + tol < c) & (c < k_hi - tol)
        found = abut & (hi > lo + tol) & cut
        if found.any():
            i, j = np.unravel_index(np.argmax(found), found.shape)
            return axis, int(i), int(j)
    return None


def obstacle(boxes: list, length: float, critical_name: str,
             critical_dimension: float) -> Obstacle:
    """An Obstacle from a list of (centre, size, R) triples (may be empty: a gap)."""
    return Obstacle(*stack(boxes), float(length), critical_name, float(critical_dimension))


def assemble_tile(kind: str, difficulty: float, obstacles: list[Obstacle],
                  critical_name: str, critical_dimension: float,
                  layout: Layout = LAYOUT) -> Tile:
    """Start platform, the obstacles with spacers between, landing platform, start and target.

    The robot starts at the origin facing +x; the target lies on the landing, on the centre line.
    Uses TILE_GRID when the course fits in it (so single tiles stack into one array), else a grid
    covering the course at the same resolution and y range.
    """
    w = layout.width
    boxes = [slab(-layout.start_back, layout.run_up, w)]
    x = layout.run_up
    for k, ob in enumerate(obstacles):
        if k > 0:
            boxes.append(slab(x, x + layout.spacer, w))
            x += layout.spacer
        boxes += [(c + [x, 0.0, 0.0], s, R) for c, s, R in zip(ob.centers, ob.sizes, ob.rotations)]
        x += ob.length
    boxes.append(slab(x, x + layout.landing, w))
    target = np.array([x + layout.target_past_exit, 0.0, 0.0])
    end = x + layout.landing
    g = TILE_GRID
    x_max = g.x0 + (g.nx - 1) * g.resolution
    grid = g if end <= x_max else GridSpec.covering(
        g.x0, end + layout.grid_margin, g.y0, g.y0 + (g.ny - 1) * g.resolution, g.resolution)
    centers, sizes, rotations = stack(shingle(merge_coplanar(boxes), layout.max_piece,
                                              layout.piece_overlap))
    return Tile(kind=kind, difficulty=float(difficulty), box_centers=centers, box_sizes=sizes,
                box_rotations=rotations, start_xyz_yaw=np.zeros(4), target=target,
                critical_name=critical_name, critical_dimension=float(critical_dimension),
                length=float(target[0]), grid=grid)
