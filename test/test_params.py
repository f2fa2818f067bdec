# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The parameter schema: the shipped YAML files agree with it, and validation refuses bad values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tmrp_ros.core import synthetic
from tmrp_ros.launching import config_path
from tmrp_ros.params import PARAMETERS, ParameterError, defaults, load_yaml, validate


def test_config_file_documents_every_parameter_with_its_default() -> None:
    """config/tmrp_ros.yaml holds exactly the schema's names and defaults, each with a comment."""
    assert load_yaml(config_path('tmrp_ros.yaml')) == defaults()
    text = config_path('tmrp_ros.yaml').read_text()
    assert text.count('# ') >= len(PARAMETERS)


def test_synthetic_params_match_the_synthetic_rig() -> None:
    """config/synthetic.yaml's extrinsic is the synthetic camera pair's."""
    _, _, t = synthetic.camera_pair()
    settings = validate(load_yaml(config_path('synthetic.yaml')))
    np.testing.assert_allclose(settings.extrinsic.matrix, t.matrix, atol=1e-9)


def test_extrinsic_forms_agree() -> None:
    """translation + quaternion, rpy, 4x4 matrix and the opposite direction describe one transform."""
    q = [0.0, 0.0, math.sin(0.1), math.cos(0.1)]
    a = validate({'extrinsic.translation': [0.1, 0.0, 0.0], 'extrinsic.rotation': q}).extrinsic
    b = validate({'extrinsic.translation': [0.1, 0.0, 0.0], 'extrinsic.rpy': [0.0, 0.0, 0.2]}).extrinsic
    c = validate({'extrinsic.matrix': [float(x) for x in a.matrix.ravel()]}).extrinsic
    d = validate(
        {'extrinsic.matrix': [float(x) for x in a.inverse().matrix.ravel()], 'extrinsic.direction': 'target_to_source'}
    ).extrinsic
    for other in (b, c, d):
        np.testing.assert_allclose(other.matrix, a.matrix, atol=1e-12)


@pytest.mark.parametrize(
    ('values', 'match'),
    [
        ({'method': 'bilinear'}, 'method must be one of'),
        ({'queue_size': 0}, 'queue_size'),
        ({'discontinuity_ratio': -1.0}, 'discontinuity_ratio'),
        ({'depth_min': 2.0, 'depth_max': 1.0}, 'depth_min'),
        ({'channels': ['ir', 'ir']}, 'unique'),
        ({'channels': ['ir'], 'channel_interpolation': ['linear', 'nearest']}, 'one mode per channel'),
        ({'channels': ['ir/x']}, 'topic token'),
        ({'extrinsic.rotation': [0.0, 0.0, 0.0, 2.0]}, 'unit quaternion'),
        ({'extrinsic.matrix': [1.0, 2.0]}, '16 doubles'),
        ({'use_tf': 'yes'}, 'bool'),
        ({'nonsense': 1}, 'unknown parameter'),
    ],
)
def test_bad_values_are_refused(values: dict[str, object], match: str) -> None:
    """Each bad value gets a ParameterError that names it."""
    with pytest.raises(ParameterError, match=match):
        validate(values)
