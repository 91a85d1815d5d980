"""The onboard depth camera (a RealSense D435i as extreme-parkour models it) and its preprocessing.

Raw image: 106 x 60 at 87 deg horizontal FOV with square pixels, so the vertical FOV is
2*atan(30/53*tan(43.5 deg)) = 56.5 deg (IsaacGym's `horizontal_fov` camera, which EP uses, has
square pixels too; the D435's nominal 58 deg would need fy != fx). Preprocessing as EP's
`process_depth_image` (anchor_facts.md section 4): crop 2 bottom rows and 4 columns each side,
clip to [near_clip, far_clip] = [0, 2] m (too far / no hit -> far_clip), resize to 87 x 58, then
normalize (d - near)/(far - near) - 0.5, i.e. depth/2 - 0.5 in [-0.5, 0.5]. EP resizes bicubic;
we resize bilinear (half-pixel centres, torch's align_corners=False): with the default crop
only the width changes (98 -> 87), and bilinear never overshoots the clip range.
Frames refresh at 10 Hz and the policy sees the one before the latest (EP reads
depth_buffer[:, -2]): latency_frames = 1.

Headless, RenderEngineVtk draws through Mesa's llvmpipe, which by default hands each frame to one
rasterizer thread per core and waits for them: for frames this small the hand-off costs more than
it saves, and a training worker already keeps its core busy. `vtk_engine` (and
`add_vtk_renderer`, which uses it) therefore sets LP_NUM_THREADS=0 (rasterize in the calling
thread) unless the environment already sets it; it must be in place before the process's first
GL context. One frame over the combined course 0.56 ms against 0.84 ms with the default 2
threads, over flat ground 0.81-0.89 against 0.99 ms (interleaved A/B, 2 cores, 2026-12-25).
"""

import os
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (ClippingRange, DepthRange, DepthRenderCamera, MakeRenderEngineVtk,
                              RenderCameraCore, RenderEngineVtkParams)
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import CameraInfo, ImageDepth32F, RgbdSensor


@dataclass
class DepthCameraConfig:
    """Depth camera intrinsics, preprocessing and timing."""

    width: int = 106  # [px] raw
    height: int = 60  # [px] raw
    fov_x_deg: float = 87.0  # [deg] horizontal; square pixels set the vertical FOV
    renderer_name: str = "leeps_vtk"  # SceneGraph renderer (RenderEngineVtk, headless)
    render_near: float = 0.01  # [m] near clipping plane; anything closer reads near_clip
    near_clip: float = 0.0  # [m]
    far_clip: float = 2.0  # [m] farther surfaces and empty pixels read far_clip
    crop_top: int = 0  # [px]
    crop_bottom: int = 2  # [px]
    crop_left: int = 4  # [px]
    crop_right: int = 4  # [px]
    out_width: int = 87  # [px]
    out_height: int = 58  # [px]
    update_rate: float = 10.0  # [Hz]
    latency_frames: int = 1  # frames between the newest render and what the output shows


def fov_y(config: DepthCameraConfig) -> float:
    """Vertical field of view [rad] of square pixels at the configured horizontal FOV."""
    f = 0.5 * config.width / np.tan(0.5 * np.radians(config.fov_x_deg))
    return float(2.0 * np.arctan(0.5 * config.height / f))


def depth_render_camera(config: DepthCameraConfig) -> DepthRenderCamera:
    """Drake's camera model: +z forward, +y down, sensor frame = the parent camera frame."""
    core = RenderCameraCore(config.renderer_name,
                            CameraInfo(config.width, config.height, fov_y(config)),
                            ClippingRange(config.render_near, config.far_clip + 1.0),
                            RigidTransform())
    return DepthRenderCamera(core, DepthRange(config.render_near, config.far_clip))


@lru_cache(maxsize=16)
def _linear_taps(n_in: int, n_out: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Source indices i0, i1 and weight w of 1-D linear resampling with half-pixel centres."""
    src = np.clip((np.arange(n_out) + 0.5) * (n_in / n_out) - 0.5, 0.0, n_in - 1)
    i0 = np.floor(src).astype(np.intp)
    i1 = np.minimum(i0 + 1, n_in - 1)
    return i0, i1, (src - i0).astype(np.float32)


def resize_bilinear(image: np.ndarray, height: int, width: int) -> np.ndarray:
    """Bilinear resize of (..., H, W) to (..., height, width) (a copy when sizes match)."""
    r0, r1, wr = _linear_taps(image.shape[-2], height)
    c0, c1, wc = _linear_taps(image.shape[-1], width)
    top, bottom = image[..., r0, :], image[..., r1, :]
    rows = top + wr[:, None] * (bottom - top)
    left, right = rows[..., c0], rows[..., c1]
    return left + wc * (right - left)


def preprocess_depth(depth_image: np.ndarray, config: DepthCameraConfig) -> np.ndarray:
    """Raw metric depth (..., H, W) -> normalized (..., out_height, out_width) float32.

    Batched over any leading axes, so the training env shares it. inf (no hit or beyond the
    depth range) and NaN read far_clip; 0 (closer than render_near) reads near_clip.
    """
    c = config
    d = np.asarray(depth_image, dtype=np.float32)
    H, W = d.shape[-2:]
    d = d[..., c.crop_top:H - c.crop_bottom, c.crop_left:W - c.crop_right]
    d = np.nan_to_num(d, nan=c.far_clip, posinf=c.far_clip, neginf=c.near_clip)
    np.clip(d, c.near_clip, c.far_clip, out=d)
    d = resize_bilinear(d, c.out_height, c.out_width)
    d -= c.near_clip
    d *= 1.0 / (c.far_clip - c.near_clip)
    d -= 0.5
    return d.astype(np.float32, copy=False)


class DepthPreprocessor(LeafSystem):
    """Turns RgbdSensor depth images into the policy's delayed, normalized depth frames.

    .. pydrake_system::

        name: DepthPreprocessor
        input_ports:
        - depth_image_32f
        output_ports:
        - processed_depth

    depth_image_32f: ImageDepth32F [m] (RgbdSensor's port). processed_depth:
    (out_height*out_width,) row-major, normalized as `preprocess_depth`, the frame rendered
    latency_frames updates ago. Discrete state: a buffer of latency_frames + 1 processed frames,
    oldest first; a periodic update at update_rate renders and pushes a frame, and an
    initialization event fills the whole buffer with the first one. The output depends on the
    state only, so evaluating it never renders.
    """

    def __init__(self, *, config: DepthCameraConfig):
        super().__init__()
        self._config = config
        self._frame = config.out_height * config.out_width
        slots = config.latency_frames + 1
        self._image = self.DeclareAbstractInputPort(
            "depth_image_32f", AbstractValue.Make(ImageDepth32F(config.width, config.height)))
        self._buffer = self.DeclareDiscreteState(slots * self._frame)
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / config.update_rate, 0.0, self._push)
        self.DeclareInitializationDiscreteUpdateEvent(self._fill)
        self._output = self.DeclareVectorOutputPort(
            "processed_depth", self._frame, self._calc_output,
            prerequisites_of_calc={self.discrete_state_ticket(self._buffer)})

    def _processed(self, context) -> np.ndarray:
        raw = self._image.Eval(context).data[:, :, 0]
        return preprocess_depth(raw, self._config).ravel()

    def _push(self, context, discrete_state):
        old = context.get_discrete_state(self._buffer).value()
        discrete_state.set_value(self._buffer,
                                 np.concatenate([old[self._frame:], self._processed(context)]))

    def _fill(self, context, discrete_state):
        discrete_state.set_value(self._buffer,
                                 np.tile(self._processed(context), self._config.latency_frames + 1))

    def _calc_output(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._buffer).value()[:self._frame])


def vtk_engine():
    """A RenderEngineVtk whose llvmpipe rasterizes in the rendering thread (LP_NUM_THREADS=0,
    unless already set: module doc)."""
    os.environ.setdefault("LP_NUM_THREADS", "0")
    return MakeRenderEngineVtk(RenderEngineVtkParams())


def add_vtk_renderer(scene_graph, name: str) -> None:
    """Adds a RenderEngineVtk (`vtk_engine`) named `name` to scene_graph unless it has one."""
    if not scene_graph.HasRenderer(name):
        scene_graph.AddRenderer(name, vtk_engine())


def add_depth_camera(builder, scene_graph, *, config: DepthCameraConfig | None = None,
                     plant=None, camera_frame=None, parent_id=None,
                     X_PC: RigidTransform | None = None,
                     name: str = "depth_camera") -> tuple[RgbdSensor, DepthPreprocessor]:
    """Adds an RgbdSensor (RenderEngineVtk) and a DepthPreprocessor, connected.

    Mount it either on a plant frame in Drake's camera convention (`plant`, `camera_frame`,
    e.g. A1Handles.camera_frame; the plant must be finalized) or on a SceneGraph frame
    (`parent_id`, `X_PC`). The renderer `config.renderer_name` is added once if missing. The
    systems are named `name` and `name + "_preprocessor"`.
    """
    config = config or DepthCameraConfig()
    if camera_frame is not None:
        parent_id = plant.GetBodyFrameIdOrThrow(camera_frame.body().index())
        X_PC = camera_frame.GetFixedPoseInBodyFrame()
    if parent_id is None:
        raise ValueError("add_depth_camera: give plant + camera_frame, or parent_id (+ X_PC)")
    add_vtk_renderer(scene_graph, config.renderer_name)
    sensor = builder.AddNamedSystem(name, RgbdSensor(parent_id, X_PC or RigidTransform(),
                                                     depth_render_camera(config)))
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    pre = builder.AddNamedSystem(name + "_preprocessor", DepthPreprocessor(config=config))
    builder.Connect(sensor.depth_image_32F_output_port(), pre.GetInputPort("depth_image_32f"))
    return sensor, pre


def render_depth(sensor: RgbdSensor, sensor_context) -> np.ndarray:
    """Raw depth (H, W) float32 [m] for this context, rendered now (no Simulator step)."""
    return np.array(sensor.depth_image_32F_output_port().Eval(sensor_context).data[:, :, 0])


def render_processed_depth(sensor: RgbdSensor, sensor_context,
                           config: DepthCameraConfig) -> np.ndarray:
    """Normalized (out_height, out_width) frame for this context, without the latency buffer."""
    return preprocess_depth(render_depth(sensor, sensor_context), config)
