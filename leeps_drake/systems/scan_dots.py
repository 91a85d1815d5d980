"""Terrain and apex scan dots (LEEPS Sec. III-A): a multi-resolution, yaw-aligned height scan.

Values (LEEPS: "the vertical distance from the sampled point to the base"):
    terrain = clip(base_z - terrain_offset - ground_height(p), terrain_min, terrain_max)
    apex    = clip(ceiling_height(p) - base_z, apex_min, apex_max)
so a barrier top 0.2 m below the base reads +0.2, a barrier 0.2 m above it -0.2, a pit (floor at
FLOOR_Z = -1) saturates at terrain_max, and open sky (ceiling = +inf) saturates at apex_max.
Points p sit in the base *yaw* frame (x forward, y left; roll and pitch ignored, as in
legged_gym) and sample the nearest map cell (heightmap.sample_nearest's rule, batched).

Two paths share the math below:
  * fast path (training env): `terrain_scan` / `apex_scan` on a stack of per-env tile maps;
  * `ScanDotSensor`: reads the anchored geometry of any SceneGraph through its QueryObject,
    rasterizes it once per geometry version (`rasterize_scene`) and samples those maps.
Both use heightmap.rasterize_polytopes, so on Box terrain they agree exactly. HalfSpace floors
are read too, but Drake 1.51 crashes building a scene with a HalfSpace rotated about its normal
(e.g. HalfSpace.MakePose) among ~100 anchored boxes; drake_geometry uses a box floor.
"""

import functools
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Box, Convex, GeometryVersion, HalfSpace, QueryObject, Role
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem, ValueProducer

from leeps_drake.observations import clip as _clip
from leeps_drake.terrain.heightmap import (FLOOR_Z, GridSpec, box_corners, box_planes,
                                          rasterize_polytopes)
from leeps_drake.terrain.tile import TILE_GRID


@dataclass
class ScanGrid:
    """A rectangular grid of scan points in the base yaw frame, both ends inclusive."""

    x_min: float = 0.0  # [m]
    x_max: float = 0.0  # [m]
    y_min: float = 0.0  # [m]
    y_max: float = 0.0  # [m]
    spacing: float = 0.1  # [m]


def _fine_ring() -> ScanGrid:
    return ScanGrid(-0.30, 0.60, -0.225, 0.225, 0.075)  # 13 x 7 = 91, around the feet


def _coarse_field() -> ScanGrid:
    return ScanGrid(-0.6, 1.8, -0.8, 0.8, 0.2)  # 13 x 9 = 117, look-ahead


def _apex_grid() -> ScanGrid:
    return ScanGrid(0.0, 1.2, -0.15, 0.15, 0.15)  # 9 x 3 = 27, overhangs ahead


def _apex_rear_grid() -> ScanGrid:
    """2 x 3 = 6 points over the rear of the body (trunk to x = -0.13, rear hips at -0.18).

    Without them a robot leaving a tunnel saw open sky once its base passed the roof's end and
    stood up under it: at runs/teacher2 iteration 38100 (tunnel d = 0.44, 16 episodes), 5 of the
    11 failures were the trunk hitting the roof with the base 0.08-0.17 m past its end."""
    return ScanGrid(-0.30, -0.15, -0.15, 0.15, 0.15)


@dataclass
class ScanDotConfig:
    """Layout and encoding of the scan dots (anchor_facts.md section 3 proposal)."""

    terrain_grids: list[ScanGrid] = field(default_factory=lambda: [_fine_ring(), _coarse_field()])
    # Drop a grid's points that fall inside an earlier grid's rectangle (208 -> 193 by default).
    drop_overlap: bool = False
    apex_grids: list[ScanGrid] = field(default_factory=lambda: [_apex_grid(), _apex_rear_grid()])
    terrain_offset: float = 0.0  # [m] subtracted from base_z - h (EP uses 0.3 for the A1)
    terrain_min: float = -1.0  # [m]
    terrain_max: float = 1.0  # [m] a 1 m pit (FLOOR_Z) saturates here
    apex_min: float = -1.0  # [m] a ceiling below the base reads negative
    apex_max: float = 1.0  # [m] open sky (and anything higher) saturates here


def grid_points(g: ScanGrid) -> np.ndarray:
    """(n, 2) points of one grid, x-major (x outer, y inner)."""
    nx = int(round((g.x_max - g.x_min) / g.spacing)) + 1
    ny = int(round((g.y_max - g.y_min) / g.spacing)) + 1
    X, Y = np.meshgrid(g.x_min + g.spacing * np.arange(nx), g.y_min + g.spacing * np.arange(ny),
                       indexing="ij")
    return np.round(np.stack([X.ravel(), Y.ravel()], axis=1), 9)  # -2.8e-17 -> 0


def _layout(grids: list[ScanGrid], drop_overlap: bool) -> np.ndarray:
    kept = []
    for k, g in enumerate(grids):
        p = grid_points(g)
        if drop_overlap:
            for e in grids[:k]:
                inside = ((p[:, 0] >= e.x_min - 1e-9) & (p[:, 0] <= e.x_max + 1e-9)
                          & (p[:, 1] >= e.y_min - 1e-9) & (p[:, 1] <= e.y_max + 1e-9))
                p = p[~inside]
        kept.append(p)
    return np.concatenate(kept) if kept else np.zeros((0, 2))


def scan_points(config: ScanDotConfig) -> tuple[np.ndarray, np.ndarray]:
    """(P, 2) terrain and (Q, 2) apex points in the base yaw frame; grids in config order."""
    return (_layout(config.terrain_grids, config.drop_overlap),
            _layout(config.apex_grids, False))


def yaw_of(R_WB: np.ndarray) -> float:
    """Heading of the base x axis projected on the ground (= RollPitchYaw yaw for |pitch| < 90)."""
    return float(np.arctan2(R_WB[1, 0], R_WB[0, 0]))


def scan_xy_world(base_xyz: np.ndarray, base_yaw: np.ndarray,
                  points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World x, y (N, P) of yaw-frame points (P, 2) for N bases (N, 3) with yaws (N,)."""
    c, s = np.cos(base_yaw)[:, None], np.sin(base_yaw)[:, None]
    px, py = points[:, 0], points[:, 1]
    x = base_xyz[:, 0:1] + c * px - s * py
    y = base_xyz[:, 1:2] + s * px + c * py
    return x, y


def map_index(grid: GridSpec, x: np.ndarray, y: np.ndarray,
              num_maps: int | None = None) -> np.ndarray:
    """Flat indices (N, P) of the nearest cells of points x, y (N, P): into a stack of num_maps
    per-env (nx, ny) maps flattened (row n into map n), or into one map (num_maps None).

    Off-grid points clamp to the edge cell, as heightmap.sample_nearest does; a non-finite one
    (a broken simulation's state) reads cell 0 (fmax and fmin drop NaN).
    """
    i = np.rint((x - grid.x0) * (1.0 / grid.resolution))
    j = np.rint((y - grid.y0) * (1.0 / grid.resolution))
    np.fmin(np.fmax(i, 0, out=i), grid.nx - 1, out=i)
    np.fmin(np.fmax(j, 0, out=j), grid.ny - 1, out=j)
    flat = i * grid.ny
    flat += j
    if num_maps is not None:
        flat += _map_offsets(num_maps, grid.nx * grid.ny)
    return flat.astype(np.intp)


@functools.lru_cache(maxsize=16)
def _map_offsets(num_maps: int, cells: int) -> np.ndarray:
    """(num_maps, 1) start of each map in the flattened stack (float, read-only)."""
    offsets = (cells * np.arange(num_maps, dtype=float))[:, None]
    offsets.flags.writeable = False
    return offsets


def sample_maps(maps: np.ndarray, grid: GridSpec, x: np.ndarray, y: np.ndarray,
                out: np.ndarray | None = None) -> np.ndarray:
    """Nearest-cell values (N, P) of per-env maps (N, nx, ny) (or one shared (nx, ny) map)."""
    index = map_index(grid, x, y, len(maps) if maps.ndim == 3 else None)
    return np.take(maps.reshape(-1), index, out=out)


def scan_index(maps: np.ndarray, grid: GridSpec, base_xyz: np.ndarray, base_yaw: np.ndarray,
               points: np.ndarray) -> np.ndarray:
    """map_index of yaw-frame points (P, 2) around N bases, for maps shaped like `maps`; the
    training env computes it once for the terrain and apex points together."""
    base_xyz = np.asarray(base_xyz, dtype=float).reshape(-1, 3)
    x, y = scan_xy_world(base_xyz, np.asarray(base_yaw, dtype=float).reshape(-1), points)
    return map_index(grid, x, y, len(maps) if maps.ndim == 3 else None)


def terrain_scan(height_maps: np.ndarray, grid: GridSpec, base_xyz: np.ndarray,
                 base_yaw: np.ndarray, points: np.ndarray, *, offset: float = 0.0,
                 clip: tuple[float, float] = (-1.0, 1.0), out: np.ndarray | None = None,
                 index: np.ndarray | None = None) -> np.ndarray:
    """(N, P) clip(base_z - offset - h(p), *clip) for N envs, each on its own (nx, ny) map.
    index: the points' scan_index, if the caller has it."""
    base_xyz = np.asarray(base_xyz, dtype=float).reshape(-1, 3)
    if index is None:
        index = scan_index(height_maps, grid, base_xyz, base_yaw, points)
    h = np.take(height_maps.reshape(-1), index, out=out)
    np.subtract(base_xyz[:, 2:3] - offset, h, out=h)
    return _clip(h, clip[0], clip[1], out=h)


def apex_scan(ceiling_maps: np.ndarray, grid: GridSpec, base_xyz: np.ndarray,
              base_yaw: np.ndarray, points: np.ndarray, *, clip: tuple[float, float] = (-1.0, 1.0),
              out: np.ndarray | None = None, index: np.ndarray | None = None) -> np.ndarray:
    """(N, Q) clip(ceiling(p) - base_z, *clip); open sky (+inf) reads clip[1]. index: the
    points' scan_index, if the caller has it."""
    base_xyz = np.asarray(base_xyz, dtype=float).reshape(-1, 3)
    if index is None:
        index = scan_index(ceiling_maps, grid, base_xyz, base_yaw, points)
    c = np.take(ceiling_maps.reshape(-1), index, out=out)
    np.subtract(c, base_xyz[:, 2:3], out=c)
    return _clip(c, clip[0], clip[1], out=c)


Polytope = tuple[np.ndarray, np.ndarray, np.ndarray]  # (normals, offsets, (V, 3) vertices) in W


def _hull_polytope(hull, X_WG: RigidTransform) -> Polytope:
    """World planes and vertices of a PolygonSurfaceMesh hull given in frame G."""
    R, p = X_WG.rotation().matrix(), X_WG.translation()
    n_G = np.array([hull.face_normal(f) for f in range(hull.num_faces())])
    v_G = np.array([hull.vertex(i) for i in range(hull.num_vertices())])
    first = np.array([hull.element(f).vertex(0) for f in range(hull.num_faces())])
    n_W = n_G @ R.T
    d_W = np.einsum("ij,ij->i", n_G, v_G[first]) + n_W @ p
    # Coplanar faces (a triangulated hull) would only slow rasterize_polytopes down.
    _, keep = np.unique(np.round(np.c_[n_W, d_W], 9), axis=0, return_index=True)
    keep = np.sort(keep)
    return n_W[keep], d_W[keep], v_G @ R.T + p


def _half_space_polytope(X_WG: RigidTransform, grid: GridSpec, floor_z: float) -> Polytope:
    """A HalfSpace (G's z <= 0) cut down to the grid's xy box, 1 m below floor_z to 100 m up."""
    n = X_WG.rotation().matrix()[:, 2]
    m = grid.resolution
    lo = np.array([grid.x0 - m, grid.y0 - m, floor_z - 1.0])
    hi = np.array([grid.x0 + grid.nx * m, grid.y0 + grid.ny * m, floor_z + 100.0])
    eye = np.eye(3)
    normals = np.vstack([n, eye, -eye])
    offsets = np.concatenate([[n @ X_WG.translation()], hi, -lo])
    # The clip box's corners: _footprint only needs a superset of the xy extent.
    corners = np.array([[a, b, c] for a in (lo[0], hi[0]) for b in (lo[1], hi[1])
                        for c in (lo[2], hi[2])])
    return normals, offsets, corners


def scene_polytopes(query_object: QueryObject, grid: GridSpec,
                    floor_z: float = FLOOR_Z) -> list[Polytope]:
    """(normals, offsets, vertices) of every anchored proximity Box, Convex or HalfSpace.

    Geometry on any other frame (robots, free bodies) is skipped. Other anchored shapes raise:
    an exact interval of a sphere or cylinder is possible, but no terrain here uses one.
    """
    inspector = query_object.inspector()
    world = inspector.world_frame_id()
    polys = []
    for gid in inspector.GetAllGeometryIds(Role.kProximity):
        if inspector.GetFrameId(gid) != world:
            continue
        shape, X_WG = inspector.GetShape(gid), inspector.GetPoseInFrame(gid)
        if isinstance(shape, Box):
            c, R = X_WG.translation(), X_WG.rotation().matrix()
            polys.append(box_planes(c, shape.size(), R) + (box_corners(c, shape.size(), R),))
        elif isinstance(shape, Convex):
            polys.append(_hull_polytope(shape.GetConvexHull(), X_WG))
        elif isinstance(shape, HalfSpace):
            polys.append(_half_space_polytope(X_WG, grid, floor_z))
        else:
            raise ValueError(
                f"ScanDotSensor: anchored geometry '{inspector.GetName(gid)}' is a "
                f"{type(shape).__name__}; only Box, Convex and HalfSpace are rasterized")
    return polys


def rasterize_scene(query_object: QueryObject, grid: GridSpec,
                    floor_z: float = FLOOR_Z) -> tuple[np.ndarray, np.ndarray]:
    """Exact (height, ceiling) maps (nx, ny) of the anchored geometry; bare cells read floor_z.

    floor_z is also where stacks start: a box reaches the height map only through a chain of
    boxes resting on floor_z (heightmap.SUPPORT_GAP); anything floating is a ceiling.
    """
    polys = scene_polytopes(query_object, grid, floor_z)
    return rasterize_polytopes([p[:2] for p in polys], grid, floor_z, [p[2] for p in polys])


@dataclass
class _SceneMaps:
    """Cache value: the maps and the geometry version they were rasterized from."""

    version: GeometryVersion | None = None
    height: np.ndarray | None = None
    ceiling: np.ndarray | None = None


class ScanDotSensor(LeafSystem):
    """Terrain and apex scan dots of one base body, read from any SceneGraph's anchored geometry.

    .. pydrake_system::

        name: ScanDotSensor
        input_ports:
        - geometry_query
        - body_poses
        output_ports:
        - terrain_scan
        - apex_scan
        - scan_points_W

    geometry_query: QueryObject (SceneGraph's query port). body_poses: the plant's
    ``body_poses`` port (a list of X_WB); the base is entry ``base_body_index``.
    terrain_scan (P,) and apex_scan (Q,) [m] as in this module's docstring; scan_points_W
    (3*(P+Q),) the sampled world points, x y z per point, terrain first (z = ground height;
    apex z = ceiling capped at base_z + apex_max), for visualization.

    The maps live in a cache entry: it is recomputed whenever its inputs change, but
    re-rasterizes only when the QueryObject's proximity geometry version differs from the
    one the stored maps came from (e.g. after SceneGraph.ChangeShape on this context);
    otherwise it keeps them (a fresh storage simply rasterizes again).
    """

    def __init__(self, *, config: ScanDotConfig, base_body_index: int,
                 grid: GridSpec = TILE_GRID, floor_z: float = FLOOR_Z):
        super().__init__()
        self._config, self._grid, self._floor_z = config, grid, floor_z
        self._base = int(base_body_index)
        self._terrain_pts, self._apex_pts = scan_points(config)
        P, Q = len(self._terrain_pts), len(self._apex_pts)
        self._query = self.DeclareAbstractInputPort(
            "geometry_query", AbstractValue.Make(QueryObject()))
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()]))
        self._maps = self.DeclareCacheEntry(
            "rasterized scene maps",
            ValueProducer(allocate=AbstractValue.Make(_SceneMaps()).Clone,
                          calc=self._calc_maps),
            {self._query.ticket()})
        self._terrain = self.DeclareVectorOutputPort("terrain_scan", P, self._calc_terrain)
        self._apex = self.DeclareVectorOutputPort("apex_scan", Q, self._calc_apex)
        self._points = self.DeclareVectorOutputPort("scan_points_W", 3 * (P + Q),
                                                    self._calc_points)

    @property
    def terrain_points(self) -> np.ndarray:
        """(P, 2) terrain points in the base yaw frame."""
        return self._terrain_pts

    @property
    def apex_points(self) -> np.ndarray:
        """(Q, 2) apex points in the base yaw frame."""
        return self._apex_pts

    def _calc_maps(self, context, value):
        maps = value.get_mutable_value()
        query = self._query.Eval(context)
        version = query.inspector().geometry_version()
        if maps.version is not None and maps.version.IsSameAs(version, Role.kProximity):
            return
        maps.height, maps.ceiling = rasterize_scene(query, self._grid, self._floor_z)
        maps.version = GeometryVersion(version)  # a copy: the inspector's changes in place

    def _base_pose(self, context) -> tuple[np.ndarray, np.ndarray]:
        X_WB = self._poses.Eval(context)[self._base]
        return X_WB.translation().reshape(1, 3), np.array([yaw_of(X_WB.rotation().matrix())])

    def _calc_terrain(self, context, output):
        maps = self._maps.Eval(context)
        c = self._config
        xyz, yaw = self._base_pose(context)
        output.SetFromVector(terrain_scan(maps.height, self._grid, xyz, yaw, self._terrain_pts,
                                          offset=c.terrain_offset,
                                          clip=(c.terrain_min, c.terrain_max))[0])

    def _calc_apex(self, context, output):
        maps = self._maps.Eval(context)
        c = self._config
        xyz, yaw = self._base_pose(context)
        output.SetFromVector(apex_scan(maps.ceiling, self._grid, xyz, yaw, self._apex_pts,
                                       clip=(c.apex_min, c.apex_max))[0])

    def _calc_points(self, context, output):
        maps = self._maps.Eval(context)
        xyz, yaw = self._base_pose(context)
        parts = []
        for values, pts in ((maps.height, self._terrain_pts), (maps.ceiling, self._apex_pts)):
            x, y = scan_xy_world(xyz, yaw, pts)
            parts.append(np.stack([x[0], y[0], sample_maps(values, self._grid, x, y)[0]], 1))
        parts[1][:, 2] = np.minimum(parts[1][:, 2], xyz[0, 2] + self._config.apex_max)
        output.SetFromVector(np.concatenate(parts).ravel())


def add_scan_dot_sensor(builder, plant, scene_graph, base_body, config: ScanDotConfig | None = None,
                        *, grid: GridSpec = TILE_GRID, floor_z: float = FLOOR_Z,
                        name: str = "scan_dots") -> ScanDotSensor:
    """Adds a ScanDotSensor on `base_body` (a RigidBody of `plant`) and connects its inputs.

    `grid` must cover the terrain (a course tile has its own, larger `tile.grid`); points off
    it read the nearest edge cell.
    """
    sensor = builder.AddNamedSystem(name, ScanDotSensor(
        config=config or ScanDotConfig(), grid=grid, base_body_index=int(base_body.index()),
        floor_z=floor_z))
    builder.Connect(scene_graph.get_query_output_port(), sensor.GetInputPort("geometry_query"))
    builder.Connect(plant.get_body_poses_output_port(), sensor.GetInputPort("body_poses"))
    return sensor
