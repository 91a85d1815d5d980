"""Draws the scan dots in Meshcat as a fixed set of small spheres (for `simulate --show-scans`).

A Meshcat recording keeps transforms, not objects added later, so the spheres are created once
and then only moved; while the MeshcatVisualizer records, their poses go into its recording too,
so they survive into the --html replay.
"""
import numpy as np
from pydrake.geometry import Rgba, Sphere
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

TERRAIN_RGBA = Rgba(0.1, 0.4, 1.0, 1.0)
APEX_RGBA = Rgba(1.0, 0.2, 0.1, 1.0)


class ScanDotVisualizer(LeafSystem):
    """Moves one Meshcat sphere per scan dot every `period` seconds.

    .. pydrake_system::

        name: ScanDotVisualizer
        input_ports:
        - scan_points_W

    scan_points_W: (P + Q) * 3 world positions from ScanDotSensor (terrain dots, then apex dots).
    """

    def __init__(self, *, meshcat, num_terrain: int, num_apex: int, visualizer=None,
                 period: float = 0.05, radius: float = 0.012, prefix: str = "scan_dots"):
        super().__init__()
        self._meshcat, self._visualizer = meshcat, visualizer
        self._n = num_terrain + num_apex
        self._points = self.DeclareVectorInputPort("scan_points_W", 3 * self._n)
        self._paths = [f"/{prefix}/{'terrain' if k < num_terrain else 'apex'}/{k}"
                       for k in range(self._n)]
        for k, path in enumerate(self._paths):
            meshcat.SetObject(path, Sphere(radius), TERRAIN_RGBA if k < num_terrain else APEX_RGBA)
        self.DeclarePeriodicPublishEvent(period, 0.0, self._publish)

    def _publish(self, context):
        p = self._points.Eval(context).reshape(self._n, 3)
        t = context.get_time()
        recording = self._visualizer.get_mutable_recording() if self._visualizer else None
        frame = recording.frame(t) if recording is not None else None
        for path, x in zip(self._paths, p):
            X = RigidTransform(np.where(np.isfinite(x), x, 0.0))
            self._meshcat.SetTransform(path, X, t)
            if recording is not None:
                recording.SetTransform(frame, path, X)
