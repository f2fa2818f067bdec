# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
librealsense's ``rs.align`` run offline through ``pyrealsense2.software_device``: the peer a RealSense user has.

Optional (``pip install tmrp_ros[peers]``; pyrealsense2's wheel needs libusb-1.0 on the system, e.g. Debian's
``libusb-1.0-0``). What it computes (shared/docs/realsense-align.md): a box per valid depth pixel between its two
projected corners, the smaller raw value where boxes overlap, no interpolation; the value is the source pixel's raw
uint16, **Z along the depth camera's axis**. It applies no lens distortion on either side for the models used here:
feed it cameras without distortion. :func:`depth_axis_to_target_z` re-expresses its output along the target's axis.
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from tmrp_ros.core import CameraModel, RigidTransform

__all__ = ['RsAlign', 'available', 'depth_axis_to_target_z']


def available() -> str | None:
    """None when pyrealsense2 imports, else the reason it does not (for a skip note)."""
    try:
        import pyrealsense2  # noqa: F401
    except ImportError as err:
        return f'pyrealsense2 is not usable here ({err}); pip install pyrealsense2 (and libusb-1.0)'
    return None


def _intrinsics(rs: Any, cam: CameraModel) -> Any:
    if cam.is_distorted:
        msg = 'rs.align is fed cameras without distortion only (it ignores most models); got a distorted camera'
        raise ValueError(msg)
    intr = rs.intrinsics()
    intr.width, intr.height = cam.width, cam.height
    intr.fx, intr.fy, intr.ppx, intr.ppy = cam.fx, cam.fy, cam.cx, cam.cy
    intr.model = rs.distortion.none
    intr.coeffs = [0.0] * 5
    return intr


class RsAlign:
    """One software device (a depth and a colour sensor) and one ``rs.align(rs.stream.color)``, kept across frames."""

    def __init__(
        self, source: CameraModel, target: CameraModel, t_target_source: RigidTransform, units_m: float = 0.001
    ):
        """Set the device up: two streams, their intrinsics, the depth -> colour extrinsic and the depth units."""
        import pyrealsense2 as rs

        self._rs = rs
        self.source, self.target = source, target
        self._dev = rs.software_device()
        self._depth_sensor = self._dev.add_sensor('Depth')
        self._colour_sensor = self._dev.add_sensor('Color')
        depth_stream = rs.video_stream()
        depth_stream.type, depth_stream.index, depth_stream.uid = rs.stream.depth, 0, 0
        depth_stream.width, depth_stream.height, depth_stream.fps = source.width, source.height, 30
        depth_stream.bpp, depth_stream.fmt = 2, rs.format.z16
        depth_stream.intrinsics = _intrinsics(rs, source)
        colour_stream = rs.video_stream()
        colour_stream.type, colour_stream.index, colour_stream.uid = rs.stream.color, 0, 1
        colour_stream.width, colour_stream.height, colour_stream.fps = target.width, target.height, 30
        colour_stream.bpp, colour_stream.fmt = 1, rs.format.y8
        colour_stream.intrinsics = _intrinsics(rs, target)
        self._depth_profile = self._depth_sensor.add_video_stream(depth_stream)
        self._colour_profile = self._colour_sensor.add_video_stream(colour_stream)
        self._depth_sensor.add_read_only_option(rs.option.depth_units, float(units_m))
        ext = rs.extrinsics()
        m = t_target_source.matrix
        ext.rotation = [float(v) for v in m[:3, :3].T.ravel()]  # column-major
        ext.translation = [float(v) for v in m[:3, 3]]
        self._depth_profile.register_extrinsics_to(self._colour_profile, ext)
        self._frames: dict[str, Any] = {}
        self._lock = threading.Lock()
        self._depth_sensor.open(self._depth_profile)
        self._colour_sensor.open(self._colour_profile)
        self._depth_sensor.start(lambda f: self._keep('depth', f))
        self._colour_sensor.start(lambda f: self._keep('colour', f))
        self._align = rs.align(rs.stream.color)
        self._number = 0
        self._colour_px = np.zeros((target.height, target.width), np.uint8)
        self._result: NDArray[np.uint16] | None = None
        self._block = rs.processing_block(self._process)
        self._block.start(lambda f: None)

    def _keep(self, name: str, frame: Any) -> None:
        frame.keep()
        with self._lock:
            self._frames[name] = frame

    def _push(self, sensor: Any, profile: Any, pixels: NDArray[Any], bpp: int) -> None:
        rs = self._rs
        sw = rs.software_video_frame()
        sw.pixels = pixels
        sw.bpp = bpp
        sw.stride = pixels.shape[1] * bpp
        sw.timestamp = self._number * 33.0
        sw.domain = rs.timestamp_domain.hardware_clock
        sw.frame_number = self._number
        sw.profile = profile.as_video_stream_profile()
        sensor.on_video_frame(sw)

    def _process(self, frame: Any, source: Any) -> None:
        with self._lock:
            frames = [self._frames['depth'], self._frames['colour']]
        composite = source.allocate_composite_frame(frames)
        aligned = self._align.process(composite.as_frameset()).get_depth_frame()
        self._result = np.asanyarray(aligned.get_data()).copy()

    def align(self, depth_raw: NDArray[np.uint16]) -> NDArray[np.uint16]:
        """
        One frame through rs.align.

        Args:
            depth_raw: (Hs, Ws) uint16 in depth units (0 invalid), the source raster.

        Returns:
            (Ht, Wt) uint16 in depth units, the colour raster; the depth camera's Z, not the colour camera's.
        """
        import time

        self._number += 1
        depth = np.ascontiguousarray(depth_raw, dtype=np.uint16)
        with self._lock:
            self._frames.pop('depth', None)
            self._frames.pop('colour', None)
        self._push(self._depth_sensor, self._depth_profile, depth, 2)
        self._push(self._colour_sensor, self._colour_profile, self._colour_px, 1)
        deadline = time.monotonic() + 5.0
        while True:
            with self._lock:
                ready = 'depth' in self._frames and 'colour' in self._frames
            if ready:
                break
            if time.monotonic() > deadline:
                msg = 'pyrealsense2 software device delivered no frames'
                raise RuntimeError(msg)
            time.sleep(0.0005)
        self._result = None
        self._block.invoke(self._frames['depth'])
        if self._result is None:
            msg = 'rs.align produced no frame'
            raise RuntimeError(msg)
        return self._result

    def close(self) -> None:
        """Stop and close both sensors."""
        for sensor in (self._depth_sensor, self._colour_sensor):
            sensor.stop()
            sensor.close()


def depth_axis_to_target_z(
    aligned_m: NDArray[np.float32], target: CameraModel, t_target_source: RigidTransform
) -> NDArray[np.float32]:
    """
    rs.align's depth-axis Z re-expressed as the target camera's Z along each target pixel's ray.

    A point P on the target ray r = (x, y, 1) at target depth z has source Z = (R^T (z r - t))_z; solving for z
    with the source Z given: z = (Z + (R^T t)_z) / (R^T r)_z.

    Args:
        aligned_m: (Ht, Wt) float32 metres of source-axis Z (NaN invalid).
        target: the target camera (its ray table).
        t_target_source: the extrinsic.
    """
    m = t_target_source.matrix
    rot, t = m[:3, :3], m[:3, 3]
    rays = target.ray_table
    r_src_z = rot[0, 2] * rays[..., 0] + rot[1, 2] * rays[..., 1] + rot[2, 2]  # (R^T r)_z
    rt_t_z = rot[:, 2] @ t  # (R^T t)_z
    out: NDArray[np.float32] = ((aligned_m + rt_t_z) / r_src_z).astype(np.float32)
    return out
