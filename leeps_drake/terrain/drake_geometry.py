"""Register a Tile's boxes and the pit floor as world geometry of a MultibodyPlant.

Each box gets a collision geometry (Coulomb friction) and a visual geometry with both the
illustration role (Meshcat) and the perception role (RgbdSensor depth/colour), coloured by its top
height. The floor is a big box whose top is at FLOOR_Z (heightmap.FLOOR_SIZE says why not a
HalfSpace).
"""
from __future__ import annotations

import numpy as np
from pydrake.geometry import (AddContactMaterial, Box, GeometryId, GeometryInstance,
                              IllustrationProperties, PerceptionProperties, ProximityProperties,
                              Rgba)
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
