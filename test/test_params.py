# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The parameter schema: the shipped YAML files agree with it, and validation refuses bad values."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import pytest

from tmrp_ros.core import CameraModel, synthetic
from tmrp_ros.ros.launching import config_path
from tmrp_ros.ros.params import PARAMETERS, ParameterError, defaults, load_yaml, validate

if TYPE_CHECKING:
    from pathlib import Path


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


def test_array_values_as_ros2_param_set_sends_them() -> None:
    """rclpy hands a double array over as array.array('d'): accepted like a list (it was refused)."""
    import array

    q = array.array('d', [0.0, 0.0, math.sin(0.1), math.cos(0.1)])
    got = validate({'extrinsic.rotation': q, 'extrinsic.translation': np.array([0.1, 0.0, 0.0])})
    assert got.values['extrinsic.rotation'] == list(q)
    want = validate({'extrinsic.rotation': list(q), 'extrinsic.translation': [0.1, 0.0, 0.0]})
    np.testing.assert_array_equal(got.extrinsic.matrix, want.extrinsic.matrix)


@pytest.mark.parametrize(
    ('name', 'value', 'words'),
    [
        ('queue_size', 'abc', ('queue_size', "'abc'", 'integer')),
        ('channels', 'ir', ('channels', "'ir'", 'list of strings')),
        ('extrinsic.rotation', 'x', ('extrinsic.rotation', 'list of numbers')),
        ('max_source_pixels', 0, ('max_source_pixels', 'positive')),
        ('depth_camera_info_url', '/tmp/cam.yaml', ('depth_camera_info_url', 'file://')),
        ('rgb_camera_info_url', 'file:///no/such/cam.yaml', ('rgb_camera_info_url', '/no/such/cam.yaml')),
    ],
)
def test_errors_name_the_parameter_the_value_and_what_is_allowed(name: str, value: object, words: tuple[str]) -> None:
    with pytest.raises(ParameterError) as err:
        validate({name: value})
    for word in words:
        assert word in str(err.value)


def test_camera_info_urls_load_camera_calibration_files(tmp_path: Path) -> None:
    source, _, _ = synthetic.camera_pair((80, 72), (320, 180), distorted=True)
    (tmp_path / 'd.yaml').write_text(source.to_yaml('depth'))
    (tmp_path / 'bad.yaml').write_text('image_width: 3\n')
    got = validate({'depth_camera_info_url': (tmp_path / 'd.yaml').as_uri(), 'calibration': 'raw'})
    assert got.depth_calibration == CameraModel.from_yaml(tmp_path / 'd.yaml', 'raw')
    assert got.rgb_calibration is None
    with pytest.raises(ParameterError, match='rgb_camera_info_url'):
        validate({'rgb_camera_info_url': (tmp_path / 'bad.yaml').as_uri()})
