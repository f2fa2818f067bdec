# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""tmrp_bag's output writing: images in two parts store exactly rosbags' serialization, in sqlite3 and mcap bags."""

from __future__ import annotations

import sqlite3
import sys
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest

from tmrp_ros.bag import messages as bagmsg
from tmrp_ros.bag.storage import (
    SQLITE_PAGE_SIZE,
    MessageParts,
    _BlobStorage,
    image_parts,
    prepare_writer,
    write_parts,
)

if TYPE_CHECKING:
    from pathlib import Path

pytest.importorskip('rosbags')

IMAGE = 'sensor_msgs/msg/Image'


def _typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def _images() -> list[tuple[str, np.ndarray, str | None]]:
    """(frame_id, array, encoding): frame_id lengths 0-7 move every later field's CDR alignment."""
    rng = np.random.default_rng(3)
    depth = rng.integers(0, 65535, (6, 10), dtype=np.uint16)
    return [
        ('', depth, None),
        ('a', depth, '16UC1'),
        ('ab', rng.random((5, 7), dtype=np.float32), None),
        ('abc', rng.integers(0, 255, (4, 3, 3), dtype=np.uint8), 'rgb8'),
        ('rgb_optical_frame', depth[:, ::2], None),  # not contiguous
        ('abcdefg', np.zeros((0, 4), np.uint16), None),  # no pixels
    ]


def test_image_parts_are_rosbags_serialization() -> None:
    """Fields then pixels, joined, are serialize_cdr's bytes for every alignment, dtype and layout."""
    ts = _typestore()
    for k, (frame_id, arr, encoding) in enumerate(_images()):
        hdr = bagmsg.header(ts, 1_700_000_000_123_456_789 + k, frame_id)
        parts = image_parts(ts, hdr, arr, encoding)
        want = bytes(ts.serialize_cdr(bagmsg.image(ts, hdr, arr, encoding), IMAGE))
        assert parts.nbytes == len(want)
        assert parts.join() == want
        assert len(parts.parts) == 2
        assert memoryview(parts.parts[1]).nbytes == arr.nbytes


def test_the_pixels_are_a_view_of_a_contiguous_array() -> None:
    """No copy of the pixels is made before storage: the second part shares the array's memory."""
    ts = _typestore()
    arr = np.arange(24, dtype=np.uint16).reshape(4, 6)
    parts = image_parts(ts, bagmsg.header(ts, 0, 'f'), arr)
    assert np.shares_memory(np.frombuffer(parts.parts[1], np.uint8), arr)


def _write(path: Path, storage: str, *, parts: bool, compress: bool = False) -> Any:
    """A bag of the test images on /img (parts: prepare_writer + write_parts; else rosbags' write), and the writer."""
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

    ts = _typestore()
    plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
    writer = Writer(path, version=9, storage_plugin=plugin)
    if compress:
        writer.set_compression(CompressionMode.MESSAGE, CompressionFormat.ZSTD)
    writer.open()
    if parts:
        prepare_writer(writer)
    conn = writer.add_connection('/img', IMAGE, typestore=ts)
    for k, (frame_id, arr, encoding) in enumerate(_images()):
        hdr = bagmsg.header(ts, 10 + k, frame_id)
        if parts:
            write_parts(writer, conn, 100 + k, image_parts(ts, hdr, arr, encoding))
        else:
            writer.write(conn, 100 + k, ts.serialize_cdr(bagmsg.image(ts, hdr, arr, encoding), IMAGE))
    storage_used = writer.storage
    writer.close()
    return storage_used


def _messages(path: Path) -> list[tuple[str, int, bytes]]:
    from rosbags.rosbag2 import Reader

    with Reader(path) as reader:
        return [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_a_bag_written_in_parts_equals_rosbags_own(tmp_path: Path, storage: str) -> None:
    """The same messages, stamps and metadata (counts, times) as rosbags' write path; the sqlite3 file intact."""
    used = _write(tmp_path / 'parts', storage, parts=True)
    _write(tmp_path / 'plain', storage, parts=False)
    assert isinstance(used, _BlobStorage) == (storage == 'sqlite3' and sys.version_info >= (3, 11))
    got, want = _messages(tmp_path / 'parts'), _messages(tmp_path / 'plain')
    assert len(want) == len(_images())
    assert got == want
    meta_got = (tmp_path / 'parts' / 'metadata.yaml').read_text()
    meta_want = (tmp_path / 'plain' / 'metadata.yaml').read_text()
    assert meta_got.replace('parts', 'X') == meta_want.replace('plain', 'X')
    if storage == 'sqlite3':
        db = sqlite3.connect(tmp_path / 'parts' / 'parts.db3')
        try:
            assert db.execute('PRAGMA integrity_check').fetchone() == ('ok',)
            assert db.execute('PRAGMA page_size').fetchone() == (SQLITE_PAGE_SIZE,)
        finally:
            db.close()


def test_sqlite_outputs_are_written_as_rosbag2_writes_them(tmp_path: Path) -> None:
    """The sqlite3 writer gets rosbag2's default writing pragmas (no journal file, no fsync) and large pages."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    writer = Writer(tmp_path / 'out', version=9, storage_plugin=StoragePlugin.SQLITE3)
    writer.open()
    try:
        prepare_writer(writer)
        conn = writer.storage.conn  # type: ignore[union-attr]
        assert conn.execute('PRAGMA journal_mode').fetchone() == ('memory',)
        assert conn.execute('PRAGMA synchronous').fetchone() == (0,)
        assert conn.execute('PRAGMA page_size').fetchone() == (SQLITE_PAGE_SIZE,)
    finally:
        writer.close()


def test_compressed_messages_keep_rosbags_write_path(tmp_path: Path) -> None:
    """With message compression rosbags compresses what it is given: parts are joined for it, the bag equal."""
    used = _write(tmp_path / 'parts', 'sqlite3', parts=True, compress=True)
    _write(tmp_path / 'plain', 'sqlite3', parts=False, compress=True)
    assert not isinstance(used, _BlobStorage)
    assert _messages(tmp_path / 'parts') == _messages(tmp_path / 'plain')


def test_message_parts_count_and_join_every_part() -> None:
    """nbytes and join over bytes and memoryviews of any item size."""
    arr = np.arange(5, dtype=np.float32)
    parts = MessageParts((b'ab', arr.data, b''))
    assert parts.nbytes == 2 + 20
    assert parts.join() == b'ab' + arr.tobytes()
