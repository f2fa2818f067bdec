# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The package's one small error hierarchy.

Every error raised on purpose by tmrp_ros is a :class:`TmrpError`. The subclasses say which input was at fault;
each message names the problem and the offending values. They also derive from :class:`ValueError` so callers that
only know the standard library still catch them.
"""

from __future__ import annotations

__all__ = ['CalibrationError', 'EncodingError', 'InputError', 'TmrpError']


class TmrpError(ValueError):
    """Base class of every error tmrp_ros raises on purpose."""


class CalibrationError(TmrpError):
    """A camera model or an extrinsic is unusable (zero or non-finite intrinsics, bad rotation, ...)."""


class InputError(TmrpError):
    """An image or point array has the wrong shape, dtype or size for the calibration it is used with."""


class EncodingError(TmrpError):
    """An image message's encoding, step or data length cannot be converted."""
