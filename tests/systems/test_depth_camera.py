"""Depth camera: preprocessing math, the latency buffer, and a rendered wall on the A1's mount."""
import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.geometry import Box
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import ImageDepth32F

from leeps_drake.robot import CAMERA_P_BC, add_a1, standing_positions
from leeps_drake.systems.depth_camera import (DepthCameraConfig, DepthPreprocessor,
                                              add_depth_camera, fov_y, preprocess_depth,
                                              render_depth, render_processed_depth,
                                              resize_bilinear)

CFG = DepthCameraConfig()


def test_config_yaml_and_square_pixel_fov():
    assert yaml_load_typed(schema=DepthCameraConfig, data=yaml_dump_typed(CFG)) == CFG
    assert np.degrees(fov_y(CFG)) == pytest.approx(56.5, abs=0.1)


def test_preprocess_shape_clip_and_normalization():
    raw = np.full((60, 106), 1.0, np.float32)
    raw[:10] = np.inf  # no hit -> far clip 2 m -> +0.5
    raw[-2:] = 0.0  # cropped away
    out = preprocess_depth(raw, CFG)
    assert out.shape == (58, 87) and out.dtype == np.float32
    np.testing.assert_allclose(out[:9], 0.5)
    np.testing.assert_allclose(out[11:], 0.0, atol=1e-6)  # 1 m -> 1/2 - 0.5
    batch = preprocess_depth(np.stack([raw, 2 * raw]), CFG)
    np.testing.assert_array_equal(batch[0], out)


def test_resize_bilinear_identity_and_linear_ramp():
    img = np.random.default_rng(0).random((5, 7)).astype(np.float32)
    np.testing.assert_array_equal(resize_bilinear(img, 5, 7), img)
    ramp = np.tile(np.arange(98, dtype=np.float32), (3, 1))
    out = resize_bilinear(ramp, 3, 87)
    # Half-pixel centres: output column k samples (k + 0.5) * 98/87 - 0.5 (a linear ramp).
    np.testing.assert_allclose(out[0, 1:-1], (np.arange(1, 86) + 0.5) * 98 / 87 - 0.5, atol=1e-4)


def _image(depth: float) -> AbstractValue:
    img = ImageDepth32F(CFG.width, CFG.height)
    img.mutable_data[:] = depth
    return AbstractValue.Make(img)


def test_preprocessor_latency_buffer():
    pre = DepthPreprocessor(config=CFG)
    sim = Simulator(pre)
    context = sim.get_mutable_context()
    port = pre.GetInputPort("depth_image_32f")
    port.FixValue(context, _image(1.0))
    sim.Initialize()  # fills the buffer with the 1 m frame
    output = pre.GetOutputPort("processed_depth")
    assert output.size() == 58 * 87
    port.FixValue(context, _image(1.5))
    sim.AdvanceTo(0.05)  # t = 0 update pushes 1.5 m; one frame of latency still shows 1 m
    np.testing.assert_allclose(output.Eval(context), 0.0, atol=1e-6)
    sim.AdvanceTo(0.15)  # t = 0.1 pushes 1.5 m again; now it is the delayed frame
    np.testing.assert_allclose(output.Eval(context), 0.25, atol=1e-6)


def test_wall_one_metre_ahead_of_the_a1_camera():
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.005)
    handles = add_a1(plant)
    base_xyz = np.array([0.0, 0.0, 0.3])
    wall_x = base_xyz[0] + CAMERA_P_BC[0] + 1.0  # the wall's face, 1 m ahead of the lens
    plant.RegisterVisualGeometry(plant.world_body(), RigidTransform([wall_x + 0.1, 0.0, 0.5]),
                                 Box(0.2, 6.0, 4.0), "wall", [0.8, 0.8, 0.8, 1.0])
    plant.Finalize()
    sensor, pre = add_depth_camera(builder, scene_graph, config=CFG, plant=plant,
                                   camera_frame=handles.camera_frame)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant.SetPositions(plant.GetMyContextFromRoot(context),
                       standing_positions(plant, handles, base_xyz))
    depth = render_depth(sensor, sensor.GetMyContextFromRoot(context))
    assert depth.shape == (60, 106)
    assert depth[30, 53] == pytest.approx(1.0, abs=0.02)
    frame = render_processed_depth(sensor, sensor.GetMyContextFromRoot(context), CFG)
    assert frame[29, 43] == pytest.approx(1.0 / 2 - 0.5, abs=0.01)
