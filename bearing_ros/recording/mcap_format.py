"""The MCAP record layout (MCAP v0, https://mcap.dev/spec) shared by :mod:`.mcap_writer` and :mod:`.mcap_reader`.

Every record is an opcode (u8) and a body length (u64, little-endian) followed by the body; strings are a u32 byte
length and UTF-8 bytes, string maps a u32 byte length and (key, value) string pairs. A file starts and ends with
:data:`MAGIC`. A message record's 31 bytes before its payload (:data:`MESSAGE_HEAD`, :data:`MESSAGE_HEAD_DTYPE`):
opcode, length, channel id (u16), sequence (u32), log time and publish time (u64, ns).
"""
from __future__ import annotations

import struct
from typing import Mapping

import numpy as np

MAGIC = b'\x89MCAP0\r\n'
PROFILE = 'ros2'
ROS_DISTRO = 'jazzy'
LIBRARY = 'bearing_ros recording 0.1 (rosbag2_storage_mcap layout)'

OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_MESSAGE_INDEX = 1, 2, 3, 4, 5, 6, 7
OP_CHUNK_INDEX, OP_STATISTICS, OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 8, 11, 12, 13, 14, 15

#: opcode, body length
RECORD_HEAD = struct.Struct('<BQ')
#: opcode, length, channel id, sequence, log time, publish time
MESSAGE_HEAD = struct.Struct('<BQHIQQ')
#: :data:`MESSAGE_HEAD` as a numpy record (for reading many message records at once)
MESSAGE_HEAD_DTYPE = np.dtype([('op', 'u1'), ('length', '<u8'), ('channel', '<u2'), ('sequence', '<u4'),
                               ('log', '<u8'), ('publish', '<u8')])
U16, U32, U64 = struct.Struct('<H'), struct.Struct('<I'), struct.Struct('<Q')
#: 31 bytes of record around the CDR payload of a message
MESSAGE_OVERHEAD = MESSAGE_HEAD.size


def byte_fields(rows: np.ndarray, fields: Mapping[str, tuple[int, str]]) -> np.ndarray:
    """A structured view of the rows of the 2-D uint8 array ``rows``: field ``name`` of numpy type ``fmt`` (e.g.
    ``'<f8'``, ``('<f8', (2,))``) at byte ``offset`` of each row, for ``fields`` = {name: (offset, fmt)}. Assigning
    a column through it copies whole values at unaligned offsets, which numpy does about twice as fast as the bytes
    of a ``view(np.uint8)`` slice."""
    names = list(fields)
    dtype = np.dtype({'names': names, 'formats': [fields[k][1] for k in names],
                      'offsets': [fields[k][0] for k in names], 'itemsize': rows.shape[1]})
    return rows.view(dtype).reshape(len(rows))


def encode_string(s: str) -> bytes:
    b = s.encode()
    return U32.pack(len(b)) + b


def encode_map(d: Mapping[str, str]) -> bytes:
    body = b''.join(encode_string(k) + encode_string(v) for k, v in d.items())
    return U32.pack(len(body)) + body


def decode_string(buf, pos: int) -> tuple[str, int]:
    """(string, position after it) of the string at ``pos`` of ``buf``."""
    (n,) = struct.unpack_from('<I', buf, pos)
    pos += 4
    return bytes(buf[pos:pos + n]).decode('utf-8', 'replace'), pos + n


def decode_map(buf, pos: int) -> tuple[dict, int]:
    """(dict, position after it) of the string map at ``pos`` of ``buf``."""
    (n,) = struct.unpack_from('<I', buf, pos)
    pos += 4
    end = pos + n
    out = {}
    while pos < end:
        k, pos = decode_string(buf, pos)
        v, pos = decode_string(buf, pos)
        out[k] = v
    return out, end


def record(opcode: int, body: bytes) -> bytes:
    return RECORD_HEAD.pack(opcode, len(body)) + body


def schema_record(schema_id: int, name: str, encoding: str, data: bytes) -> bytes:
    return record(OP_SCHEMA, U16.pack(schema_id) + encode_string(name) + encode_string(encoding)
                  + U32.pack(len(data)) + data)


def channel_record(channel_id: int, schema_id: int, topic: str, encoding: str, metadata: Mapping[str, str]) -> bytes:
    return record(OP_CHANNEL, U16.pack(channel_id) + U16.pack(schema_id) + encode_string(topic)
                  + encode_string(encoding) + encode_map(metadata))


def metadata_record(name: str, metadata: Mapping[str, str]) -> bytes:
    return record(OP_METADATA, encode_string(name) + encode_map(metadata))
