"""Build the leeps_drake Drake diagram from a SceneConfig.

    plant + scene graph + A1 (built-in PD) + PdController + terrain tile
    [+ ScanDotSensor] [+ depth camera] [+ Meshcat visualizer]

Exported ports: `action` (PdController input, 12, policy order), `state` (plant state),
and, when added, `terrain_scan`, `apex_scan`, `depth`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import DefaultProximityProperties, SceneGraphConfig
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.framework import DiagramBuilder

from leeps_drake.config import PhysicsConfig, SceneConfig
from leeps_drake.robot import A1Handles, add_a1, standing_positions
from leeps_drake.systems.pd_controller import PdController, add_pd_controller
from leeps_drake.terrain.tile import Tile


@dataclass
class Scene:
    """A built diagram and handles into it."""

    diagram: object
    plant: object
    scene_graph: object
    handles: A1Handles
    pd: PdController
    tile: Tile
    config: SceneConfig
    scan_sensor: object = None
    depth: object = None  # (RgbdSensor, DepthPreprocessor) or None
    meshcat_visualizer: object = None
    target: np.ndarray = None  # (3,) the policy's target: the tile's, or a nearer one (below)

    def start_positions(self) -> np.ndarray:
        """Plant q for the tile's start pose, base `spawn_height` above the ground there."""
        x, y, z, yaw = self.tile.start_xyz_yaw
        return standing_positions(self.plant, self.handles, [x, y, z + self.config.spawn_height],
                                  yaw)

    def set_start(self, root_context) -> None:
        """Puts the robot at the tile's start, joints at the default pose, at rest."""
        pc = self.plant.GetMyMutableContextFromRoot(root_context)
        self.plant.SetPositions(pc, self.start_positions())
        self.plant.SetVelocities(pc, np.zeros(self.plant.num_velocities()))


def make_scene_tile(config: SceneConfig) -> Tile:
    from leeps_drake.terrain.generators import make_tile
    t = config.terrain
    return make_tile(t.kind, t.difficulty, np.random.default_rng(t.seed))


def plant_config(physics: PhysicsConfig, sampled_outputs: bool = True) -> MultibodyPlantConfig:
    """The MultibodyPlantConfig of our physics settings (the env's, the benchmarks' bare plant).

    sampled_outputs: Drake's use_sampled_output_ports. True (Drake's default): each step keeps
    its contact results for the output ports, read after it. False: a step keeps nothing
    (cheaper) and the contact output ports belong to the step the current state and inputs are
    about to take (the training worlds read them just before it, env_instance.EnvWorld)."""
    return MultibodyPlantConfig(time_step=physics.time_step,
                                use_sampled_output_ports=sampled_outputs,
                                discrete_contact_approximation=(
                                    physics.discrete_contact_approximation),
                                sap_near_rigid_threshold=physics.sap_near_rigid_threshold,
                                contact_model=physics.contact_model)


def point_contact_scene_graph_config() -> SceneGraphConfig:
    """Drake's default SceneGraphConfig without the hydroelastic modulus and resolution hint that
    its default proximity properties give every geometry. With compliance 'undefined' no contact
    uses them (point contact), but a geometry that has them is also filed for deformable contact,
    on every SceneGraph.ChangeShape too (the training worlds reshape their terrain pools at each
    new tile, env_instance.EnvWorld: set_tile 1.16-1.20x faster without them, the same states)."""
    return SceneGraphConfig(default_proximity_properties=DefaultProximityProperties(
        hydroelastic_modulus=None, resolution_hint=None))


def add_plant(builder, config: SceneConfig, sampled_outputs: bool = True):
    """The discrete SAP plant and its scene graph for config.physics (not finalized)."""
    return AddMultibodyPlant(plant_config(config.physics, sampled_outputs), builder)


def add_plant_and_robot(builder, config: SceneConfig, sampled_outputs: bool = True):
    """The plant, scene graph and A1 with built-in PD gains (not finalized)."""
    plant, scene_graph = add_plant(builder, config, sampled_outputs)
    handles = add_a1(plant, kp=config.pd.kp, kd=config.pd.kd)
    return plant, scene_graph, handles


def build_scene(config: SceneConfig, *, tile: Tile | None = None, meshcat=None,
                scan_config=None, depth_config=None, policy=None,
                show_scans: bool = False, sampled_outputs: bool = True) -> Scene:
    """Builds the diagram. `tile` overrides config.terrain; `meshcat` adds a visualizer.

    scan_config adds a ScanDotSensor; depth_config a depth camera on the A1's D435i frame;
    policy (a systems.policy.PolicyCheckpoint) a PolicySystem driving the PdController (then
    there is no exported `action` port; a student's brings the depth camera of its env config,
    which feeds it); show_scans draws the scan dots in Meshcat;
    sampled_outputs: the plant's use_sampled_output_ports (with a policy, True acts as the env
    at latency 0, False at latency 1: systems.policy.PolicySystem).
    """
    from leeps_drake.terrain.drake_geometry import add_tile_geometry
    tile = make_scene_tile(config) if tile is None else tile
    student = policy is not None and policy.kind == "student"
    if policy is not None and scan_config is None and not student:
        scan_config = policy.env_config.scan
    if student and depth_config is None:
        depth_config = policy.env_config.depth
    builder = DiagramBuilder()
    plant, scene_graph, handles = add_plant_and_robot(builder, config, sampled_outputs)
    add_tile_geometry(plant, tile, friction=config.physics.friction)
    plant.Finalize()
    pd = add_pd_controller(builder, plant, handles, config.pd)
    builder.ExportOutput(plant.get_state_output_port(), "state")
    scan_sensor = None
    if scan_config is not None:
        from leeps_drake.systems.scan_dots import add_scan_dot_sensor
        scan_sensor = add_scan_dot_sensor(builder, plant, scene_graph, handles.base_body,
                                          scan_config, grid=tile.grid)
        builder.ExportOutput(scan_sensor.GetOutputPort("terrain_scan"), "terrain_scan")
        builder.ExportOutput(scan_sensor.GetOutputPort("apex_scan"), "apex_scan")
    depth = None
    if depth_config is not None:
        from leeps_drake.systems.depth_camera import add_depth_camera
        depth = add_depth_camera(builder, scene_graph, config=depth_config, plant=plant,
                                 camera_frame=handles.camera_frame)
        builder.ExportOutput(depth[1].GetOutputPort("processed_depth"), "depth")
    target = tile.target
    if policy is not None:
        # The target the policy trained toward (EnvConfig.target_distance).
        from leeps_drake.systems.policy import add_policy
        from leeps_drake.terrain.curriculum import course_target
        target = course_target(tile, policy.env_config.target_distance)
        if student and depth_config != policy.env_config.depth:
            raise ValueError("a student's depth camera is the one of its env config")
        add_policy(builder, plant, scan_sensor, pd, handles, policy, target,
                   depth_sensor=depth[0] if depth is not None else None)
    else:
        builder.ExportInput(pd.get_input_port(), "action")
    visualizer = None
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams, Role
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat, MeshcatVisualizerParams(role=Role.kIllustration))
        if show_scans and scan_sensor is not None:
            from leeps_drake.systems.scan_dots import scan_points
            from leeps_drake.systems.scan_visualizer import ScanDotVisualizer
            pts, apex = scan_points(scan_config)
            viz = builder.AddNamedSystem("scan_visualizer", ScanDotVisualizer(
                meshcat=meshcat, num_terrain=len(pts), num_apex=len(apex),
                visualizer=visualizer))
            builder.Connect(scan_sensor.GetOutputPort("scan_points_W"), viz.get_input_port())
    diagram = builder.Build()
    return Scene(diagram=diagram, plant=plant, scene_graph=scene_graph, handles=handles, pd=pd,
                 tile=tile, config=config, scan_sensor=scan_sensor, depth=depth,
                 meshcat_visualizer=visualizer, target=target)
