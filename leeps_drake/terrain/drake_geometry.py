"""Register a Tile's boxes and the pit floor as world geometry of a MultibodyPlant.

Each box gets a collision geometry (Coulomb friction) and a visual geometry with both the
illustration role (Meshcat) and the perception role (RgbdSensor depth/colour), coloured by its top
height. The floor is a big box whose top is at FLOOR_Z (heightmap.FLOOR_SIZE says why not a
HalfSpace).

`boxes_mesh` merges boxes into one in-memory OBJ Mesh, which a RenderEngineVtk camera draws as
one actor: the training env's depth frames see a tile through it (env_cameras.EnvCameras).
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
from pydrake.common import MemoryFile
from pydrake.geometry import (AddContactMaterial, Box, GeometryId, GeometryInstance,
                              IllustrationProperties, InMemoryMesh, Mesh, PerceptionProperties,
                              ProximityProperties, Rgba)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant

from leeps_drake.terrain.heightmap import FLOOR_SIZE, FLOOR_Z
from leeps_drake.terrain.layout import top_height
from leeps_drake.terrain.tile import Tile

LOW_RGBA = np.array([0.30, 0.27, 0.24, 1.0])  # colour of tops at or below LOW_Z (pit: dark)
HIGH_RGBA = np.array([0.85, 0.78, 0.62, 1.0])  # colour of tops at or above HIGH_Z
LOW_Z, HIGH_Z = -0.3, 0.8  # [m] colour ramp ends
FLOOR_RGBA = np.array([0.2, 0.2, 0.22, 1.0])


def height_color(top_z: float) -> np.ndarray:
    """RGBA on a linear ramp from LOW_RGBA (top <= LOW_Z) to HIGH_RGBA (top >= HIGH_Z)."""
    t = np.clip((top_z - LOW_Z) / (HIGH_Z - LOW_Z), 0.0, 1.0)
    return (1.0 - t) * LOW_RGBA + t * HIGH_RGBA


# A unit box's corners (index 4*x + 2*y + z of each corner's sign bits), its faces as corner
# quadruples wound counter-clockwise seen from outside, and their normals.
BOX_CORNERS = 0.5 * np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1)
                              for sz in (-1, 1)])
_FACES = np.array([(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4),
                   (1, 5, 7, 3)])
_NORMALS = np.array([[-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, -1], [0, 0, 1]], float)


@lru_cache(maxsize=64)
def _faces_text(n: int) -> str:
    """The OBJ face lines of n boxes of 8 vertices and 6 normals each (1-based indices)."""
    f = _FACES[None] + 8 * np.arange(n)[:, None, None] + 1  # (n, 6, 4) vertex indices
    m = np.broadcast_to(6 * np.arange(n)[:, None] + np.arange(6) + 1, (n, 6))  # normal indices
    rows = np.stack([f, np.broadcast_to(m[..., None], f.shape)], axis=-1).reshape(n * 6, 8)
    return ("f %d//%d %d//%d %d//%d %d//%d\n" * (6 * n)) % tuple(rows.ravel().tolist())


def boxes_mesh(centers: np.ndarray, sizes: np.ndarray, rotations: np.ndarray,
               name: str = "boxes") -> Mesh:
    """n boxes (centers (n, 3), sizes (n, 3) [m], rotations (n, 3, 3) box-to-world) as one Mesh
    of an in-memory OBJ (8 vertices, 6 quads with their normals per box; 1 um rounding)."""
    centers, sizes = np.asarray(centers, float), np.asarray(sizes, float)
    rotations = np.asarray(rotations, float)
    n = len(centers)
    if n == 0:
        raise ValueError("boxes_mesh needs at least one box")
    verts = (BOX_CORNERS[None] * sizes[:, None, :]) @ rotations.transpose(0, 2, 1) \
        + centers[:, None, :]  # (n, 8, 3)
    normals = _NORMALS[None] @ rotations.transpose(0, 2, 1)  # (n, 6, 3)
    text = (("v %.6f %.6f %.6f\n" * (8 * n)) % tuple(verts.ravel().tolist())
            + ("vn %.6f %.6f %.6f\n" * (6 * n)) % tuple(normals.ravel().tolist())
            + _faces_text(n))
    return Mesh(InMemoryMesh(mesh_file=MemoryFile(text, ".obj", name)))


def add_tile_geometry(plant: MultibodyPlant, tile: Tile, *, friction: float,
                      name_prefix: str = "terrain") -> list[GeometryId]:
    """Registers the tile's boxes and the floor on the world body; call before Finalize.

    Returns the GeometryIds in registration order: for each box k (tile order) its collision id
    at 2k and its visual id at 2k + 1, then the floor's collision and visual ids (last two).
    """
    world = plant.world_body()
    ids = []
    for k, (c, s, R) in enumerate(zip(tile.box_centers, tile.box_sizes, tile.box_rotations)):
        X_WG = RigidTransform(RotationMatrix(R), c)
        ids += _register(plant, world, X_WG, Box(*s), f"{name_prefix}_box{k}", friction,
                         height_color(top_height(c, s, R)))
    X_WF = RigidTransform([0.0, 0.0, FLOOR_Z - 0.5])
    ids += _register(plant, world, X_WF, Box(FLOOR_SIZE, FLOOR_SIZE, 1.0),
                     f"{name_prefix}_floor", friction, FLOOR_RGBA)
    return ids


def _register(plant, body, X_BG, shape, name, friction, rgba) -> list[GeometryId]:
    proximity = ProximityProperties()
    AddContactMaterial(dissipation=None, point_stiffness=None,
                       friction=CoulombFriction(friction, friction), properties=proximity)
    collision_id = plant.RegisterCollisionGeometry(body, X_BG, shape, f"{name}_collision",
                                                   proximity)
    instance = GeometryInstance(X_BG, shape, f"{name}_visual")
    illustration = IllustrationProperties()
    illustration.AddProperty("phong", "diffuse", Rgba(*rgba))
    perception = PerceptionProperties()
    perception.AddProperty("phong", "diffuse", Rgba(*rgba))
    instance.set_illustration_properties(illustration)
    instance.set_perception_properties(perception)
    visual_id = plant.RegisterVisualGeometry(body, instance)
    return [collision_id, visual_id]
