# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Rigid transforms: constructors, inverse, composition, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tmrp_ros.core import CalibrationError, RigidTransform


def test_constructors_agree() -> None:
    """A 90 degree yaw with a translation, from quaternion, rpy and matrix, maps points alike."""
    t = [0.1, -0.2, 0.3]
    q = [0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4)]
    a = RigidTransform.from_quaternion(t, q)
    b = RigidTransform.from_rpy(t, [0.0, 0.0, math.pi / 2])
    m = np.eye(4)
    m[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    m[:3, 3] = t
    c = RigidTransform.from_matrix(m)
    p = np.array([[1.0, 0.0, 0.0]])
    for tr in (a, b, c):
        np.testing.assert_allclose(tr.apply(p), [[0.1, 0.8, 0.3]], atol=1e-12)
    np.testing.assert_allclose(a.quaternion_xyzw, q, atol=1e-12)


def test_rpy_order_is_fixed_axes_xyz() -> None:
    """from_rpy is Rz(yaw) Ry(pitch) Rx(roll), as in ROS."""
    r, p, y = 0.1, 0.2, 0.3
    tr = RigidTransform.from_rpy([0, 0, 0], [r, p, y])
    rx = RigidTransform.from_rpy([0, 0, 0], [r, 0, 0]).rotation
    ry = RigidTransform.from_rpy([0, 0, 0], [0, p, 0]).rotation
    rz = RigidTransform.from_rpy([0, 0, 0], [0, 0, y]).rotation
    np.testing.assert_allclose(tr.rotation, rz @ ry @ rx, atol=1e-15)


def test_inverse_and_composition() -> None:
    """T.inverse() @ T is the identity; composition maps through both."""
    t = RigidTransform.from_rpy([0.5, 0.1, -0.3], [0.3, -0.2, 1.0])
    ident = t.inverse() @ t
    np.testing.assert_allclose(ident.matrix, np.eye(4), atol=1e-12)
    p = np.array([[0.3, 0.4, 2.0]])
    np.testing.assert_allclose((t @ t).apply(p), t.apply(t.apply(p)), atol=1e-12)


@pytest.mark.parametrize(
    'make',
    [
        lambda: RigidTransform(rotation=np.diag([1.0, 1.0, 1.1]), translation=np.zeros(3)),
        lambda: RigidTransform(rotation=np.diag([1.0, 1.0, -1.0]), translation=np.zeros(3)),
        lambda: RigidTransform(rotation=np.eye(3), translation=[0.0, np.nan, 0.0]),
        lambda: RigidTransform.from_quaternion([0, 0, 0], [0.0, 0.0, 0.0, 0.5]),
        lambda: RigidTransform.from_matrix(np.ones((4, 4))),
    ],
)
def test_non_rigid_input_is_refused(make: object) -> None:
    """Scaled or reflecting rotations, non-unit quaternions, NaN and bad 4x4 matrices raise CalibrationError."""
    with pytest.raises(CalibrationError):
        make()  # type: ignore[operator]
