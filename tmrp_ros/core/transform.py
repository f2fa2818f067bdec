# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
Rigid transforms between camera frames.

Convention: a transform named ``T_target_source`` maps points given in the source frame into the target frame,
``p_target = R @ p_source + t``. The paper's eq. 1 states R, t in the opposite direction (target to source) and
inverts them; :meth:`RigidTransform.inverse` does that. Translations are in metres.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from tmrp_ros.core.errors import CalibrationError, InputError

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, NDArray

__all__ = ['RigidTransform']

#: Largest deviation of R^T R from the identity (and of det R from 1) that still counts as a rotation.
ORTHONORMAL_TOLERANCE = 1e-6
#: Largest deviation of a quaternion's norm from 1 that is silently normalised away.
QUATERNION_NORM_TOLERANCE = 1e-3


def _as_float_array(value: ArrayLike, shape: tuple[int, ...], name: str) -> NDArray[np.float64]:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        msg = f'{name} must be numeric with shape {shape}, got {value!r}'
        raise CalibrationError(msg) from None
    if arr.size == int(np.prod(shape)):
        arr = arr.reshape(shape)
    if arr.shape != shape or not np.all(np.isfinite(arr)):
        msg = f'{name} must be finite with shape {shape}, got {arr.tolist()}'
        raise CalibrationError(msg)
    return arr


class RigidTransform:
    """
    A rotation and a translation, ``p_target = rotation @ p_source + translation``.

    Attributes:
        rotation: (3, 3) float64 orthonormal matrix with determinant +1.
        translation: (3,) float64, metres.

    Raises:
        CalibrationError: a non-orthonormal or reflecting rotation, non-finite values, wrong shapes.
    """

    rotation: NDArray[np.float64]
    translation: NDArray[np.float64]

    def __init__(self, rotation: ArrayLike, translation: ArrayLike) -> None:
        """Validate the rotation and freeze the arrays."""
        rot = _as_float_array(rotation, (3, 3), 'rotation')
        trans = _as_float_array(translation, (3,), 'translation')
        err = float(np.max(np.abs(rot.T @ rot - np.eye(3))))
        det = float(np.linalg.det(rot))
        if err > ORTHONORMAL_TOLERANCE or abs(det - 1.0) > ORTHONORMAL_TOLERANCE:
            msg = (
                f'rotation is not orthonormal with det +1 (max |R^T R - I| = {err:.3g}, det = {det:.6g}): '
                f'{rot.tolist()}'
            )
            raise CalibrationError(msg)
        rot.setflags(write=False)
        trans.setflags(write=False)
        object.__setattr__(self, 'rotation', rot)
        object.__setattr__(self, 'translation', trans)

    def __setattr__(self, name: str, value: object) -> None:
        """Transforms are immutable."""
        msg = f'RigidTransform is immutable; cannot set {name!r}'
        raise AttributeError(msg)

    def __eq__(self, other: object) -> bool:
        """Exact equality of rotation and translation."""
        if not isinstance(other, RigidTransform):
            return NotImplemented
        return bool(
            np.array_equal(self.rotation, other.rotation) and np.array_equal(self.translation, other.translation)
        )

    def __hash__(self) -> int:
        """Hash of the defining values."""
        return hash((self.rotation.tobytes(), self.translation.tobytes()))

    def __repr__(self) -> str:
        """Readable form with the 4x4 matrix."""
        return f'RigidTransform(rotation={self.rotation.tolist()}, translation={self.translation.tolist()})'

    # ---------------------------------------------------------------- constructors
    @classmethod
    def identity(cls) -> RigidTransform:
        """The transform that changes nothing."""
        return cls(rotation=np.eye(3), translation=np.zeros(3))

    @classmethod
    def from_quaternion(cls, translation: ArrayLike, quaternion_xyzw: ArrayLike) -> RigidTransform:
        """
        Build from a translation (metres) and a unit quaternion (x, y, z, w), as in geometry_msgs/Transform.

        Raises:
            CalibrationError: a quaternion whose norm is further than 1e-3 from 1 (or zero, or non-finite).
        """
        q = _as_float_array(quaternion_xyzw, (4,), 'quaternion (x, y, z, w)')
        norm = float(np.linalg.norm(q))
        if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
            msg = f'quaternion (x, y, z, w) = {q.tolist()} is not a unit quaternion (norm {norm:.6g})'
            raise CalibrationError(msg)
        x, y, z, w = q / norm
        rot = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )
        return cls(rotation=rot, translation=_as_float_array(translation, (3,), 'translation'))

    @classmethod
    def from_rpy(cls, translation: ArrayLike, rpy: ArrayLike) -> RigidTransform:
        """
        Build from a translation (metres) and roll, pitch, yaw (radians) about fixed X, Y, Z axes (ROS/URDF).

        The rotation is Rz(yaw) @ Ry(pitch) @ Rx(roll).
        """
        roll, pitch, yaw = _as_float_array(rpy, (3,), 'rpy')
        cr, sr = math.cos(roll), math.sin(roll)
        cp, sp = math.cos(pitch), math.sin(pitch)
        cy, sy = math.cos(yaw), math.sin(yaw)
        rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
        ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
        rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
        return cls(rotation=rz @ ry @ rx, translation=_as_float_array(translation, (3,), 'translation'))

    @classmethod
    def from_matrix(cls, matrix: ArrayLike) -> RigidTransform:
        """
        Build from a 4x4 homogeneous matrix (16 values row-major are accepted too).

        Raises:
            CalibrationError: the last row is not (0, 0, 0, 1) or the rotation block is not a rotation.
        """
        m = _as_float_array(matrix, (4, 4), 'matrix')
        if not np.allclose(m[3], [0.0, 0.0, 0.0, 1.0], rtol=0, atol=1e-9):
            msg = f'the last row of a rigid 4x4 matrix must be (0, 0, 0, 1), got {m[3].tolist()}'
            raise CalibrationError(msg)
        return cls(rotation=m[:3, :3], translation=m[:3, 3])

    # ---------------------------------------------------------------- algebra
    @property
    def matrix(self) -> NDArray[np.float64]:
        """(4, 4) float64 homogeneous matrix."""
        m = np.eye(4)
        m[:3, :3] = self.rotation
        m[:3, 3] = self.translation
        return m

    @property
    def quaternion_xyzw(self) -> NDArray[np.float64]:
        """The rotation as a unit quaternion (x, y, z, w) with w >= 0."""
        r = self.rotation
        tr = float(np.trace(r))
        if tr > 0:
            s = math.sqrt(tr + 1.0) * 2
            q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s]
        elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
            s = math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2
            q = [0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s]
        elif r[1, 1] > r[2, 2]:
            s = math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2
            q = [(r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s]
        else:
            s = math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2
            q = [(r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s, (r[1, 0] - r[0, 1]) / s]
        qa = np.array(q)
        qa /= np.linalg.norm(qa)
        return -qa if qa[3] < 0 else qa

    def inverse(self) -> RigidTransform:
        """The transform in the opposite direction: ``T_source_target`` from ``T_target_source``."""
        rot_t = self.rotation.T
        return RigidTransform(rotation=rot_t, translation=-rot_t @ self.translation)

    def __matmul__(self, other: RigidTransform) -> RigidTransform:
        """Compose: ``T_c_b @ T_b_a`` is ``T_c_a``."""
        return RigidTransform(
            rotation=self.rotation @ other.rotation,
            translation=self.rotation @ other.translation + self.translation,
        )

    def apply(self, points: ArrayLike) -> NDArray[np.float64]:
        """Map (N, 3) source-frame points into the target frame."""
        pts = np.asarray(points, dtype=np.float64)
        if pts.shape[-1] != 3:
            msg = f'points must have shape (..., 3), got {pts.shape}'
            raise InputError(msg)
        out: NDArray[np.float64] = pts @ self.rotation.T + self.translation
        return out
