"""A ROS-free MCAP writer that writes what rosbag2's MCAP storage plugin (Jazzy) writes, for a live recorder.

File layout (MCAP v0, https://mcap.dev/spec): header (profile ``ros2``); optional metadata records given at open
(``metadata``: {name: values}, or (name, values) pairs for several records of one name; bearing_ros puts its own
``bearing_ros`` record there: namespace, bearing, node settings, start time; one per node in a bag of several);
chunks compressed with
zstd, each followed by its message index records; at close a ``rosbag2`` metadata record (``serialized_metadata``:
the rosbag2 BagMetadata YAML, and ``ROS_DISTRO``), the data-end record and a summary section (schemas, channels,
statistics, chunk indexes, metadata indexes, summary offsets) and the footer.

Per topic: one schema per type (name ``pkg/msg/Type``, encoding ``ros2msg``, the full definition text with its
dependencies, see :mod:`.msgdefs`), one channel (message encoding ``cdr``, metadata ``offered_qos_profiles``
(rosbag2's YAML, see :mod:`.qos`) and ``topic_type_hash``). A channel record is written just before its first
message (so the QoS seen at that moment can still be set), or at close for a topic without messages.
Messages: ``log_time`` = receive time, ``publish_time`` = the header stamp where the message has one (given by the
caller), else the receive time; ``sequence`` counts the channel's messages from 1.

Durability: ``write`` only appends to an in-memory chunk. A background thread closes the chunk every
``flush_period_s`` (and when it reaches ``chunk_size``), compresses it (zstd releases the GIL), writes it with
its message indexes and flushes the file, so a process killed with SIGKILL loses at most the last
``flush_period_s``; :func:`.mcap_reader.read_recording` recovers the rest, and :func:`.mcap_recover.finish_file`
finishes such a file in place. ``close`` finalises the file. The open file carries an advisory lock (``flock``)
until it is closed, so that a recovery in another process leaves a file being written alone.

Failures never raise out of ``write``/``flush``/``close``: the first OSError (disk full, file or directory gone)
is kept in ``error`` (a one-line string), the writer stops writing and counts what it drops in ``dropped``;
``on_error`` is called once with the message (from the thread that hit it).

Without the background thread (``background=False``: offline re-simulation, synthetic recordings) a chunk is
written when it reaches ``chunk_size``; with ``compress_workers=N`` its checksum and compression run in N worker
threads (zlib and zstd release the GIL) while the caller fills the next chunk, and the chunks still reach the file
in order.
"""
from __future__ import annotations

import array
import atexit
import os
import struct
import threading
import time
import weakref
import zlib
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

import numpy as np

from . import msgdefs, qos as qos_mod
from .mcap_format import (LIBRARY, MAGIC, MESSAGE_OVERHEAD, OP_CHANNEL, OP_CHUNK, OP_CHUNK_INDEX,  # noqa: F401
                          OP_DATA_END, OP_FOOTER, OP_HEADER, OP_MESSAGE, OP_MESSAGE_INDEX, OP_METADATA,
                          OP_METADATA_INDEX, OP_SCHEMA, OP_STATISTICS, OP_SUMMARY_OFFSET, PROFILE, ROS_DISTRO,
                          channel_record, metadata_record, record, schema_record)
from .mcap_format import MESSAGE_HEAD as _MSG, RECORD_HEAD as _REC, U16 as _U16, U32 as _U32, U64 as _U64
from .mcap_format import MESSAGE_HEAD_DTYPE, byte_fields, encode_string as _string

#: the per-message fields of a Message record's head (:data:`.mcap_format.MESSAGE_HEAD_DTYPE`), for :func:`byte_fields`
_MESSAGE_FIELDS = {name: (MESSAGE_HEAD_DTYPE.fields[name][1], MESSAGE_HEAD_DTYPE.fields[name][0])
                   for name in ('sequence', 'log', 'publish')}


@dataclass
class Topic:
    """A topic of the recording (one MCAP channel)."""

    name: str
    type_name: str
    channel_id: int
    schema_id: int
    offered_qos_profiles: list = field(default_factory=list)    # profile dicts (see qos.profile); settable
    type_hash: str = ''                                        # until the channel record is written
    message_count: int = 0
    emitted: bool = False

    def channel_metadata(self) -> dict[str, str]:
        return {'offered_qos_profiles': qos_mod.qos_yaml(self.offered_qos_profiles),
                'topic_type_hash': self.type_hash}


@dataclass
class ChunkIndex:
    """A chunk index record of the summary: where a chunk and its message indexes are, and its times."""

    start: int
    end: int
    offset: int
    length: int
    index_offsets: dict
    index_length: int
    compression: str
    compressed_size: int
    uncompressed_size: int

    def record(self) -> bytes:
        offsets = b''.join(struct.pack('<HQ', k, v) for k, v in sorted(self.index_offsets.items()))
        return record(OP_CHUNK_INDEX, struct.pack('<QQQQ', self.start, self.end, self.offset, self.length)
                      + _U32.pack(len(offsets)) + offsets + _U64.pack(self.index_length)
                      + _string(self.compression) + struct.pack('<QQ', self.compressed_size, self.uncompressed_size))


#: the writers not closed yet: each is closed at interpreter exit (one atexit hook for all, so that a process that
#: writes thousands of files, a fleet worker or a long recording's parts, keeps no entry per closed writer)
_OPEN_WRITERS: 'weakref.WeakSet[McapWriter]' = weakref.WeakSet()


@atexit.register
def _close_open_writers() -> None:
    for w in list(_OPEN_WRITERS):
        w.close()


class McapWriter:
    """Thread-safe recorder file. ``write`` from any thread; one background flusher; ``close`` finalises."""

    def __init__(self, path: str | os.PathLike, *, chunk_size: int = 1 << 20, compression: str = 'zstd',
                 compression_level: int = 3, flush_period_s: float = 0.5, ros_distro: str = ROS_DISTRO,
                 exclusive: bool = True,
                 metadata: Mapping[str, Mapping[str, str]] | Iterable[tuple[str, Mapping[str, str]]] | None = None,
                 on_error: Callable[[str], None] | None = None, background: bool = True, fsync_on_close=True,
                 compress_workers: int = 0):
        if compression not in ('zstd', ''):
            raise ValueError("compression must be 'zstd' or ''")
        if compress_workers < 0 or (compress_workers and background):
            raise ValueError(f'compress_workers = {compress_workers}: must be >= 0, and 0 with background=True')
        self.path = Path(path)
        self.chunk_size = int(chunk_size)
        self.compression = compression
        self.flush_period_s = float(flush_period_s)
        self.ros_distro = ros_distro
        self.error: str | None = None
        #: the errno of the failure in ``error`` (ENOSPC: the disk is full), None without one
        self.error_errno: int | None = None
        #: rosbag2 ``custom_data`` of the 'rosbag2' record written at close (and of metadata.yaml); settable
        self.custom_data: dict[str, str] | None = None
        self.dropped = 0
        self.message_count = 0
        self.chunks_written = 0
        self.last_flush_monotonic = time.monotonic()
        self._on_error = on_error
        self._fsync_on_close = fsync_on_close
        self._lock = threading.Lock()          # chunk state, topics
        self._file_lock = threading.Lock()     # file writes
        self._closed = False
        self._topics: dict[str, Topic] = {}
        self._schemas: dict[str, tuple[int, bytes]] = {}    # type -> (id, schema record)
        self._channel_records: dict[int, bytes] = {}
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[tuple[int, int, str]] = []
        self._channel_counts: dict[int, int] = {}
        self._start_time: int | None = None
        self._end_time: int | None = None
        self._emitted_schemas: set[int] = set()
        self._queued_metadata: list[tuple[str, dict]] = []
        self._new_chunk()
        self._compressor = None
        self._compression_level = compression_level
        if compression == 'zstd':
            import zstandard
            self._compressor = zstandard.ZstdCompressor(level=compression_level)
        self._workers = int(compress_workers)
        self._pool = ThreadPoolExecutor(self._workers, thread_name_prefix='mcap-compress') if self._workers else None
        self._pending: deque = deque()                 # (chunk, future of _encode) in file order
        self._local = threading.local()                # a zstd compressor per worker thread
        self._crc = 0
        self._pos = 0
        self._file = None
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(self.path, 'xb' if exclusive else 'wb')
            _lock(self._file)
            self._raw_write(MAGIC + record(OP_HEADER, _string(PROFILE) + _string(LIBRARY)))
            for name, values in (metadata.items() if isinstance(metadata, Mapping) else metadata or ()):
                self._write_metadata(name, values)
            # rosbag2 writes its metadata record at open as well as at close, so a killed bag still carries it
            self._write_metadata('rosbag2', self.rosbag2_metadata())
            self._file.flush()
        except OSError as exc:
            self._fail(exc)
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread = None
        if background and self.error is None:
            self._thread = threading.Thread(target=self._run, name=f'mcap-flush:{self.path.name}', daemon=True)
            self._thread.start()
        _OPEN_WRITERS.add(self)

    # --- topics ------------------------------------------------------------------------------------------------
    def add_topic(self, name: str, type_name: str, offered_qos_profiles: list | None = None,
                  type_hash: str | None = None) -> Topic:
        """Register a topic (idempotent per name). The schema comes from the installed .msg files."""
        type_name = msgdefs.full_type_name(type_name)
        with self._lock:
            topic = self._topics.get(name)
            if topic is not None:
                return topic
            if type_name not in self._schemas:
                d = msgdefs.definition(type_name)
                sid = len(self._schemas) + 1
                self._schemas[type_name] = (sid, schema_record(sid, type_name, d.encoding, d.text.encode()))
            sid = self._schemas[type_name][0]
            topic = Topic(name, type_name, len(self._topics) + 1, sid, list(offered_qos_profiles or []),
                          msgdefs.type_hash(type_name) if type_hash is None else type_hash)
            self._topics[name] = topic
            return topic

    @property
    def topics(self) -> dict[str, Topic]:
        return dict(self._topics)

    def _emit_channel(self, topic: Topic) -> None:       # under self._lock
        schema_rec = self._schemas[topic.type_name][1]
        if topic.schema_id not in self._emitted_schemas:
            self._emitted_schemas.add(topic.schema_id)
            self._buf += schema_rec
        rec = channel_record(topic.channel_id, topic.schema_id, topic.name, 'cdr', topic.channel_metadata())
        self._channel_records[topic.channel_id] = rec
        self._buf += rec
        topic.emitted = True

    # --- messages ----------------------------------------------------------------------------------------------
    def write(self, topic: Topic, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> bool:
        """Append one CDR message; False (and counted in ``dropped``) after a failure or close."""
        with self._lock:
            if self.error is not None or self._closed:
                self.dropped += 1
                return False
            if not topic.emitted:
                self._emit_channel(topic)
            buf = self._buf
            offset = len(buf)
            topic.message_count += 1
            buf += _MSG.pack(OP_MESSAGE, 22 + len(data), topic.channel_id, topic.message_count, log_time_ns,
                             log_time_ns if publish_time_ns is None else publish_time_ns)
            buf += data
            index = self._index.get(topic.channel_id)
            if index is None:
                index = self._index[topic.channel_id] = array.array('Q')
            index.append(log_time_ns)
            index.append(offset)
            if log_time_ns < self._cstart:
                self._cstart = log_time_ns
            if log_time_ns > self._cend:
                self._cend = log_time_ns
            self._cmessages += 1
            self.message_count += 1
            if len(buf) >= self.chunk_size:
                if self._thread is None:
                    self._flush_locked_chunk_now()
                else:
                    self._wake.set()
            return True

    def write_batch(self, topic: Topic, log_times_ns, publish_times_ns, payloads) -> bool:
        """Append many messages of one topic at once (offline re-simulation). ``payloads``: a 2-D uint8 array of
        equal-size CDR payloads (built with numpy, no per-message Python), or a sequence of bytes."""
        log = np.asarray(log_times_ns, dtype=np.int64)
        pub = log if publish_times_ns is None else np.asarray(publish_times_ns, dtype=np.int64)
        n = len(log)
        if n == 0:
            return True
        if not isinstance(payloads, np.ndarray):
            ok = True
            for t, p, d in zip(log.tolist(), pub.tolist(), payloads):
                ok = self.write(topic, d, t, p) and ok
            return ok
        size = payloads.shape[1]
        # the Message records as rows of bytes: opcode, length, channel id, sequence, log time, publish time, data
        width = MESSAGE_OVERHEAD + size
        recs = np.empty((n, width), np.uint8)
        recs[:, :MESSAGE_OVERHEAD] = np.frombuffer(_MSG.pack(OP_MESSAGE, width - _REC.size, topic.channel_id, 0, 0, 0),
                                                   np.uint8)
        recs[:, MESSAGE_OVERHEAD:] = payloads
        head = byte_fields(recs, _MESSAGE_FIELDS)
        head['log'] = log
        head['publish'] = pub
        with self._lock:
            if self.error is not None or self._closed:
                self.dropped += n
                return False
            if not topic.emitted:
                self._emit_channel(topic)
            head['sequence'] = np.arange(topic.message_count + 1, topic.message_count + 1 + n)
            topic.message_count += n
            index = self._index.get(topic.channel_id)
            if index is None:
                index = self._index[topic.channel_id] = array.array('Q')
            start = 0
            while start < n:
                # without the flusher: pieces that fill the chunk up to chunk_size, which is then written here;
                # with it: all at once (the flusher takes the chunk when it wakes)
                room = max(self.chunk_size - len(self._buf), 0) // width
                stop = n if (room >= n - start or self._thread is not None) else start + max(room, 1)
                piece = recs[start:stop]
                base = len(self._buf)
                self._buf += memoryview(piece.reshape(-1))        # one copy (bytearray += ndarray would add)
                pairs = np.empty((stop - start, 2), dtype='<u8')
                pairs[:, 0] = log[start:stop]
                pairs[:, 1] = base + np.arange(stop - start, dtype=np.uint64) * width
                index.frombytes(pairs.tobytes())
                self._cstart = min(self._cstart, int(log[start:stop].min()))
                self._cend = max(self._cend, int(log[start:stop].max()))
                self._cmessages += stop - start
                self.message_count += stop - start
                start = stop
                if len(self._buf) >= self.chunk_size:
                    if self._thread is None:
                        self._flush_locked_chunk_now()
                        index = self._index.setdefault(topic.channel_id, array.array('Q'))
                    else:
                        self._wake.set()
        return True

    def _flush_locked_chunk_now(self) -> None:          # under self._lock, no background thread
        chunk = self._take_chunk()
        if chunk is not None:
            with self._file_lock:
                self._write_chunk(chunk, wait=False)

    # --- chunks ------------------------------------------------------------------------------------------------
    def _new_chunk(self) -> None:
        self._buf = bytearray()
        self._index: dict[int, array.array] = {}
        self._cstart = 2 ** 64 - 1
        self._cend = 0
        self._cmessages = 0

    def _take_chunk(self):                              # under self._lock
        if not self._buf:
            return None
        chunk = (self._buf, self._index, self._cstart if self._cmessages else 0, self._cend)
        self._new_chunk()
        return chunk

    def _encode(self, records) -> tuple[int, Any]:
        """(CRC-32 of the uncompressed records, the chunk's data): in a worker thread, or the caller's."""
        crc = zlib.crc32(records)
        if self._compressor is None:
            return crc, records
        if self._pool is None:
            return crc, self._compressor.compress(records)
        compressor = getattr(self._local, 'zstd', None)   # a ZstdCompressor is not to be shared between threads
        if compressor is None:
            import zstandard
            compressor = self._local.zstd = zstandard.ZstdCompressor(level=self._compression_level)
        return crc, compressor.compress(records)

    def _drain(self, wait: bool) -> None:               # under self._file_lock
        """Write the chunks the workers have finished, in order (all of them if ``wait``; the oldest while more
        than two per worker are in flight, which bounds the memory held)."""
        while self._pending and (wait or self._pending[0][1].done()
                                 or len(self._pending) > 2 * self._workers):
            chunk, future = self._pending.popleft()
            self._emit_chunk(chunk, *future.result())

    def _write_chunk(self, chunk, wait: bool = True) -> None:      # under self._file_lock
        """Write a taken chunk (with workers: hand it to them; ``wait`` for it and all before it)."""
        if self._pool is None:
            self._emit_chunk(chunk, *self._encode(chunk[0]))
            return
        self._pending.append((chunk, self._pool.submit(self._encode, chunk[0])))
        self._drain(wait)

    def _emit_chunk(self, chunk, crc: int, data) -> None:   # under self._file_lock
        if self.error is not None or self._file is None:
            return
        buf, index, start, end = chunk
        try:
            body = struct.pack('<QQQI', start, end, len(buf), crc) + _string(self.compression) \
                + _U64.pack(len(data))
            chunk_offset = self._pos
            head = _REC.pack(OP_CHUNK, len(body) + len(data)) + body
            self._raw_write(head)
            self._raw_write(data)
            chunk_length = self._pos - chunk_offset
            index_offsets = {}
            parts = []
            pos = self._pos
            for cid in sorted(index):
                pairs = np.frombuffer(index[cid], dtype='<u8').reshape(-1, 2)
                if len(pairs) > 1 and np.any(np.diff(pairs[:, 0].astype(np.int64)) < 0):
                    pairs = pairs[np.argsort(pairs[:, 0], kind='stable')]
                entries = pairs.tobytes()
                rec = record(OP_MESSAGE_INDEX, _U16.pack(cid) + _U32.pack(len(entries)) + entries)
                index_offsets[cid] = pos
                pos += len(rec)
                parts.append(rec)
                self._channel_counts[cid] = self._channel_counts.get(cid, 0) + len(pairs)
            blob = b''.join(parts)
            self._raw_write(blob)
            self._file.flush()
            self._check_file()
        except OSError as exc:
            self._fail(exc)
            return
        if start or end:
            self._start_time = start if self._start_time is None else min(self._start_time, start)
            self._end_time = end if self._end_time is None else max(self._end_time, end)
        self._chunk_indexes.append(ChunkIndex(start, end, chunk_offset, chunk_length, index_offsets, len(blob),
                                              self.compression, len(data), len(buf)))
        self.chunks_written += 1
        self.last_flush_monotonic = time.monotonic()

    def _check_file(self) -> None:
        """A recording whose file was deleted (its directory removed) is a failure, not a silent loss."""
        if os.fstat(self._file.fileno()).st_nlink == 0:
            raise FileNotFoundError(2, 'the recording file was deleted (log directory removed?)', str(self.path))

    def _raw_write(self, data: bytes) -> None:
        self._file.write(data)
        self._crc = zlib.crc32(data, self._crc)
        self._pos += len(data)

    def _write_metadata(self, name: str, values: Mapping[str, str]) -> None:   # under file lock (or in init)
        rec = metadata_record(name, {str(k): str(v) for k, v in values.items()})
        self._metadata_indexes.append((self._pos, len(rec), name))
        self._raw_write(rec)

    def add_metadata(self, name: str, values: Mapping[str, str]) -> None:
        """Write a metadata record now (after the pending chunk, so the file stays in order)."""
        with self._lock:
            chunk = self._take_chunk()
        with self._file_lock:
            self._drain(wait=True)
            if chunk is not None:
                self._write_chunk(chunk)
            if self.error is None and self._file is not None:
                try:
                    self._write_metadata(name, values)
                    self._file.flush()
                except OSError as exc:
                    self._fail(exc)

    def queue_metadata(self, name: str, values: Mapping[str, str]) -> None:
        """A metadata record written with the next flush (by the flusher thread: no file access here)."""
        with self._lock:
            self._queued_metadata.append((name, {str(k): str(v) for k, v in values.items()}))

    def flush(self) -> None:
        """Close the chunk in progress and write it to the OS (done every flush_period_s by the thread)."""
        with self._lock:
            chunk = self._take_chunk()
            queued, self._queued_metadata = self._queued_metadata, []
        with self._file_lock:
            self._drain(wait=True)
            if chunk is not None:
                self._write_chunk(chunk)
            if queued and self.error is None and self._file is not None:
                try:
                    for name, values in queued:
                        self._write_metadata(name, values)
                    self._file.flush()
                except OSError as exc:
                    self._fail(exc)

    def set_flush_period(self, seconds: float) -> None:
        """Close the chunk in progress every ``seconds`` (s) from now on; a shorter period than before wakes the
        flusher, which writes the chunk it holds at once."""
        shorter = seconds < self.flush_period_s
        self.flush_period_s = float(seconds)
        if shorter and self._thread is not None:
            self._wake.set()

    def _run(self) -> None:
        while not self._stop.is_set():
            self._wake.wait(self.flush_period_s)
            self._wake.clear()
            if self._stop.is_set():
                break
            self.flush()

    def _fail(self, exc: BaseException) -> None:
        if self.error is not None:
            return
        reason = getattr(exc, 'strerror', None) or str(exc)
        self.error_errno = getattr(exc, 'errno', None)
        self.error = f'cannot write {self.path}: {reason}'
        try:
            if self._file is not None:
                self._file.close()
        except OSError:
            pass
        self._file = None
        if self._on_error is not None:
            try:
                self._on_error(self.error)
            except Exception:  # noqa: BLE001 - a reporting callback must not break the writer
                pass

    # --- close -------------------------------------------------------------------------------------------------
    def rosbag2_metadata(self) -> dict[str, str]:
        """The 'rosbag2' metadata record that rosbag2 writes at open and at close (BagMetadata YAML, version 9),
        with what has been written so far."""
        start = self._start_time or 0
        end = self._end_time or start
        count = sum(self._channel_counts.values())
        topics = [{'name': t.name, 'type': t.type_name, 'serialization_format': 'cdr',
                   'offered_qos_profiles': t.offered_qos_profiles, 'type_description_hash': t.type_hash,
                   'message_count': self._channel_counts.get(t.channel_id, 0)} for t in self._topics.values()]
        name = self.path.name
        text = qos_mod.bag_metadata_yaml(
            storage_identifier='mcap', duration_ns=end - start, starting_time_ns=start, message_count=count,
            topics=topics, relative_file_paths=[name],
            files=[{'path': name, 'starting_time_ns': start, 'duration_ns': end - start, 'message_count': count}],
            custom_data=self.custom_data, ros_distro=self.ros_distro)
        return {'serialized_metadata': text, 'ROS_DISTRO': self.ros_distro}

    def bag_metadata_file_text(self, parts: list[dict] | None = None,
                               custom_data: Mapping[str, str] | None = None) -> str:
        """The ``metadata.yaml`` of a rosbag2 bag directory (``rosbag2_bagfile_information``): of this one file
        (the same BagMetadata as the 'rosbag2' record), or of the bag split into ``parts`` (each the
        :meth:`part_stats` of a closed part, in order), see :func:`bag_metadata_file_text`."""
        if parts is None and custom_data is None:
            text = self.rosbag2_metadata()['serialized_metadata']
            return 'rosbag2_bagfile_information:\n' + ''.join(f'  {line}\n' for line in text.splitlines())
        return bag_metadata_file_text([self.part_stats()] if parts is None else parts, self.ros_distro, custom_data)

    @property
    def file_size(self) -> int:
        """Bytes in the file so far (what the flusher has written; the chunk in memory is not counted, as rosbag2's
        MCAP storage counts the file it has written when it checks ``max_bagfile_size``)."""
        return self._pos

    def part_stats(self) -> dict:
        """What the bag's metadata.yaml says about this file (call after close): path (file name), starting_time_ns,
        duration_ns, message_count, size (bytes) and topics (name, type, offered_qos_profiles,
        type_description_hash, message_count)."""
        start = self._start_time or 0
        end = self._end_time or start
        topics = [{'name': t.name, 'type': t.type_name, 'serialization_format': 'cdr',
                   'offered_qos_profiles': list(t.offered_qos_profiles), 'type_description_hash': t.type_hash,
                   'message_count': self._channel_counts.get(t.channel_id, 0)} for t in self._topics.values()]
        return {'path': self.path.name, 'starting_time_ns': start, 'duration_ns': end - start,
                'message_count': sum(self._channel_counts.values()), 'size': self._pos, 'topics': topics}

    def close(self) -> str | None:
        """Finish the last chunk, write the rosbag2 metadata, the summary and the footer. Returns ``error``."""
        with self._lock:
            if self._closed:
                return self.error
            self._closed = True
            _OPEN_WRITERS.discard(self)
            for topic in self._topics.values():      # channels without messages still belong to the recording
                if not topic.emitted:
                    self._emit_channel(topic)
            chunk = self._take_chunk()
            queued, self._queued_metadata = self._queued_metadata, []
        self._stop.set()
        self._wake.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=10.0)
        with self._file_lock:
            self._drain(wait=True)
            if chunk is not None:
                self._write_chunk(chunk)
            if self._pool is not None:
                self._pool.shutdown(wait=True)
            if self.error is None and self._file is not None:
                try:
                    for name, values in queued:
                        self._write_metadata(name, values)
                    self._write_metadata('rosbag2', self.rosbag2_metadata())
                    self._finish()
                except OSError as exc:
                    self._fail(exc)
            if self._file is not None:
                try:
                    self._file.close()
                except OSError as exc:
                    self._fail(exc)
                self._file = None
        return self.error

    def _finish(self) -> None:
        self._raw_write(record(OP_DATA_END, _U32.pack(self._crc)))
        self._raw_write(summary_and_footer(
            self._pos, [rec for _, rec in sorted(self._schemas.values())],
            [self._channel_records[k] for k in sorted(self._channel_records)], self._channel_counts,
            self._chunk_indexes, self._metadata_indexes, self._start_time or 0, self._end_time or 0))
        self._file.flush()
        if self._fsync_on_close:
            os.fsync(self._file.fileno())

    def __enter__(self) -> 'McapWriter':
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def _lock(file) -> None:
    """Hold an advisory lock (flock, exclusive) on the open file until it is closed: a recovery of killed files in
    another process (:func:`.mcap_recover.file_in_use`) leaves a file being written alone. The kernel drops the lock
    when the process dies."""
    try:
        import fcntl
        fcntl.flock(file.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except (ImportError, OSError):      # no flock (not POSIX), or a file system without it: nothing to hold
        pass


def summary_and_footer(summary_start: int, schema_records: list[bytes], channel_records: list[bytes],
                       channel_counts: Mapping[int, int], chunk_indexes: list[ChunkIndex],
                       metadata_indexes: list[tuple[int, int, str]], start_ns: int, end_ns: int) -> bytes:
    """The bytes after the data-end record of a file: the summary section (schemas, channels, statistics, chunk
    indexes, metadata indexes, summary offsets) that starts at file offset ``summary_start``, the footer and the
    closing magic. ``metadata_indexes``: (offset, length, name) of each metadata record; times in ns."""
    groups = []
    parts = []
    pos = summary_start

    def group(opcode: int, records: list[bytes]) -> None:
        nonlocal pos
        if not records:
            return
        blob = b''.join(records)
        groups.append((opcode, pos, len(blob)))
        parts.append(blob)
        pos += len(blob)

    group(OP_SCHEMA, list(schema_records))
    group(OP_CHANNEL, list(channel_records))
    counts = b''.join(struct.pack('<HQ', k, v) for k, v in sorted(channel_counts.items()))
    stats = struct.pack('<QHIIIIQQ', sum(channel_counts.values()), len(schema_records), len(channel_records), 0,
                        len(metadata_indexes), len(chunk_indexes), start_ns, end_ns) + _U32.pack(len(counts)) + counts
    group(OP_STATISTICS, [record(OP_STATISTICS, stats)])
    group(OP_CHUNK_INDEX, [c.record() for c in chunk_indexes])
    group(OP_METADATA_INDEX, [record(OP_METADATA_INDEX, struct.pack('<QQ', off, length) + _string(name))
                              for off, length, name in metadata_indexes])
    summary_offset_start = pos
    parts.append(b''.join(record(OP_SUMMARY_OFFSET, struct.pack('<BQQ', op, start, length))
                          for op, start, length in groups))
    summary = b''.join(parts)
    footer_head = struct.pack('<BQQQ', OP_FOOTER, 20, summary_start, summary_offset_start)
    crc = zlib.crc32(footer_head, zlib.crc32(summary))
    return summary + footer_head + _U32.pack(crc) + MAGIC


def bag_metadata_text(parts: list[dict], ros_distro: str = ROS_DISTRO,
                      custom_data: Mapping[str, str] | None = None) -> str:
    """The BagMetadata YAML (version 9) of a bag split into ``parts`` (dicts as :meth:`McapWriter.part_stats`
    returns, in part order): ``relative_file_paths`` and ``files`` list every part, the topics' message counts and
    the bag's start and duration are over all of them."""
    topics: dict[str, dict] = {}
    for part in parts:
        for t in part.get('topics', ()):
            known = topics.get(t['name'])
            if known is None:
                topics[t['name']] = dict(t)
            else:
                known['message_count'] += t['message_count']
                if not known.get('offered_qos_profiles') and t.get('offered_qos_profiles'):
                    known['offered_qos_profiles'] = t['offered_qos_profiles']
    timed = [p for p in parts if p['message_count']]
    start = min((p['starting_time_ns'] for p in timed), default=0)
    end = max((p['starting_time_ns'] + p['duration_ns'] for p in timed), default=start)
    return qos_mod.bag_metadata_yaml(
        storage_identifier='mcap', duration_ns=end - start, starting_time_ns=start,
        message_count=sum(p['message_count'] for p in parts), topics=list(topics.values()),
        relative_file_paths=[p['path'] for p in parts],
        files=[{k: p[k] for k in ('path', 'starting_time_ns', 'duration_ns', 'message_count')} for p in parts],
        custom_data=custom_data, ros_distro=ros_distro)


def bag_metadata_file_text(parts: list[dict], ros_distro: str = ROS_DISTRO,
                           custom_data: Mapping[str, str] | None = None) -> str:
    """The ``metadata.yaml`` of a bag directory whose files are ``parts`` (see :func:`bag_metadata_text`)."""
    text = bag_metadata_text(parts, ros_distro, custom_data)
    return 'rosbag2_bagfile_information:\n' + ''.join(f'  {line}\n' for line in text.splitlines())
