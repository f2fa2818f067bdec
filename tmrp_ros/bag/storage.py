# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
How ``tmrp_bag register`` writes its output bags: SQLite tuning, and images stored without intermediate copies.

An image message is serialized as two parts (:class:`MessageParts`): the CDR bytes of every field before the pixels,
made by rosbags from the message with empty data and its length patched, and the pixels as a view of the array. A
sqlite3 output (:func:`prepare_writer`) then stores the two straight into SQLite's pages through an incremental blob
(a row inserted with ``zeroblob(n)``, then :meth:`sqlite3.Blob.write`). rosbags' own path builds the message in a
zeroed ``bytearray``, fills it, and Python's sqlite3 binds it as a transient blob that SQLite copies again: for a
7.4 MB depth image (#1) that path took 5.9-6.5 ms of one core a frame and this one 3.7-3.9 ms, the same bytes
(measured on our 2-core machine). Other storages (mcap) get the parts joined: one copy. The stored bytes are what
``serialize_cdr`` gives (tested).
"""

from __future__ import annotations

import sqlite3
import struct
from typing import TYPE_CHECKING, Any

import numpy as np

from tmrp_ros.bag.reader import IMAGE
from tmrp_ros.ros import msgconv

if TYPE_CHECKING:
    from collections.abc import Sequence

__all__ = ['SQLITE_PAGE_SIZE', 'SQLITE_WRITE_PRAGMAS', 'MessageParts', 'image_parts', 'prepare_writer', 'write_parts']

#: SQLite page size of the sqlite3 bags written (its largest): a 7.4 MB image is a chain of 113 overflow pages, not
#: 1,800 of the default 4 KiB, which measured 5.5 -> 4.3 ms per 2560x1440 image written. Any SQLite reads the file.
SQLITE_PAGE_SIZE = 65536
#: rosbag2's own default writing pragmas (its sqlite3 plugin's README: "optimized for performance"): no rollback
#: journal on disk, no fsync. The one transaction's commit otherwise synced the whole bag (about 440 MB for 60
#: frames at #1) and the journal before it: 12.8 -> 9.7-10.3 ms a frame here. An interrupted run still leaves no
#: output (the staging folder is renamed at the end); like `ros2 bag record`, a power cut right after a run can.
SQLITE_WRITE_PRAGMAS = ('journal_mode=MEMORY', 'synchronous=OFF')


_INSERT_ZEROBLOB = 'INSERT INTO messages (topic_id, timestamp, data) VALUES(?, ?, zeroblob(?))'


class MessageParts:
    """A serialized message as consecutive buffers (bytes or memoryviews), written in order; nbytes in all."""

    def __init__(self, parts: Sequence[bytes | memoryview]) -> None:
        """Keep the parts (views stay views: nothing is copied here)."""
        self.parts = tuple(parts)
        self.nbytes = sum(memoryview(p).nbytes for p in self.parts)

    def join(self) -> bytes:
        """The message as one bytes object (one copy)."""
        return b''.join(self.parts)


def image_parts(ts: Any, hdr: Any, arr: np.ndarray, encoding: str | None = None) -> MessageParts:
    """
    sensor_msgs/Image of the array (encoding from its dtype when not given), CDR, as (fields, pixels).

    The fields are rosbags' serialization of the message with no pixels, its last four bytes (the data length, 0)
    replaced by the array's byte count; the pixels are a view of the array's bytes (C order; a copy only when the
    array is not contiguous).
    """
    fields, data = msgconv.image_layout(arr, encoding)
    pixels = np.ascontiguousarray(data).reshape(-1).view(np.uint8)
    empty = ts.serialize_cdr(ts.types[IMAGE](header=hdr, data=np.empty(0, np.uint8), **fields), IMAGE)
    head = bytes(empty)
    if head[-4:] != b'\0\0\0\0':  # the sequence length ends the message (little-endian CDR)
        msg = f'unexpected CDR layout of {IMAGE}: it does not end with its data length'
        raise AssertionError(msg)
    return MessageParts((head[:-4] + struct.pack('<I', pixels.size), pixels.data))


class _BlobStorage:
    """rosbags' sqlite3 storage writer, with MessageParts written through an incremental blob; all else delegated."""

    def __init__(self, storage: Any) -> None:
        self._storage = storage

    def __getattr__(self, name: str) -> Any:
        return getattr(self._storage, name)

    def write(self, connection: Any, timestamp: int, data: Any) -> None:
        """One message row: bytes as rosbags writes them, MessageParts into a zero blob of its size."""
        if not isinstance(data, MessageParts):
            self._storage.write(connection, timestamp, data)
            return
        cursor = self._storage.cursor
        cursor.execute(_INSERT_ZEROBLOB, (connection.id, timestamp, data.nbytes))
        with self._storage.conn.blobopen('messages', 'data', cursor.lastrowid) as blob:
            for part in data.parts:
                blob.write(part)


def prepare_writer(writer: Any) -> None:
    """
    A freshly opened rosbags Writer (nothing written yet) set up for tmrp_bag's writing; only sqlite3 bags change.

    A sqlite3 bag gets SQLITE_PAGE_SIZE pages, SQLITE_WRITE_PRAGMAS, and blob writes of MessageParts where Python
    has Connection.blobopen (3.11) and messages are not compressed. Other storages: nothing. Call it on the thread that owns the writer (SQLite objects stay on theirs).
    """
    storage = getattr(writer, 'storage', None)
    conn = getattr(storage, 'conn', None)
    if not isinstance(conn, sqlite3.Connection):
        return
    conn.execute(f'PRAGMA page_size={SQLITE_PAGE_SIZE}')
    conn.execute('VACUUM')  # the schema is already there: VACUUM rewrites the (empty) file with the new page size
    for pragma in SQLITE_WRITE_PRAGMAS:
        conn.execute(f'PRAGMA {pragma}')
    compression = getattr(getattr(writer, 'compression_mode', None), 'name', 'NONE')
    if hasattr(conn, 'blobopen') and hasattr(storage, 'cursor') and compression == 'NONE':
        writer.storage = _BlobStorage(storage)


def write_parts(writer: Any, connection: Any, timestamp: int, message: MessageParts) -> None:
    """Write a MessageParts message: as parts where prepare_writer set that up, else joined."""
    if isinstance(getattr(writer, 'storage', None), _BlobStorage):
        writer.write(connection, timestamp, message)
    else:
        writer.write(connection, timestamp, message.join())
