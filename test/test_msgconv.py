# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Image <-> numpy conversion: encodings, step padding, byte order, bad messages."""

from __future__ import annotations

import types

import numpy as np
import pytest

from tmrp_ros.core import EncodingError
from tmrp_ros.ros.msgconv import ImageBuffer, fill_image, fill_image_from_buffer, image_to_array


def _msg(arr: np.ndarray, encoding: str, *, pad: int = 0, big: bool = False) -> types.SimpleNamespace:
    a = arr.astype(arr.dtype.newbyteorder('>' if big else '<'))
    row = a.reshape(a.shape[0], -1).view(np.uint8)
    padded = np.zeros((a.shape[0], row.shape[1] + pad), np.uint8)
    padded[:, : row.shape[1]] = row
    return types.SimpleNamespace(
        height=a.shape[0],
        width=a.shape[1],
        encoding=encoding,
        is_bigendian=int(big),
        step=padded.shape[1],
        data=padded.tobytes(),
    )


@pytest.mark.parametrize(
    ('dtype', 'encoding'),
    [(np.uint16, '16UC1'), (np.float32, '32FC1'), (np.uint8, 'mono8'), (np.uint16, 'mono16'), (np.uint8, '8UC1')],
)
@pytest.mark.parametrize('pad', [0, 6])
@pytest.mark.parametrize('big', [False, True])
def test_round_trip(dtype: type, encoding: str, pad: int, big: bool) -> None:
    """Every single-channel encoding reads back exactly, with row padding and either byte order."""
    arr: np.ndarray = (np.arange(5 * 7).reshape(5, 7) * 3).astype(dtype)
    got = image_to_array(_msg(arr, encoding, pad=pad, big=big))
    assert got.dtype == np.dtype(dtype)
    np.testing.assert_array_equal(got, arr)
    out = types.SimpleNamespace()
    fill_image(out, got, encoding)
    back = image_to_array(out)
    np.testing.assert_array_equal(back, arr)
    assert out.step == 7 * np.dtype(dtype).itemsize


def test_native_input_is_a_view() -> None:
    """No copy on the way in when the byte order is native and the buffer is writable."""
    arr = np.arange(12, dtype=np.uint16).reshape(3, 4)
    msg = _msg(arr, '16UC1')
    msg.data = bytearray(msg.data)
    view = image_to_array(msg)
    view[0, 0] = 999
    assert np.frombuffer(msg.data, np.uint16)[0] == 999


@pytest.mark.parametrize(
    ('change', 'match'),
    [
        ({'encoding': 'yuv422'}, 'unsupported encoding'),
        ({'step': 3}, 'step'),
        ({'data': b'\x00' * 10}, 'data holds 10 bytes'),
        ({'height': 0}, 'positive'),
    ],
)
def test_bad_messages_raise_encoding_error(change: dict[str, object], match: str) -> None:
    """Malformed images are refused with a message naming the problem."""
    msg = _msg(np.zeros((4, 4), np.uint16), '16UC1')
    for key, value in change.items():
        setattr(msg, key, value)
    with pytest.raises(EncodingError, match=match):
        image_to_array(msg)


def test_allowed_encodings_are_enforced() -> None:
    """A depth input refuses a colour image."""
    with pytest.raises(EncodingError, match='accepted: 16UC1, 32FC1'):
        image_to_array(_msg(np.zeros((2, 2), np.uint8), 'mono8'), allowed=('16UC1', '32FC1'))


def test_scaled_camera_info_describes_the_scaled_model() -> None:
    """scale_camera_info (what the node publishes with target_scale) agrees with CameraModel.scaled."""
    from tmrp_ros.core import CameraModel
    from tmrp_ros.ros.msgconv import fill_camera_info, scale_camera_info
    from tmrp_ros.ros.params import validate

    rgb = CameraModel(
        width=640,
        height=480,
        K=[[500.0, 0.0, 319.5], [0.0, 505.0, 239.5], [0.0, 0.0, 1.0]],
        D=(0.1, -0.05, 0.001, 0.0, 0.01),
    )
    info = types.SimpleNamespace(roi=types.SimpleNamespace())
    fill_camera_info(info, rgb)
    target = validate({'target_scale': 0.5}).target_model(rgb)
    scale_camera_info(info, target.width, target.height)
    assert (info.width, info.height) == (320, 240)
    np.testing.assert_allclose(np.reshape(info.k, (3, 3)), target.K, atol=1e-12)
    np.testing.assert_allclose(np.reshape(info.p, (3, 4))[:, :3], target.K, atol=1e-12)


@pytest.mark.parametrize(('dtype', 'encoding'), [(np.uint16, '16UC1'), (np.float32, '32FC1')])
def test_an_image_buffer_is_the_message_data_without_a_copy(dtype: type, encoding: str) -> None:
    """What is written into ImageBuffer.array is the message's data: the same fields and bytes as fill_image."""
    image_type = pytest.importorskip('sensor_msgs.msg').Image  # the real message: its _data path

    buf = ImageBuffer(3, 5, dtype)
    assert buf.fits(3, 5, dtype)
    assert not buf.fits(5, 3, dtype)
    assert not buf.fits(3, 5, np.uint8)
    assert buf.array.shape == (3, 5)
    assert buf.array.dtype == dtype
    assert not buf.array.any()
    buf.array[...] = np.arange(15, dtype=dtype).reshape(3, 5)
    msg, ref = image_type(), image_type()
    fill_image_from_buffer(msg, buf)
    fill_image(ref, buf.array.copy())
    assert (msg.height, msg.width, msg.encoding, msg.step, msg.is_bigendian) == (
        ref.height,
        ref.width,
        ref.encoding,
        ref.step,
        ref.is_bigendian,
    )
    assert msg.encoding == encoding
    assert bytes(msg.data) == bytes(ref.data)
    buf.array[0, 0] = 99  # the message owns the buffer's bytes: no copy was made
    np.testing.assert_array_equal(image_to_array(msg)[0, 0], 99)
