# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The ROS-free core of tmrp_ros: camera models, extrinsics, the TMRP kernel and the registration pipeline.

Imports numpy, numba, OpenCV (optional, tests and bench only) and PyYAML; never rclpy or rosbags. Conventions are
stated in :mod:`tmrp_ros.core.camera`.
"""

from __future__ import annotations

from tmrp_ros.core.camera import CameraInfoLike, CameraModel, DistortionModel
from tmrp_ros.core.errors import CalibrationError, EncodingError, InputError, TmrpError
from tmrp_ros.core.registration import (
    DEFAULT_DISCONTINUITY_RATIO,
    METHODS,
    Interpolation,
    Method,
    Registration,
    RegistrationResult,
    warm_up,
)
from tmrp_ros.core.tmrp import Filter, tmrp
from tmrp_ros.core.transform import RigidTransform

__all__ = [
    'DEFAULT_DISCONTINUITY_RATIO',
    'METHODS',
    'CalibrationError',
    'CameraInfoLike',
    'CameraModel',
    'DistortionModel',
    'EncodingError',
    'Filter',
    'InputError',
    'Interpolation',
    'Method',
    'Registration',
    'RegistrationResult',
    'RigidTransform',
    'TmrpError',
    'tmrp',
    'warm_up',
]
