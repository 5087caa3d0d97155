"""Read ROS 2 recordings without rclpy: a single ``.mcap`` file or a rosbag2 bag directory (metadata.yaml with
``.mcap`` files), whoever wrote it; complete files through their summary and message indexes (numpy, no Python
loop per message), files without indexes or statistics by scanning their chunks, truncated files (a recorder
killed mid-run) by scanning up to the last complete record. rosbag2 bags in sqlite3 storage (a bag directory of
``.db3`` files, or one ``.db3``) are read through ``rosbags`` (:mod:`.sqlite_bag`) into the same :class:`Recording`.

``open_recording(path)`` raises :class:`RecordingError` with a one-line reason for what cannot be read: an empty
file, a file that is not MCAP, a directory that is not a bag. ``Recording.messages(topic)`` returns the messages of
one topic sorted by log time as :class:`Messages` (log and publish times as int64 arrays and the CDR payloads,
with vectorised decoders for the fixed layouts bearing_ros needs). ``Recording.bearings()`` lists the bearings a
recording holds (:class:`RecordedBearing`: a namespace with a contact force or a rotor position, and a rotor speed)
and ``Recording.bearing_metadata(ns)`` the ``bearing_ros`` metadata record of one of them.
"""
from __future__ import annotations

import os
import struct
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from . import topics as T
from .errors import RecordingError
from .sqlite_bag import is_sqlite_bag, read_sqlite_bag
from .mcap_format import (MAGIC, MESSAGE_HEAD_DTYPE, OP_CHANNEL, OP_CHUNK, OP_CHUNK_INDEX, OP_DATA_END, OP_FOOTER,
                          OP_HEADER, OP_MESSAGE, OP_MESSAGE_INDEX, OP_METADATA, OP_SCHEMA, OP_STATISTICS, RECORD_HEAD,
                          decode_map, decode_string)

#: threads that decompress the chunks of a complete file ahead of the indexing (0: none)
DECOMPRESS_WORKERS = max(1, min(2, os.cpu_count() or 1))


def _rows(u8: np.ndarray, starts: np.ndarray, size: int) -> np.ndarray:
    """(N, size) uint8 copy of ``u8[s:s + size]`` for every start s (callers check the bounds): a fancy index
    over a sliding-window view, which copies whole rows (3-10x faster than an (N, size) index array)."""
    if size == 0:
        return np.zeros((len(starts), 0), np.uint8)
    return sliding_window_view(u8, size)[starts]


__all__ = ['Messages', 'RecordedBearing', 'Recording', 'RecordingError', 'TopicInfo', 'bag_files', 'decompress',
           'open_recording']


@dataclass
class Channel:
    id: int
    topic: str
    schema_name: str
    schema_encoding: str
    schema_text: str
    message_encoding: str
    metadata: dict


@dataclass
class TopicInfo:
    name: str
    type_name: str
    message_count: int
    offered_qos_profiles: str
    type_hash: str
    schema_text: str
    message_encoding: str


class Messages:
    """Messages of one topic in log-time order: ``log_ns``, ``publish_ns`` (int64 arrays), ``payload(i)`` /
    ``payloads()`` (the CDR data as bytes), and vectorised decoders ``float64()``, ``bool_()``,
    ``wrench_force()`` that read every message at once (numpy gathers, no Python loop per message)."""

    def __init__(self, segments):
        # segments: (buffer, payload starts, payload ends, log, publish) with numpy int64 arrays
        self._segments = [s for s in segments if len(s[1])]
        if self._segments:
            log = np.concatenate([s[3] for s in self._segments])
            pub = np.concatenate([s[4] for s in self._segments])
        else:
            log = pub = np.zeros(0, np.int64)
        self._order = np.argsort(log, kind='stable')
        self.log_ns = log[self._order]
        self.publish_ns = pub[self._order]

    def __len__(self) -> int:
        return len(self.log_ns)

    def _gather(self, fn, dtype) -> np.ndarray:
        if not self._segments:
            return np.zeros(0, dtype)
        return np.concatenate([fn(np.frombuffer(buf, np.uint8), a, b) for buf, a, b, _, _ in self._segments]
                              )[self._order]

    @staticmethod
    def _field(u8, at, size: int, dtype: str) -> np.ndarray:
        """The values of numpy type ``dtype`` (``size`` bytes) at the byte offsets ``at`` of ``u8``; equally spaced
        offsets (the payloads of one size that :meth:`_FileReader._add` copies out) are read as one strided view."""
        n = len(at)
        if n > 1:
            step = int(at[1] - at[0])
            if step >= size and int(at[-1] - at[0]) == step * (n - 1) and np.all(np.diff(at) == step):
                return np.ndarray((n,), dtype, u8, int(at[0]), (step,)).copy()
        return _rows(u8, at, size).view(dtype).ravel()

    def _check(self, min_size: int) -> None:
        from .cdr import CdrError
        for buf, a, b, _, _ in self._segments:
            if np.any(b - a < min_size):
                raise CdrError(f'payload shorter than {min_size} bytes')
            u8 = np.frombuffer(buf, np.uint8)
            if np.any(u8[a] != 0) or np.any(u8[a + 1] > 1):
                raise CdrError('not a CDR payload (encapsulation header)')

    def _little(self) -> bool:
        return all(np.all(np.frombuffer(buf, np.uint8)[a + 1] == 1) for buf, a, _, _, _ in self._segments)

    def payload_block(self) -> np.ndarray | None:
        """(N, size) uint8 of the payloads in log-time order when they all have one size, else None."""
        sizes = {int(x) for _, a, b, _, _ in self._segments for x in np.unique(b - a)}
        if len(sizes) != 1:
            return None if sizes else np.zeros((0, 0), np.uint8)
        size = sizes.pop()
        blocks = [_rows(np.frombuffer(buf, np.uint8), a, size) for buf, a, _, _, _ in self._segments]
        return np.concatenate(blocks)[self._order]

    def payloads(self) -> list[bytes]:
        out: list[bytes] = []
        for buf, a, b, _, _ in self._segments:
            mv = memoryview(buf)
            out.extend(bytes(mv[i:j]) for i, j in zip(a.tolist(), b.tolist()))
        return [out[i] for i in self._order.tolist()]

    def float64(self) -> np.ndarray:
        self._check(12)
        values = self._gather(lambda u8, a, b: self._field(u8, a + 4, 8, '<f8'), float)
        if not self._little():
            big = self._gather(lambda u8, a, b: self._field(u8, a + 4, 8, '>f8'), float)
            le = self._gather(lambda u8, a, b: u8[a + 1] == 1, bool)
            values = np.where(le, values, big)
        return values

    def bool_(self) -> np.ndarray:
        self._check(5)
        return self._gather(lambda u8, a, b: u8[a + 4] != 0, bool)

    def stamped_xy(self, type_name: str = T.WRENCH_STAMPED) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(header stamp ns, x, y) of stamped messages whose first field after the header is a vector of doubles:
        ``wrench.force`` of geometry_msgs/WrenchStamped, ``point`` of geometry_msgs/PointStamped."""
        from .cdr import CdrError, read_stamped_xy
        self._check(16)
        if not self._little():
            rows = [read_stamped_xy(p) for p in self.payloads()]
            if not rows:
                return np.zeros(0, np.int64), np.zeros(0), np.zeros(0)
            st, fx, fy = zip(*rows)
            return np.array(st, np.int64), np.array(fx, float), np.array(fy, float)

        def vector_at(u8, a, b):
            n = self._field(u8, a + 12, 4, '<u4').astype(np.int64)
            pos = 12 + n
            pos += (-pos) % 8
            if np.any(a + 4 + pos + 16 > b):
                raise CdrError(f'not a {type_name} (too short)')
            return a + 4 + pos

        sec = self._gather(lambda u8, a, b: self._field(u8, a + 4, 4, '<i4').astype(np.int64), np.int64)
        nsec = self._gather(lambda u8, a, b: self._field(u8, a + 8, 4, '<u4').astype(np.int64), np.int64)
        fx = self._gather(lambda u8, a, b: self._field(u8, vector_at(u8, a, b), 8, '<f8'), float)
        fy = self._gather(lambda u8, a, b: self._field(u8, vector_at(u8, a, b) + 8, 8, '<f8'), float)
        return sec * 1_000_000_000 + nsec, fx, fy

    def wrench_force(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(header stamp ns, force.x, force.y) of geometry_msgs/WrenchStamped payloads."""
        return self.stamped_xy(T.WRENCH_STAMPED)

    def point_xy(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(header stamp ns, point.x, point.y) of geometry_msgs/PointStamped payloads (m)."""
        return self.stamped_xy(T.POINT_STAMPED)


@dataclass(frozen=True)
class RecordedBearing:
    """A bearing of a recording: its namespace ('/' for the root) and its input topics (resolved names). A namespace
    is a bearing when it has ``rotor/speed`` (std_msgs/Float64) and ``rotor/contact_force``
    (geometry_msgs/WrenchStamped) or ``rotor/position`` (geometry_msgs/PointStamped, m), of those types."""

    namespace: str
    speed_topic: str
    force_topic: str | None = None
    position_topic: str | None = None

    @property
    def input_topics(self) -> list[str]:
        """Its recorded input topics: force, position, speed (those it has)."""
        return [t for t in (self.force_topic, self.position_topic, self.speed_topic) if t]

    def topic(self, relative: str) -> str:
        """A topic of this bearing's node (``bearing/race_speed``, ...) resolved in its namespace."""
        return T.resolve(self.namespace, relative)


@dataclass
class _File:
    path: Path
    size: int
    complete: bool = False            # has a valid footer and summary
    messages: int = 0


@dataclass
class Recording:
    """What was read from a recording (see module docstring)."""

    path: Path
    files: list[_File] = field(default_factory=list)
    topics: dict[str, TopicInfo] = field(default_factory=dict)
    metadata: dict[str, dict] = field(default_factory=dict)     # name -> last record of that name
    #: every metadata record, in file order (a bag of several nodes holds a ``bearing_ros`` record per node)
    metadata_records: list[tuple[str, dict]] = field(default_factory=list)
    _data: dict[str, list] = field(default_factory=dict)        # topic -> [(buffer, starts, ends, log, pub)]
    total_messages: int = 0           # every complete message in the file(s), of all topics (read or not)
    storage: str = 'mcap'             # 'mcap', or 'sqlite3' (read through rosbags)

    @property
    def truncated(self) -> bool:
        return any(not f.complete for f in self.files)

    @property
    def message_count(self) -> int:
        return sum(len(seg[1]) for segs in self._data.values() for seg in segs)

    def messages(self, topic: str) -> Messages:
        return Messages(self._data.get(topic, []))

    def find_topic(self, suffix: str, type_name: str | None = None) -> str | None:
        """The topic named ``suffix`` or ending in ``/suffix`` (and of ``type_name``, when given)."""
        suffix = suffix.strip('/')
        matches = [n for n, t in self.topics.items()
                   if (n.strip('/') == suffix or n.endswith('/' + suffix))
                   and (type_name is None or t.type_name == type_name)]
        matches.sort(key=len)
        return matches[0] if matches else None

    def _typed(self, name: str, type_name: str) -> str | None:
        info = self.topics.get(name)
        return name if info is not None and info.type_name == type_name else None

    def bearings(self) -> list[RecordedBearing]:
        """The bearings of the recording (:class:`RecordedBearing`), by namespace. Topics of other names or types
        (another node's, a simulator's truth under its own namespace) are not bearings."""
        out = []
        for name, info in self.topics.items():
            speed = name.strip('/') == T.ROTOR_SPEED or name.endswith('/' + T.ROTOR_SPEED)
            if info.type_name != T.FLOAT64 or not speed:
                continue
            ns = T.namespace_of(name, T.ROTOR_SPEED)
            force = self._typed(T.resolve(ns, T.CONTACT_FORCE), T.WRENCH_STAMPED)
            position = self._typed(T.resolve(ns, T.ROTOR_POSITION), T.POINT_STAMPED)
            if force or position:
                out.append(RecordedBearing(ns, name, force, position))
        return sorted(out, key=lambda b: b.namespace)

    def bearing(self, namespace: str | None = None) -> RecordedBearing:
        """The bearing in ``namespace`` ('/drive_end', 'drive_end' or '/'), or the only one when None.
        RecordingError naming the bearings there are when there is none, several (and no choice) or no such one."""
        found = self.bearings()
        names = ', '.join(b.namespace for b in found)
        if namespace is None:
            if len(found) == 1:
                return found[0]
            if found:
                raise RecordingError(f'{self.path} holds {len(found)} bearings ({names}): choose one with '
                                     f'--namespace NS, or --namespace all')
            if self.truncated and self.total_messages == 0:
                raise RecordingError(f'{self.path} is truncated before its first complete chunk (no message '
                                     f'recovered)')
            have = ', '.join(sorted(self.topics)) or 'no topics'
            raise RecordingError(f'{self.path} has none of the input topics {T.CONTACT_FORCE} ({T.WRENCH_STAMPED}) '
                                 f'or {T.ROTOR_POSITION} ({T.POINT_STAMPED}) with {T.ROTOR_SPEED} ({T.FLOAT64}) '
                                 f'in one namespace; it has {have}')
        wanted = '/' + namespace.strip('/')
        for b in found:
            if b.namespace == wanted:
                return b
        raise RecordingError(f'{self.path} has no bearing in namespace {wanted}; it has {names or "none"}')

    def bearing_metadata(self, namespace: str, name: str = 'bearing_ros') -> dict:
        """The last metadata record ``name`` of the bearing in ``namespace``: the one whose ``namespace`` key is
        that namespace; for the only bearing of a recording, the last record without a ``namespace`` key, else
        the last record of that name whatever its namespace (a recording made under a remap); {} if none."""
        records = [meta for n, meta in self.metadata_records if n == name]
        ns = '/' + namespace.strip('/')
        mine = [m for m in records if '/' + str(m.get('namespace', '')).strip('/') == ns and 'namespace' in m]
        if mine:
            return mine[-1]
        if len(self.bearings()) <= 1:
            plain = [m for m in records if 'namespace' not in m]
            if plain:
                return plain[-1]
            if records:
                return records[-1]
        return {}

    def time_range_ns(self, topics: Iterable[str] | None = None) -> tuple[int, int] | None:
        """(first, last) log time over ``topics`` (default all read), None without messages."""
        logs = [seg[3] for name, segs in self._data.items() if topics is None or name in topics
                for seg in segs if len(seg[3])]
        if not logs:
            return None
        return int(min(x.min() for x in logs)), int(max(x.max() for x in logs))


def decompress(compression: str, data, size: int) -> bytes:
    """The records of a chunk: its ``data`` decompressed (``compression`` '', 'zstd' or 'lz4'; ``size`` bytes)."""
    if compression == '':
        return bytes(data)
    if compression == 'zstd':
        import zstandard
        return zstandard.ZstdDecompressor().decompress(bytes(data), max_output_size=size)
    if compression == 'lz4':
        import lz4.frame
        return lz4.frame.decompress(bytes(data))
    raise RecordingError(f'unsupported chunk compression {compression!r}')


class _FileReader:
    """One MCAP file: schemas, channels, metadata and the messages of the wanted topics."""

    def __init__(self, rec: Recording, path: Path, wanted: set[str] | None):
        self.rec = rec
        self.path = path
        self.wanted = wanted
        self.schemas: dict[int, tuple[str, str, str]] = {}
        self.channels: dict[int, Channel] = {}
        self.counts: dict[int, int] = {}
        self.seen = 0                  # message records scanned (truncated files, chunks without indexes)
        self.indexed = 0               # messages counted through the message indexes (of every channel)
        self.seen_unindexed = False    # a chunk without message indexes was scanned
        self.stats_count: int | None = None

    # --- records -------------------------------------------------------------------------------------------------
    def _schema(self, buf, pos: int) -> None:
        (sid,) = struct.unpack_from('<H', buf, pos)
        name, pos = decode_string(buf, pos + 2)
        enc, pos = decode_string(buf, pos)
        (n,) = struct.unpack_from('<I', buf, pos)
        self.schemas[sid] = (name, enc, bytes(buf[pos + 4:pos + 4 + n]).decode('utf-8', 'replace'))

    def _channel(self, buf, pos: int) -> None:
        cid, sid = struct.unpack_from('<HH', buf, pos)
        topic, pos = decode_string(buf, pos + 4)
        enc, pos = decode_string(buf, pos)
        meta, pos = decode_map(buf, pos)
        name, senc, text = self.schemas.get(sid, ('', '', ''))
        if cid not in self.channels:
            self.channels[cid] = Channel(cid, topic, name, senc, text, enc, meta)

    def _metadata(self, buf, pos: int) -> None:
        name, pos = decode_string(buf, pos)
        meta, _ = decode_map(buf, pos)
        self.rec.metadata[name] = meta
        self.rec.metadata_records.append((name, meta))

    def _want(self, cid: int) -> bool:
        ch = self.channels.get(cid)
        return ch is not None and (self.wanted is None or ch.topic in self.wanted)

    def _add(self, cid: int, buf, starts, ends, log, pub) -> None:
        topic = self.channels[cid].topic
        starts, ends = np.asarray(starts, np.int64), np.asarray(ends, np.int64)
        if len(starts) and np.all(ends - starts == ends[0] - starts[0]):
            # equal sizes (the usual case): copy the payloads out, so the decompressed chunk can be freed
            size = int(ends[0] - starts[0])
            block = _rows(np.frombuffer(buf, np.uint8), starts, size)
            buf = block.tobytes()
            starts = np.arange(len(block), dtype=np.int64) * size
            ends = starts + size
        seg = (buf, starts, ends, np.asarray(log, np.int64), np.asarray(pub, np.int64))
        self.rec._data.setdefault(topic, []).append(seg)
        self.counts[cid] = self.counts.get(cid, 0) + len(seg[1])

    # --- chunk contents --------------------------------------------------------------------------------------------
    def _scan_records(self, buf, pos: int, end: int, in_chunk: bool) -> None:
        """Linear scan of records (a decompressed chunk, or the data section of an unchunked file)."""
        per: dict[int, tuple[list, list, list, list]] = {}
        while pos + 9 <= end:
            op, n = RECORD_HEAD.unpack_from(buf, pos)
            body = pos + 9
            if body + n > end:
                break
            if op == OP_MESSAGE:
                self.seen += 1
                cid, _seq, log, pub = struct.unpack_from('<HIQQ', buf, body)
                if self._want(cid):
                    t = per.setdefault(cid, ([], [], [], []))
                    t[0].append(body + 22)
                    t[1].append(body + n)
                    t[2].append(log)
                    t[3].append(pub)
            elif op == OP_SCHEMA:
                self._schema(buf, body)
            elif op == OP_CHANNEL:
                self._channel(buf, body)
            elif op == OP_METADATA and not in_chunk:
                self._metadata(buf, body)
            pos = body + n
        for cid, (starts, ends, log, pub) in per.items():
            self._add(cid, buf, starts, ends, log, pub)

    def _indexed(self, data: bytes, offsets: dict[int, np.ndarray]) -> bool:
        """Messages of the wanted channels of a decompressed chunk through its message indexes; False if an
        index does not point at messages of its channel (then the caller scans)."""
        u8 = np.frombuffer(data, np.uint8)
        # schema and channel records come first in a chunk; parse those that are there
        pos = 0
        while pos + 9 <= len(data):
            op, n = RECORD_HEAD.unpack_from(data, pos)
            if op == OP_SCHEMA:
                self._schema(data, pos + 9)
            elif op == OP_CHANNEL:
                self._channel(data, pos + 9)
            elif op == OP_MESSAGE:
                break
            pos += 9 + n
        for cid, offs in offsets.items():
            if not self._want(cid) or len(offs) == 0:
                continue
            offs = offs.astype(np.int64)
            if offs.min() < 0 or offs.max() + MESSAGE_HEAD_DTYPE.itemsize > len(data):
                return False
            head = _rows(u8, offs, MESSAGE_HEAD_DTYPE.itemsize).view(MESSAGE_HEAD_DTYPE).ravel()
            if np.any(head['op'] != OP_MESSAGE) or np.any(head['channel'] != cid):
                return False
            length = head['length'].astype(np.int64)
            if np.any(offs + 9 + length > len(data)) or np.any(length < 22):
                return False
            log = head['log'].astype(np.int64)
            pub = head['publish'].astype(np.int64)
            self._add(cid, data, offs + 31, offs + 9 + length, log, pub)
        return True

    def _chunk_data(self, buf, body: int, n: int) -> bytes:
        """The decompressed records of the chunk record whose body starts at ``body``."""
        _start, _end, usize, _crc = struct.unpack_from('<QQQI', buf, body)
        comp, pos = decode_string(buf, body + 28)
        (clen,) = struct.unpack_from('<Q', buf, pos)
        pos += 8
        if pos + clen > body + n:
            raise RecordingError(f'{self.path}: corrupt chunk record')
        return decompress(comp, memoryview(buf)[pos:pos + clen], usize)

    def _chunk_records(self, data: bytes, index_offsets: dict[int, np.ndarray] | None) -> None:
        if index_offsets is not None:
            if self._indexed(data, index_offsets):
                return
            self.indexed -= sum(len(o) for o in index_offsets.values())     # counted again by the scan
        self._scan_records(data, 0, len(data), in_chunk=True)

    def _chunk(self, buf, body: int, n: int, index_offsets: dict[int, np.ndarray] | None) -> None:
        self._chunk_records(self._chunk_data(buf, body, n), index_offsets)

    # --- whole file ----------------------------------------------------------------------------------------------
    def read(self, f: _File, buf) -> None:
        size = len(buf)
        if size == 0:
            raise RecordingError(f'{self.path} is empty')
        if size < 8 or bytes(buf[:8]) != MAGIC:
            raise RecordingError(f'{self.path} is not an MCAP file')
        if size < 9 + 8 or buf[8] != OP_HEADER:
            f.complete = False
            return
        summary = self._summary(buf)
        if summary is not None:
            f.complete = True
            self._read_indexed(buf, summary)
        else:
            # a valid footer without a summary section (a writer that writes none) is a complete file too
            f.complete = self._footer_without_summary(buf)
            self._read_linear(buf)
        f.messages = sum(self.counts.values())

    @staticmethod
    def _footer_without_summary(buf) -> bool:
        """The file ends in a valid footer whose summary start is 0 (no summary section)."""
        size = len(buf)
        if size < 8 + 9 + 37 or bytes(buf[size - 8:]) != MAGIC:
            return False
        op, n = RECORD_HEAD.unpack_from(buf, size - 8 - 29)
        return op == OP_FOOTER and n == 20 and struct.unpack_from('<Q', buf, size - 8 - 20)[0] == 0

    def _summary(self, buf):
        """(summary start, chunk indexes) from a valid footer, else None (a truncated or unindexed file)."""
        size = len(buf)
        if size < 8 + 9 + 37 or bytes(buf[size - 8:]) != MAGIC:
            return None
        fpos = size - 8 - 29
        op, n = RECORD_HEAD.unpack_from(buf, fpos)
        if op != OP_FOOTER or n != 20:
            return None
        summary_start, _offset_start, _crc = struct.unpack_from('<QQI', buf, fpos + 9)
        if summary_start == 0 or summary_start >= fpos:
            return None
        chunks = []
        pos = summary_start
        while pos + 9 <= fpos:
            op, n = RECORD_HEAD.unpack_from(buf, pos)
            body = pos + 9
            if op == OP_SCHEMA:
                self._schema(buf, body)
            elif op == OP_CHANNEL:
                self._channel(buf, body)
            elif op == OP_STATISTICS:
                (self.stats_count,) = struct.unpack_from('<Q', buf, body)
            elif op == OP_CHUNK_INDEX:
                start, end, off, length = struct.unpack_from('<QQQQ', buf, body)
                (m,) = struct.unpack_from('<I', buf, body + 32)
                idx = dict(struct.iter_unpack('<HQ', bytes(buf[body + 36:body + 36 + m])))
                chunks.append((off, length, idx))
            pos = body + n
        return summary_start, chunks

    @staticmethod
    def _index_offsets(buf, idx: dict | None) -> dict[int, np.ndarray] | None:
        """{channel: message offsets in the decompressed chunk} from a chunk's message index records (``idx``:
        channel -> file offset of its record, from the chunk index); None when the chunk has no usable indexes
        (a writer that writes none, or an index that is not a message index record): then the chunk is scanned."""
        if not idx:
            return None
        offsets = {}
        for cid, ioff in idx.items():
            if ioff + 15 > len(buf):
                return None
            iop, _ = RECORD_HEAD.unpack_from(buf, ioff)
            if iop != OP_MESSAGE_INDEX:
                return None
            (m,) = struct.unpack_from('<I', buf, ioff + 9 + 2)
            if ioff + 15 + m > len(buf):
                return None
            pairs = np.frombuffer(buf, dtype='<u8', count=m // 8, offset=ioff + 15).reshape(-1, 2)
            offsets[cid] = pairs[:, 1]
        return offsets

    def _read_indexed(self, buf, summary) -> None:
        summary_start, chunks = summary
        # metadata records and unchunked messages live between the chunks: walk the data section record by
        # record but jump over chunk bodies (cheap: one header read per chunk). The chunks are decompressed by
        # DECOMPRESS_WORKERS threads (zstd releases the GIL) while this one indexes them, in file order.
        pos = 8
        chunk_at = {off: (length, idx) for off, length, idx in chunks}
        pool = ThreadPoolExecutor(DECOMPRESS_WORKERS, thread_name_prefix='mcap-read') \
            if DECOMPRESS_WORKERS and len(chunks) > 1 else None
        ahead: deque = deque()            # (future of the records, index offsets) of the chunks met so far

        def index_ahead(keep: int) -> None:
            while len(ahead) > keep:
                future, offs = ahead.popleft()
                self._chunk_records(future.result(), offs)

        try:
            while pos + 9 <= summary_start:
                op, n = RECORD_HEAD.unpack_from(buf, pos)
                body = pos + 9
                if body + n > len(buf):
                    break
                if op == OP_CHUNK:
                    offsets = self._index_offsets(buf, chunk_at.get(pos, (None, None))[1])
                    if offsets is not None:
                        self.indexed += sum(len(o) for o in offsets.values())
                        if not any(self._want(cid) for cid in offsets):
                            pos = body + n             # none of the wanted topics in it: not decompressed
                            continue
                    else:
                        self.seen_unindexed = True
                    if pool is None:
                        self._chunk(buf, body, n, offsets)
                    else:
                        ahead.append((pool.submit(self._chunk_data, buf, body, n), offsets))
                        index_ahead(2 * DECOMPRESS_WORKERS)
                elif op == OP_MESSAGE or op in (OP_SCHEMA, OP_CHANNEL, OP_METADATA):
                    index_ahead(0)                     # keep the file's order of records
                    self._scan_records(buf, pos, body + n, in_chunk=False)
                elif op == OP_DATA_END:
                    break
                pos = body + n
            index_ahead(0)
        finally:
            if pool is not None:
                for future, _ in ahead:
                    future.cancel()
                pool.shutdown(wait=True)

    def _read_linear(self, buf) -> None:
        pos = 8
        size = len(buf)
        while pos + 9 <= size:
            op, n = RECORD_HEAD.unpack_from(buf, pos)
            body = pos + 9
            if body + n > size or op == 0 or op > 0x0F:
                break                                  # the record the recorder did not finish
            if op == OP_CHUNK:
                try:
                    self._chunk(buf, body, n, None)
                except Exception:  # noqa: BLE001 - a damaged last chunk: keep what came before it
                    break
            elif op in (OP_MESSAGE, OP_SCHEMA, OP_CHANNEL, OP_METADATA):
                self._scan_records(buf, pos, body + n, in_chunk=False)
            elif op in (OP_DATA_END, OP_FOOTER):
                break
            pos = body + n


def _part_key(path: Path) -> tuple:
    """Sort key of a bag's files: by the part number after the last '_' (``_10`` after ``_9``), then by name."""
    stem = path.stem
    head, _, tail = stem.rpartition('_')
    return (head, int(tail), stem) if head and tail.isdigit() else (stem, -1, stem)


def bag_files(path: Path) -> list[Path]:
    """The MCAP files of a rosbag2 bag directory, in part order: those metadata.yaml lists, else its *.mcap by part
    number (``_10`` after ``_9``). RecordingError for a directory that is not an MCAP bag."""
    meta = path / 'metadata.yaml'
    if meta.is_file():
        import yaml
        try:
            doc = yaml.load(meta.read_text(), Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader)) or {}
            info = doc['rosbag2_bagfile_information']
        except Exception as exc:  # noqa: BLE001
            raise RecordingError(f'{meta} is not rosbag2 metadata ({exc.__class__.__name__})') from None
        storage = info.get('storage_identifier', '')
        if storage != 'mcap':
            raise RecordingError(f'{path} is a rosbag2 bag with storage {storage!r}; bearing_ros reads mcap and '
                                 f'sqlite3 bags')
        files = [path / Path(p).name for p in info.get('relative_file_paths', [])]
        missing = [p for p in files if not p.is_file()]
        if missing:
            raise RecordingError(f'{path}: bag file {missing[0].name} listed in metadata.yaml is missing')
        if files:
            return files
    files = sorted(path.glob('*.mcap'), key=_part_key)
    if not files:
        raise RecordingError(f'{path} is a directory without metadata.yaml or .mcap files (not a rosbag2 bag)')
    return files


def open_recording(path: str | os.PathLike, topics: Iterable[str] | None = None,
                   topic_suffixes: Iterable[str] | None = None) -> Recording:
    """Read a recording: every topic, or only ``topics`` (names) / topics ending in ``topic_suffixes``."""
    path = Path(path)
    if not path.exists():
        raise RecordingError(f'{path} does not exist')
    wanted: set[str] | None = set(topics) if topics is not None else None
    suffixes = [s.strip('/') for s in topic_suffixes] if topic_suffixes is not None else None
    if is_sqlite_bag(path):
        return _sqlite_recording(path, _SuffixSet(suffixes, wanted) if suffixes is not None else wanted)
    files = bag_files(path) if path.is_dir() else [path]
    rec = Recording(path)
    for fpath in files:
        f = _File(fpath, fpath.stat().st_size)
        rec.files.append(f)
        reader = _FileReader(rec, fpath, wanted)
        if suffixes is not None:
            reader.wanted = _SuffixSet(suffixes, wanted)
        with open(fpath, 'rb') as fh:
            if f.size == 0:
                raise RecordingError(f'{fpath} is empty')
            buf = fh.read()
        reader.read(f, buf)
        if f.complete and reader.stats_count is not None:
            rec.total_messages += reader.stats_count
        else:                       # truncated, or written without statistics: what the indexes and scans counted
            rec.total_messages += reader.seen + reader.indexed
        for ch in reader.channels.values():
            info = rec.topics.get(ch.topic)
            count = reader.counts.get(ch.id, 0)
            if info is None:
                rec.topics[ch.topic] = TopicInfo(ch.topic, ch.schema_name, count,
                                                 ch.metadata.get('offered_qos_profiles', ''),
                                                 ch.metadata.get('topic_type_hash', ''), ch.schema_text,
                                                 ch.message_encoding)
            else:
                info.message_count += count
    return rec


def _sqlite_recording(path: Path, wanted) -> Recording:
    """A :class:`Recording` of a sqlite3 bag (:func:`.sqlite_bag.read_sqlite_bag`): the payloads of each topic read
    as one segment, the log time as the publish time (sqlite3 storage has none)."""
    bag = read_sqlite_bag(path, None if wanted is None else (lambda name: name in wanted))
    rec = Recording(path, storage='sqlite3', total_messages=bag.message_count)
    rec.files = [_File(f, f.stat().st_size, complete=True) for f in bag.files]
    for name, t in bag.topics.items():
        rec.topics[name] = TopicInfo(name, t.type_name, len(t.payloads), t.offered_qos_profiles, t.type_hash, '',
                                     'cdr')
        if t.payloads:
            sizes = np.fromiter((len(p) for p in t.payloads), np.int64, len(t.payloads))
            ends = np.cumsum(sizes)
            rec._data[name] = [(b''.join(t.payloads), ends - sizes, ends, t.log_ns, t.log_ns.copy())]
    return rec


class _SuffixSet:
    """``topic in wanted`` for names ending in one of the suffixes (or listed explicitly)."""

    def __init__(self, suffixes, names):
        self.suffixes = suffixes
        self.names = names or set()

    def __contains__(self, topic: str) -> bool:
        t = topic.strip('/')
        return topic in self.names or any(t == s or t.endswith('/' + s) for s in self.suffixes)
