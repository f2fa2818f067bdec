# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The Azure Kinect Sensor SDK's lens model, float32: mode intrinsics, projection, Newton unprojection, the xy table.

What method k4a needs of the SDK (:class:`~tmrp_ros.core.backends.K4aBackend`), apart from reading a device's
calibration (:mod:`tmrp_ros.core.k4a`, which builds on this and on the rest of the core; this module imports
nothing of the package but the camera model and the errors). Centre-origin pixels, normalized coordinates at depth
1, float32 arithmetic as in the SDK; built from the description in shared/docs/azure-kinect.md, not from SDK code.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from tmrp_ros.core.camera import CameraModel
from tmrp_ros.core.errors import CalibrationError

if TYPE_CHECKING:
    from numpy.typing import NDArray

__all__ = ['K4aIntrinsics', 'xy_table']

F32 = np.float32


@dataclasses.dataclass(frozen=True)
class K4aIntrinsics:
    """
    One camera's mode-specific intrinsics, as the SDK holds them (float32, pixels, centre origin).

    Attributes:
        width: output width of the mode, pixels.
        height: output height of the mode, pixels.
        cx, cy, fx, fy: principal point and focal lengths, pixels.
        k: (k1, k2, k3, k4, k5, k6).
        codx, cody: centre of distortion (0 in Brown-Conrady blobs).
        p1, p2: tangential coefficients.
        metric_radius: largest normalized radius the model is valid for.
        rational_6kt: the deprecated Rational6KT variant (no factor 2 in the tangential cross terms).
    """

    width: int
    height: int
    cx: float
    cy: float
    fx: float
    fy: float
    k: tuple[float, float, float, float, float, float]
    codx: float
    cody: float
    p1: float
    p2: float
    metric_radius: float
    rational_6kt: bool = False

    def camera_model(self) -> CameraModel:
        """The same lens as a ROS rational_polynomial CameraModel (exact for Brown-Conrady with codx = cody = 0)."""
        k1, k2, k3, k4, k5, k6 = self.k
        return CameraModel(
            width=self.width,
            height=self.height,
            K=[[float(self.fx), 0.0, float(self.cx)], [0.0, float(self.fy), float(self.cy)], [0.0, 0.0, 1.0]],
            D=(k1, k2, self.p1, self.p2, k3, k4, k5, k6),
            distortion_model='rational_polynomial',
        )

    @classmethod
    def from_camera_model(cls, model: CameraModel) -> K4aIntrinsics:
        """
        Brown-Conrady intrinsics of a plumb_bob or rational_polynomial CameraModel (for method k4a on any camera).

        The metric radius is where the model stops growing (:attr:`CameraModel.max_radius2`), at most 1e3.
        """
        if model.distortion_model == 'equidistant' and model.is_distorted:
            msg = 'method k4a needs a plumb_bob or rational_polynomial lens, got equidistant'
            raise CalibrationError(msg)
        d = list(model.D) + [0.0] * (8 - len(model.D))
        k1, k2, p1, p2, k3, k4, k5, k6 = d
        if float(model.K[0, 1]) != 0.0:
            msg = 'method k4a has no skew term; K[0, 1] must be 0'
            raise CalibrationError(msg)
        radius = min(math.sqrt(model.max_radius2), 1e3)
        return cls(
            width=model.width,
            height=model.height,
            cx=model.cx,
            cy=model.cy,
            fx=model.fx,
            fy=model.fy,
            k=(k1, k2, k3, k4, k5, k6),
            codx=0.0,
            cody=0.0,
            p1=p1,
            p2=p2,
            metric_radius=radius,
        )

    def array(self) -> NDArray[np.float32]:
        """[cx, cy, fx, fy, k1..k6, codx, cody, p1, p2, metric_radius, rational_6kt] float32, for kernels."""
        return np.array(
            [
                self.cx,
                self.cy,
                self.fx,
                self.fy,
                *self.k,
                self.codx,
                self.cody,
                self.p1,
                self.p2,
                self.metric_radius,
                1.0 if self.rational_6kt else 0.0,
            ],
            dtype=F32,
        )


def _project(intr: NDArray[np.float32], x: NDArray[np.float32], y: NDArray[np.float32]) -> tuple[Any, ...]:
    """SDK projection of normalized points (float32 arrays): (u, v, valid, J00, J01, J10, J11)."""
    cx, cy, fx, fy, k1, k2, k3, k4, k5, k6, codx, cody, p1, p2, mr, r6kt = intr
    xp = (x - codx).astype(F32)
    yp = (y - cody).astype(F32)
    xp2 = xp * xp
    yp2 = yp * yp
    xyp = xp * yp
    rs = xp2 + yp2
    valid = rs <= mr * mr
    rss = rs * rs
    rsc = rss * rs
    a = F32(1) + k1 * rs + k2 * rss + k3 * rsc
    b = F32(1) + k4 * rs + k5 * rss + k6 * rsc
    with np.errstate(divide='ignore', invalid='ignore'):
        bi = np.where(b != 0, F32(1) / b, F32(1)).astype(F32)
    d = (a * bi).astype(F32)
    two_xy = F32(1.0 if r6kt else 2.0) * xyp
    xd = xp * d + p2 * (rs + F32(2) * xp2) + p1 * two_xy
    yd = yp * d + p1 * (rs + F32(2) * yp2) + p2 * two_xy
    u = fx * (xd + codx) + cx
    v = fy * (yd + cody) + cy
    # Jacobian d(u, v) / d(x, y), used by the Newton unprojection
    da = k1 + F32(2) * k2 * rs + F32(3) * k3 * rss
    db = k4 + F32(2) * k5 * rs + F32(3) * k6 * rss
    dd = ((da * b - a * db) * bi * bi).astype(F32)
    t = F32(1.0 if r6kt else 2.0)
    dxdx = d + F32(2) * xp2 * dd + F32(6) * p2 * xp + t * p1 * yp
    dxdy = F32(2) * xyp * dd + F32(2) * p2 * yp + t * p1 * xp
    dydx = F32(2) * xyp * dd + F32(2) * p1 * xp + t * p2 * yp
    dydy = d + F32(2) * yp2 * dd + F32(6) * p1 * yp + t * p2 * xp
    return (
        u.astype(F32),
        v.astype(F32),
        valid,
        (fx * dxdx).astype(F32),
        (fx * dxdy).astype(F32),
        (fy * dydx).astype(F32),
        (fy * dydy).astype(F32),
    )


def _unproject(intr: NDArray[np.float32], u: NDArray[np.float32], v: NDArray[np.float32]) -> tuple[Any, ...]:
    """SDK unprojection of pixels to normalized rays: starting guess, <= 20 Newton passes, valid iff e <= 1e-6."""
    cx, cy, fx, fy, k1, k2, k3, k4, k5, k6, codx, cody, p1, p2, _mr, _r6 = intr
    xd = ((u - cx) / fx - codx).astype(F32)
    yd = ((v - cy) / fy - cody).astype(F32)
    rs = xd * xd + yd * yd
    rss = rs * rs
    rsc = rss * rs
    num = F32(1) + k1 * rs + k2 * rss + k3 * rsc
    den = F32(1) + k4 * rs + k5 * rss + k6 * rsc
    with np.errstate(divide='ignore', invalid='ignore'):
        ratio = np.where(num != 0, den / num, F32(1)).astype(F32)
    x = (xd * ratio).astype(F32)
    y = (yd * ratio).astype(F32)
    x0, y0 = x.copy(), y.copy()
    x = (x0 - ((y0 * y0 + F32(3) * x0 * x0) * p2 + F32(2) * x0 * y0 * p1)).astype(F32)
    y = (y0 - ((x0 * x0 + F32(3) * y0 * y0) * p1 + F32(2) * x0 * y0 * p2)).astype(F32)
    x = (x + codx).astype(F32)
    y = (y + cody).astype(F32)
    n = u.shape[0]
    best_x, best_y = x.copy(), y.copy()
    best_e = np.full(n, np.inf, dtype=F32)
    active = np.ones(n, bool)
    radius_ok = np.ones(n, bool)
    for it in range(20):
        pu, pv, pvalid, j00, j01, j10, j11 = _project(intr, x, y)
        radius_ok &= pvalid | ~active
        active &= pvalid
        ru = (u - pu).astype(F32)
        rv = (v - pv).astype(F32)
        e = (ru * ru + rv * rv).astype(F32)
        worse = active & (e >= best_e)
        x = np.where(worse, best_x, x)
        y = np.where(worse, best_y, y)
        active &= ~worse
        better = active & (e < best_e)
        best_x = np.where(better, x, best_x)
        best_y = np.where(better, y, best_y)
        best_e = np.where(better, e, best_e)
        active &= ~(e < F32(1e-22))
        if it == 19 or not active.any():
            break
        det = (j00 * j11 - j01 * j10).astype(F32)
        with np.errstate(divide='ignore', invalid='ignore'):
            inv = np.where(det != 0, F32(1) / det, F32(0)).astype(F32)
        dx = ((j11 * ru - j01 * rv) * inv).astype(F32)
        dy = ((-j10 * ru + j00 * rv) * inv).astype(F32)
        x = np.where(active, x + dx, x).astype(F32)
        y = np.where(active, y + dy, y).astype(F32)
    valid = radius_ok & (best_e <= F32(1e-6))
    return best_x.astype(F32), best_y.astype(F32), valid


def xy_table(intr: K4aIntrinsics) -> NDArray[np.float32]:
    """(H, W, 2) float32 SDK unprojection of every pixel centre at depth 1; x = NaN, y = 0 where invalid."""
    jj, ii = np.mgrid[0 : intr.height, 0 : intr.width]
    x, y, valid = _unproject(intr.array(), ii.ravel().astype(F32), jj.ravel().astype(F32))
    x = np.where(valid, x, F32(np.nan))
    y = np.where(valid, y, F32(0))
    table: NDArray[np.float32] = np.stack([x, y], axis=1).reshape(intr.height, intr.width, 2).astype(F32)
    return table
