# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
numba kernels of the lens models: distortion, projection, iterative undistortion.

Only numba and numpy; contiguous arrays and scalars in, no allocation of large arrays, nothing raised.
Conventions (owned by :mod:`tmrp_ros.core.camera`): pixel centres at integer coordinates, normalized image
coordinates (x, y) = (X/Z, Y/Z), intrinsics packed as ``intr = [fx, fy, cx, cy, skew]`` and distortion packed as
``coeffs`` (8 float64):

- ``MODEL_NONE``: no distortion, ``coeffs`` ignored.
- ``MODEL_RATIONAL``: OpenCV's rational model, coeffs = (k1, k2, p1, p2, k3, k4, k5, k6); plumb_bob is the special
  case k4 = k5 = k6 = 0.
- ``MODEL_EQUIDISTANT``: OpenCV's fisheye model, coeffs = (k1, k2, k3, k4, 0, 0, 0, 0).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

MODEL_NONE = 0
MODEL_RATIONAL = 1
MODEL_EQUIDISTANT = 2

_MAX_NEWTON_ITERATIONS = 100


@njit(cache=True, nogil=True, inline='always')
def distort_rational(x: float, y: float, k: tuple[float, ...]) -> tuple[float, float]:
    """The rational model on a tuple of its 8 coefficients (see the module docstring); all zeros are the identity."""
    r2 = x * x + y * y
    num = 1.0 + r2 * (k[0] + r2 * (k[1] + r2 * k[4]))
    den = 1.0 + r2 * (k[5] + r2 * (k[6] + r2 * k[7]))
    radial = num / den
    xy = x * y
    xd = x * radial + 2.0 * k[2] * xy + k[3] * (r2 + 2.0 * x * x)
    yd = y * radial + k[2] * (r2 + 2.0 * y * y) + 2.0 * k[3] * xy
    return xd, yd


@njit(cache=True, nogil=True)
def distort(x: float, y: float, model: int, k: np.ndarray) -> tuple[float, float]:
    """Map undistorted normalized coordinates to distorted normalized coordinates."""
    if model == MODEL_RATIONAL:
        return distort_rational(x, y, (k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7]))
    if model == MODEL_EQUIDISTANT:
        r = math.sqrt(x * x + y * y)
        if r < 1e-15:
            return x, y
        th = math.atan(r)
        th2 = th * th
        thd = th * (1.0 + th2 * (k[0] + th2 * (k[1] + th2 * (k[2] + th2 * k[3]))))
        s = thd / r
        return x * s, y * s
    return x, y


@njit(cache=True, nogil=True)
def _distort_jacobian(x: float, y: float, k: np.ndarray) -> tuple[float, float, float, float, float, float]:
    """Rational model: distorted (xd, yd) and the Jacobian d(xd, yd)/d(x, y) as (j00, j01, j10, j11)."""
    r2 = x * x + y * y
    num = 1.0 + r2 * (k[0] + r2 * (k[1] + r2 * k[4]))
    den = 1.0 + r2 * (k[5] + r2 * (k[6] + r2 * k[7]))
    dnum = k[0] + r2 * (2.0 * k[1] + 3.0 * r2 * k[4])
    dden = k[5] + r2 * (2.0 * k[6] + 3.0 * r2 * k[7])
    radial = num / den
    dradial = (dnum * den - num * dden) / (den * den)
    p1 = k[2]
    p2 = k[3]
    xy = x * y
    xd = x * radial + 2.0 * p1 * xy + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * xy
    j00 = radial + 2.0 * x * x * dradial + 2.0 * p1 * y + 6.0 * p2 * x
    j01 = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y
    j10 = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y
    j11 = radial + 2.0 * y * y * dradial + 6.0 * p1 * y + 2.0 * p2 * x
    return xd, yd, j00, j01, j10, j11


@njit(cache=True, nogil=True)
def undistort(
    xd: float, yd: float, fx: float, fy: float, model: int, k: np.ndarray, max_r2: float, tol_px: float
) -> tuple[float, float, bool]:
    """
    Solve distort(x, y) = (xd, yd) for the undistorted normalized (x, y).

    Newton's method with step halving, run until the residual, measured in pixels, is at most ``tol_px``.
    Returns (x, y, converged); a point that leaves the model's valid radius or does not converge is not converged.
    """
    if model == MODEL_NONE:
        return xd, yd, True
    if model == MODEL_EQUIDISTANT:
        rd = math.sqrt(xd * xd + yd * yd)
        if rd < 1e-15:
            return xd, yd, True
        fpx = max(abs(fx), abs(fy))
        th = min(rd, 1.5)
        for _ in range(_MAX_NEWTON_ITERATIONS):
            th2 = th * th
            poly = 1.0 + th2 * (k[0] + th2 * (k[1] + th2 * (k[2] + th2 * k[3])))
            err = th * poly - rd
            if abs(err) * fpx <= tol_px:
                r = math.tan(th)
                if th <= 0.0 or th >= 0.5 * math.pi or r * r > max_r2:
                    return math.nan, math.nan, False
                return xd * r / rd, yd * r / rd, True
            dpoly = 1.0 + th2 * (3.0 * k[0] + th2 * (5.0 * k[1] + th2 * (7.0 * k[2] + th2 * 9.0 * k[3])))
            if dpoly <= 0.0:
                return math.nan, math.nan, False
            th -= err / dpoly
            if th <= 0.0 or th >= 0.5 * math.pi:
                return math.nan, math.nan, False
        return math.nan, math.nan, False
    x = xd
    y = yd
    px, py, j00, j01, j10, j11 = _distort_jacobian(x, y, k)
    ex = xd - px
    ey = yd - py
    err = math.sqrt((fx * ex) ** 2 + (fy * ey) ** 2)
    for _ in range(_MAX_NEWTON_ITERATIONS):
        if err <= tol_px:
            if x * x + y * y > max_r2:
                return math.nan, math.nan, False
            return x, y, True
        det = j00 * j11 - j01 * j10
        if det == 0.0 or not math.isfinite(det):
            return math.nan, math.nan, False
        dx = (j11 * ex - j01 * ey) / det
        dy = (-j10 * ex + j00 * ey) / det
        step = 1.0
        improved = False
        for _halving in range(30):
            nx = x + step * dx
            ny = y + step * dy
            if nx * nx + ny * ny <= max_r2 * 1.0000001 + 1e-12:
                qx, qy, a00, a01, a10, a11 = _distort_jacobian(nx, ny, k)
                nex = xd - qx
                ney = yd - qy
                nerr = math.sqrt((fx * nex) ** 2 + (fy * ney) ** 2)
                if nerr < err:
                    x = nx
                    y = ny
                    ex = nex
                    ey = ney
                    err = nerr
                    j00 = a00
                    j01 = a01
                    j10 = a10
                    j11 = a11
                    improved = True
                    break
            step *= 0.5
        if not improved:
            break
    if err <= tol_px and x * x + y * y <= max_r2:
        return x, y, True
    return math.nan, math.nan, False


@njit(cache=True, nogil=True, parallel=True)
def build_ray_table(
    width: int,
    height: int,
    intr: np.ndarray,
    model: int,
    k: np.ndarray,
    max_r2: float,
    tol_px: float,
    rays_out: np.ndarray,
) -> int:
    """
    Fill rays_out (H, W, 2) float64 with the undistorted normalized ray (x, y) of every pixel centre.

    Pixels whose undistortion does not converge get NaN. Returns the number of valid pixels.
    """
    fx = intr[0]
    fy = intr[1]
    cx = intr[2]
    cy = intr[3]
    skew = intr[4]
    counts = np.zeros(height, np.int64)
    for j in prange(height):
        n = 0
        for i in range(width):
            yd = (j - cy) / fy
            xd = (i - cx - skew * yd) / fx
            x, y, ok = undistort(xd, yd, fx, fy, model, k, max_r2, tol_px)
            if ok:
                rays_out[j, i, 0] = x
                rays_out[j, i, 1] = y
                n += 1
            else:
                rays_out[j, i, 0] = math.nan
                rays_out[j, i, 1] = math.nan
        counts[j] = n
    return int(counts.sum())


@njit(cache=True, nogil=True, parallel=True)
def project_points(
    points: np.ndarray,
    intr: np.ndarray,
    model: int,
    k: np.ndarray,
    max_r2: float,
    uv_out: np.ndarray,
    valid_out: np.ndarray,
) -> None:
    """Project (N, 3) float64 camera-frame points to (N, 2) pixels; invalid when Z <= 0, non-finite or outside the lens' domain."""
    n = points.shape[0]
    for p in prange(n):
        zc = points[p, 2]
        if not (zc > 0.0) or not math.isfinite(zc):
            uv_out[p, 0] = math.nan
            uv_out[p, 1] = math.nan
            valid_out[p] = False
            continue
        x = points[p, 0] / zc
        y = points[p, 1] / zc
        if not (x * x + y * y <= max_r2):
            uv_out[p, 0] = math.nan
            uv_out[p, 1] = math.nan
            valid_out[p] = False
            continue
        xd, yd = distort(x, y, model, k)
        uv_out[p, 0] = intr[0] * xd + intr[4] * yd + intr[2]
        uv_out[p, 1] = intr[1] * yd + intr[3]
        valid_out[p] = True


@njit(cache=True, nogil=True, parallel=True)
def unproject_pixels(
    uv: np.ndarray,
    intr: np.ndarray,
    model: int,
    k: np.ndarray,
    max_r2: float,
    tol_px: float,
    rays_out: np.ndarray,
    valid_out: np.ndarray,
) -> None:
    """Undistort (N, 2) float64 pixels to (N, 2) normalized rays; NaN and False where not converged."""
    fx = intr[0]
    fy = intr[1]
    for p in prange(uv.shape[0]):
        yd = (uv[p, 1] - intr[3]) / fy
        xd = (uv[p, 0] - intr[2] - intr[4] * yd) / fx
        if not (math.isfinite(xd) and math.isfinite(yd)):
            rays_out[p, 0] = math.nan
            rays_out[p, 1] = math.nan
            valid_out[p] = False
            continue
        x, y, ok = undistort(xd, yd, fx, fy, model, k, max_r2, tol_px)
        rays_out[p, 0] = x
        rays_out[p, 1] = y
        valid_out[p] = ok
