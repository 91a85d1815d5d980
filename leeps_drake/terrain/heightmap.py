"""Exact height and ceiling maps of convex polytopes on a regular grid.

Every terrain in leeps_drake is a set of convex polytopes (boxes, possibly rotated) standing on a
floor half-space at ``FLOOR_Z``. A vertical line through a grid cell centre meets each polytope
in one interval [z_lo, z_hi]. From the floor upwards, intervals that touch the current ground
(z_lo <= ground + SUPPORT_GAP) raise it to their z_hi, and a tilted polytope that touches it
anywhere raises its whole footprint: that is the *height map*. The lowest z_lo of
the intervals that float above the final ground is the *ceiling map* (+inf: open sky).

The same functions serve the terrain generators (which know their boxes) and the QueryObject
scan-dot path (which reads the boxes back from SceneGraph), so both see identical maps.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FLOOR_Z = -1.0  # [m] the pit floor under every tile; walkable tops sit near z = 0
# The floor is a FLOOR_SIZE x FLOOR_SIZE x 1 m box with its top at FLOOR_Z, not a HalfSpace: a
# HalfSpace rotated about its normal (as HalfSpace.MakePose makes it) among ~100 anchored boxes
# segfaults SceneGraph's collision engine in Drake 1.51.1 (registration or context copy).
FLOOR_SIZE = 200.0  # [m]
# [m] An interval starting this close above the ground rests on it: a gap that low under a box
# is solid in the maps, as nothing of the robot passes under it (the lowest tunnel roof is 0.16 m
# over its ground). 0.1 from 2026-12-25 (0.01 before; tilted pieces: _stack).
SUPPORT_GAP = 0.1
# [m] A vertical line this close outside a polytope's side face still meets it: a cell centre
# that lies on a face (grid and boxes share 5 cm multiples) belongs to both boxes that meet there,
# not to whichever the rounding of their offsets picks (fused and unfused boxes then disagreed).
FACE_EPS = 1e-9
NO_CEILING = np.inf
_EYE = np.eye(3)  # rasterize_boxes' test for an unrotated box


@dataclass(frozen=True)
class GridSpec:
    """A regular grid of cell centres: x = x0 + i*resolution, y = y0 + j*resolution."""

    x0: float  # [m] x of cell (0, 0)'s centre
    y0: float  # [m] y of cell (0, 0)'s centre
    nx: int
    ny: int
    resolution: float  # [m]

    @property
    def xs(self) -> np.ndarray:
        return self.x0 + self.resolution * np.arange(self.nx)

    @property
    def ys(self) -> np.ndarray:
        return self.y0 + self.resolution * np.arange(self.ny)

    @staticmethod
    def covering(x_min: float, x_max: float, y_min: float, y_max: float,
                 resolution: float) -> "GridSpec":
        nx = int(np.ceil((x_max - x_min) / resolution)) + 1
        ny = int(np.ceil((y_max - y_min) / resolution)) + 1
        return GridSpec(x_min, y_min, nx, ny, resolution)


def box_planes(center, size, rotation) -> tuple[np.ndarray, np.ndarray]:
    """Half-space form {p : normals @ p <= offsets} of a box (centre, full size, R_WB)."""
    R = np.asarray(rotation, dtype=float).reshape(3, 3)
    c = np.asarray(center, dtype=float)
    h = 0.5 * np.asarray(size, dtype=float)
    normals = np.concatenate([R.T, -R.T])  # rows: +/- box axes in W
    offsets = np.concatenate([R.T @ c + h, -(R.T @ c) + h])
    return normals, offsets


def vertical_intervals(normals: np.ndarray, offsets: np.ndarray, x: np.ndarray,
                       y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """[z_lo, z_hi] where the vertical lines through (x, y) cross a convex polytope.

    Lines that miss the polytope get z_lo = +inf, z_hi = -inf (an empty interval).
    """
    lo = np.full(np.shape(x), -np.inf)
    hi = np.full(np.shape(x), np.inf)
    for (nx_, ny_, nz_), d in zip(normals, offsets):
        rhs = d - nx_ * x - ny_ * y  # constraint: nz * z <= rhs
        if abs(nz_) < 1e-12:
            miss = rhs < -FACE_EPS
            lo = np.where(miss, np.inf, lo)
            hi = np.where(miss, -np.inf, hi)
        elif nz_ > 0:
            hi = np.minimum(hi, rhs / nz_)
        else:
            lo = np.maximum(lo, rhs / nz_)
    empty = lo > hi
    return np.where(empty, np.inf, lo), np.where(empty, -np.inf, hi)


def rasterize_polytopes(polytopes: list[tuple[np.ndarray, np.ndarray]], grid: GridSpec,
                        floor_z: float = FLOOR_Z,
                        vertices: list[np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Height and ceiling maps, shape (nx, ny), of polytopes given as (normals, offsets).

    ``vertices`` (each polytope's (V, 3) corners) is optional: it saves solving for them.
    """
    if vertices is None:
        vertices = [_vertices(n, d) for n, d in polytopes]
    X, Y = np.meshgrid(grid.xs, grid.ys, indexing="ij")
    pieces = [_polytope_piece(n, d, verts, grid, X, Y)
              for (n, d), verts in zip(polytopes, vertices)]
    return _stack([p for p in pieces if p is not None], grid, floor_z)


def _polytope_piece(normals, offsets, verts, grid: GridSpec, X, Y):
    """(slice_x, slice_y, lo, hi) over the polytope's footprint, or None off the grid."""
    sx, sy = _footprint(verts, grid)
    if sx is None:
        return None
    lo, hi = vertical_intervals(normals, offsets, X[sx, sy], Y[sx, sy])
    return sx, sy, lo, hi


def _aligned_box_piece(center, size, grid: GridSpec):
    """The piece of an axis-aligned box: the cells whose centres it covers (FACE_EPS included,
    as vertical_intervals decides for its side faces), with scalar lo and hi."""
    h = 0.5 * size
    cells = []
    for axis, coords in ((0, grid.xs), (1, grid.ys)):
        # The side faces' test of vertical_intervals: (offset - coordinate) >= -FACE_EPS.
        inside = np.flatnonzero(((center[axis] + h[axis]) - coords >= -FACE_EPS)
                                & ((-center[axis] + h[axis]) + coords >= -FACE_EPS))
        if len(inside) == 0:
            return None
        cells.append(slice(int(inside[0]), int(inside[-1]) + 1))
    # lo and hi as vertical_intervals computes them from box_planes' offsets, bit for bit.
    return cells[0], cells[1], -((-center[2]) + h[2]), center[2] + h[2]


def _tilted(lo) -> bool:
    """Whether a piece's bottom varies over its footprint (more than rounding: 1 um)."""
    finite = np.asarray(lo)[np.isfinite(lo)]
    return finite.size > 0 and float(finite.max() - finite.min()) > 1e-6


def _stack(pieces: list, grid: GridSpec, floor_z: float) -> tuple[np.ndarray, np.ndarray]:
    height = np.full((grid.nx, grid.ny), floor_z)
    # A cell's height is the least fixpoint of "a piece whose bottom the height reaches (within
    # SUPPORT_GAP) and whose top is higher lifts it to its top", the same in any order of the
    # pieces: no order can jump past that fixpoint, since the piece that did would apply at it.
    if all(np.ndim(lo) == 0 for _, _, lo, _ in pieces):
        # Unrotated boxes only (scalar bottoms): bottom-up, one pass reaches it. A piece that
        # cannot stand on the height so far floats above it, and every later piece's bottom is
        # as high, so none of them can raise that height either.
        for sx, sy, lo, hi in sorted(pieces, key=lambda piece: piece[2]):
            g = height[sx, sy]  # a view
            np.copyto(g, hi, where=(lo <= g + SUPPORT_GAP) & (hi > g))
    else:
        # Tilted pieces' bottoms vary by cell: passes until nothing changes (one per layer). A
        # tilted piece that rests on the height anywhere lifts its whole footprint: a tilted
        # rock's side face leans out over the ground (a wedge up to its top high, 0.26 m at
        # rock_jumbles d = 1), and a foot from above meets the rock there, not the ground under
        # the wedge. (Untilted pieces, whose bottom is one height, keep the rule: a tunnel's roof
        # resting on its walls does not fill the passage.)
        tilted = [_tilted(lo) for _, _, lo, _ in pieces]
        changed = True
        while changed:  # ends: every change raises a cell to one of finitely many tops
            changed = False
            for (sx, sy, lo, hi), whole in zip(pieces, tilted):
                g = height[sx, sy]
                rests = lo <= g + SUPPORT_GAP
                if whole and rests.any():
                    rests = True
                new = np.where(rests & (hi > g), hi, g)
                if np.any(new != g):
                    height[sx, sy] = new
                    changed = True
    ceiling = np.full((grid.nx, grid.ny), NO_CEILING)
    for sx, sy, lo, hi in pieces:
        g = height[sx, sy]
        floating = (lo > g + SUPPORT_GAP) & np.isfinite(lo)
        ceiling[sx, sy] = np.where(floating, np.minimum(ceiling[sx, sy], lo), ceiling[sx, sy])
    return height, ceiling


def rasterize_boxes(centers, sizes, rotations, grid: GridSpec,
                    floor_z: float = FLOOR_Z) -> tuple[np.ndarray, np.ndarray]:
    """Height and ceiling maps of boxes (K, 3) centres, (K, 3) sizes, (K, 3, 3) R_WB.

    Axis-aligned boxes (most of every tile) skip the plane tests: their cells and interval
    follow from the centre and size alone, the same cells and values as the general path."""
    X = Y = None
    pieces = []
    for c, s, R in zip(centers, sizes, rotations):
        c, s, R = (np.asarray(a, dtype=float) for a in (c, s, R))
        if np.array_equal(R, _EYE):
            piece = _aligned_box_piece(c, s, grid)
        else:
            if X is None:
                X, Y = np.meshgrid(grid.xs, grid.ys, indexing="ij")
            piece = _polytope_piece(*box_planes(c, s, R), box_corners(c, s, R), grid, X, Y)
        if piece is not None:
            pieces.append(piece)
    return _stack(pieces, grid, floor_z)


def box_corners(center, size, rotation) -> np.ndarray:
    """(8, 3) corners of a box (centre, full size, R_WB) in W."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    R = np.asarray(rotation, dtype=float).reshape(3, 3)
    return np.asarray(center, dtype=float) + (signs * (0.5 * np.asarray(size, dtype=float))) @ R.T


def _footprint(verts, grid: GridSpec):
    """Index slices of the cells under a polytope's xy bounding box (None if off the grid)."""
    if verts is None or len(verts) == 0:
        return None, None
    lo = np.floor((verts[:, :2].min(0) - [grid.x0, grid.y0]) / grid.resolution).astype(int) - 1
    hi = np.ceil((verts[:, :2].max(0) - [grid.x0, grid.y0]) / grid.resolution).astype(int) + 2
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, [grid.nx, grid.ny])
    if np.any(hi <= lo):
        return None, None
    return slice(lo[0], hi[0]), slice(lo[1], hi[1])


def _vertices(normals, offsets):
    """Vertices of a bounded polytope by intersecting plane triples (small F only)."""
    F = len(normals)
    pts = []
    for i in range(F):
        for j in range(i + 1, F):
            for k in range(j + 1, F):
                A = normals[[i, j, k]]
                if abs(np.linalg.det(A)) < 1e-9:
                    continue
                p = np.linalg.solve(A, offsets[[i, j, k]])
                if np.all(normals @ p <= offsets + 1e-7):
                    pts.append(p)
    return np.array(pts) if pts else None


def sample_nearest(grid: GridSpec, values: np.ndarray, x: np.ndarray, y: np.ndarray,
                   out: np.ndarray | None = None) -> np.ndarray:
    """Map values at world points (x, y) from the nearest cell; off-grid points clamp to the edge.

    Nearest-cell rather than bilinear: interpolation would smear a barrier's or a gap's edge.
    """
    i = np.clip(np.rint((x - grid.x0) / grid.resolution), 0, grid.nx - 1).astype(np.intp)
    j = np.clip(np.rint((y - grid.y0) / grid.resolution), 0, grid.ny - 1).astype(np.intp)
    return np.take(values.ravel(), i * grid.ny + j, out=out)
