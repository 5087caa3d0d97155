"""Finish, in place, an MCAP file whose writer was killed, and read what a bag's metadata.yaml says of a file.

A bearing_ros writer killed with SIGKILL leaves its file without summary and footer: the header, the metadata
records written at open, complete chunks each followed by its message indexes, and possibly one record cut short at
the end. rosbag2's ``ros2 bag reindex`` writes the metadata.yaml of such a bag from what its files hold; readers
that need the footer (rosbags) still cannot open the file. :func:`finish_file` makes it a complete MCAP file: it
walks the records as the non-seeking reader of :mod:`.mcap_reader` does, keeps every complete chunk whose CRC
holds and every complete metadata record, cuts the file after the last of them (the record the kill interrupted
cannot be read by anyone), writes message indexes again for a last chunk whose indexes were cut, and appends
what the writer's close would have written: a ``rosbag2`` metadata record with the counts of what is kept, the
data-end record (with the CRC of the data section), the summary and the footer. Nothing that was readable is
lost, and a file whose footer is valid is not touched.

:func:`file_stats` reads, for a complete file, what a bag's metadata.yaml lists about it (from its last ``rosbag2``
metadata record: start, duration, message counts, topics, custom data).
"""
from __future__ import annotations

import os
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

from . import qos as qos_mod
from .mcap_format import (MAGIC, OP_CHANNEL, OP_CHUNK, OP_DATA_END, OP_FOOTER, OP_HEADER, OP_MESSAGE,
                          OP_MESSAGE_INDEX, OP_METADATA, OP_METADATA_INDEX, OP_SCHEMA, RECORD_HEAD, ROS_DISTRO, U16,
                          U32, decode_map, decode_string, metadata_record, record)
from .mcap_reader import RecordingError, decompress
from .mcap_writer import ChunkIndex, summary_and_footer

#: the last opcode MCAP v0 defines (DataEnd); a larger one, or 0, is not a record
_LAST_OPCODE = OP_DATA_END


@dataclass
class Finished:
    """What :func:`finish_file` did to a killed file (sizes in bytes)."""

    path: Path
    size_before: int
    size: int                  # after: the kept records and what was appended
    dropped_bytes: int         # the unfinished record(s) at the end that were cut off (0: the file ended cleanly)
    chunks: int                # complete chunks kept
    messages: int              # messages kept
    indexes_rebuilt: bool      # the last chunk's message indexes were cut and written again


def file_in_use(path: str | os.PathLike) -> bool:
    """True if a writer holds the file open (its advisory lock, see ``McapWriter``): a recording in progress."""
    try:
        import fcntl
    except ImportError:
        return False
    try:
        with open(path, 'rb') as f:
            try:
                fcntl.flock(f.fileno(), fcntl.LOCK_SH | fcntl.LOCK_NB)
            except BlockingIOError:
                return True
            except OSError:
                return False
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)
    except OSError:
        return False
    return False


def _footer_ok(buf) -> int | None:
    """The summary start of a file that ends in a valid footer (0: no summary), None if it does not."""
    size = len(buf)
    if size < 8 + 9 + 29 or bytes(buf[size - 8:]) != MAGIC:
        return None
    op, n = RECORD_HEAD.unpack_from(buf, size - 8 - 29)
    if op != OP_FOOTER or n != 20:
        return None
    (summary_start,) = struct.unpack_from('<Q', buf, size - 8 - 20)
    return summary_start if summary_start < size else None


def _chunk_records(buf, body: int, n: int) -> tuple[int, int, bytes]:
    """(message start time, end time, the decompressed records) of the chunk record whose body is at ``body``;
    ValueError if it does not decompress to its size or its CRC does not hold."""
    start, end, usize, crc = struct.unpack_from('<QQQI', buf, body)
    comp, pos = decode_string(buf, body + 28)
    (clen,) = struct.unpack_from('<Q', buf, pos)
    pos += 8
    if pos + clen > body + n:
        raise ValueError('chunk data past its record')
    data = decompress(comp, memoryview(buf)[pos:pos + clen], usize)
    if len(data) != usize or (crc and zlib.crc32(data) != crc):
        raise ValueError('chunk CRC or size does not hold')
    return start, end, data


def finish_file(path: str | os.PathLike, ros_distro: str = ROS_DISTRO,
                custom_data: dict[str, str] | None = None) -> Finished | None:
    """Make the killed MCAP file at ``path`` complete, in place (module docstring); None if it is complete already.
    ``custom_data``: rosbag2 custom data of the ``rosbag2`` record written. RecordingError for a file that is not
    MCAP or is being written (its writer's lock)."""
    import fcntl
    path = Path(path)
    with open(path, 'r+b') as f:
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RecordingError(f'{path} is being written') from None
        buf = f.read()
        size = len(buf)
        if size < 8 or buf[:8] != MAGIC:
            raise RecordingError(f'{path} is not an MCAP file')
        if _footer_ok(buf) is not None:
            return None
        if size < 17 or buf[8] != OP_HEADER:
            raise RecordingError(f'{path} ends before its header (nothing to recover)')
        pos = 17 + RECORD_HEAD.unpack_from(buf, 8)[1]
        if pos > size:
            raise RecordingError(f'{path} ends before its header (nothing to recover)')
        schemas: dict[int, bytes] = {}
        channels: dict[int, tuple[bytes, str, int, str, dict]] = {}    # id -> (record, topic, schema, encoding, meta)
        schema_names: dict[int, str] = {}
        counts: dict[int, int] = {}
        chunks: list[ChunkIndex] = []
        metadata: list[tuple[int, int, str]] = []
        times: list[int] = []
        good = pos                     # the end of what is kept
        tail = b''                     # message indexes written again for the last chunk
        rebuilt = False

        def take(rec: bytes, op: int) -> None:
            if op == OP_SCHEMA:
                (sid,) = U16.unpack_from(rec, 9)
                schemas.setdefault(sid, bytes(rec))
                schema_names.setdefault(sid, decode_string(rec, 11)[0])
            elif op == OP_CHANNEL:
                cid, sid = struct.unpack_from('<HH', rec, 9)
                topic, p = decode_string(rec, 13)
                encoding, p = decode_string(rec, p)
                meta, _ = decode_map(rec, p)
                if cid not in channels:
                    channels[cid] = (bytes(rec), topic, sid, encoding, meta)

        while pos + 9 <= size:
            op, n = RECORD_HEAD.unpack_from(buf, pos)
            body, stop = pos + 9, pos + 9 + n
            if stop > size or op == 0 or op > _LAST_OPCODE or op in (OP_DATA_END, OP_FOOTER):
                break                  # cut by the kill (or a close that did not finish): not kept
            if op == OP_CHUNK:
                try:
                    start, end, data = _chunk_records(buf, body, n)
                except Exception:  # noqa: BLE001 - damaged: the chunk and what follows are not kept
                    break
                entries: dict[int, list[tuple[int, int]]] = {}
                q = 0
                while q + 9 <= len(data):
                    rop, rn = RECORD_HEAD.unpack_from(data, q)
                    if q + 9 + rn > len(data):
                        break
                    if rop == OP_MESSAGE:
                        cid, _seq, log = struct.unpack_from('<HIQ', data, q + 9)
                        entries.setdefault(cid, []).append((log, q))
                    elif rop in (OP_SCHEMA, OP_CHANNEL):
                        take(data[q:q + 9 + rn], rop)
                    q += 9 + rn
                # its message indexes: one record per channel with messages, right after the chunk
                offsets: dict[int, int] = {}
                q = stop
                while q + 9 <= size and buf[q] == OP_MESSAGE_INDEX:
                    qn = RECORD_HEAD.unpack_from(buf, q)[1]
                    if q + 9 + qn > size:
                        break
                    offsets[U16.unpack_from(buf, q + 9)[0]] = q
                    q += 9 + qn
                if not set(entries) <= set(offsets):      # cut by the kill: written again from the chunk
                    offsets, q = {}, stop
                    blobs = []
                    for cid in sorted(entries):
                        pairs = b''.join(struct.pack('<QQ', t, o) for t, o in sorted(entries[cid]))
                        rec = record(OP_MESSAGE_INDEX, U16.pack(cid) + U32.pack(len(pairs)) + pairs)
                        offsets[cid] = q
                        q += len(rec)
                        blobs.append(rec)
                    tail, rebuilt = b''.join(blobs), True
                comp, p = decode_string(buf, body + 28)
                (clen,) = struct.unpack_from('<Q', buf, p)
                chunks.append(ChunkIndex(start, end, pos, stop - pos, offsets, q - stop, comp, clen, len(data)))
                for cid, e in entries.items():
                    counts[cid] = counts.get(cid, 0) + len(e)
                if entries:
                    times += [start, end]
                good = stop if rebuilt else q
                if rebuilt:
                    break
                pos = q
                continue
            if op == OP_METADATA:
                metadata.append((pos, stop - pos, decode_string(buf, body)[0]))
            elif op in (OP_SCHEMA, OP_CHANNEL):
                take(buf[pos:stop], op)
            elif op == OP_MESSAGE:
                cid, _seq, log = struct.unpack_from('<HIQ', buf, body)
                counts[cid] = counts.get(cid, 0) + 1
                times += [log, log]
            pos = good = stop
        # what the writer's close writes, for what was kept
        start_ns, end_ns = (min(times), max(times)) if times else (0, 0)
        topics = [{'name': topic, 'type': schema_names.get(sid, ''), 'serialization_format': encoding,
                   'offered_qos_profiles': qos_mod.parse_qos_yaml(meta.get('offered_qos_profiles', '')),
                   'type_description_hash': meta.get('topic_type_hash', ''), 'message_count': counts.get(cid, 0)}
                  for cid, (_, topic, sid, encoding, meta) in sorted(channels.items())]
        total = sum(counts.values())
        text = qos_mod.bag_metadata_yaml(
            storage_identifier='mcap', duration_ns=end_ns - start_ns, starting_time_ns=start_ns, message_count=total,
            topics=topics, relative_file_paths=[path.name],
            files=[{'path': path.name, 'starting_time_ns': start_ns, 'duration_ns': end_ns - start_ns,
                    'message_count': total}], custom_data=custom_data, ros_distro=ros_distro)
        rosbag2 = metadata_record('rosbag2', {'serialized_metadata': text, 'ROS_DISTRO': ros_distro})
        metadata.append((good + len(tail), len(rosbag2), 'rosbag2'))
        data_end_at = good + len(tail) + len(rosbag2)
        crc = zlib.crc32(rosbag2, zlib.crc32(tail, zlib.crc32(memoryview(buf)[:good])))
        data_end = record(OP_DATA_END, U32.pack(crc))
        summary = summary_and_footer(data_end_at + len(data_end), [schemas[k] for k in sorted(schemas)],
                                     [channels[k][0] for k in sorted(channels)], counts, chunks, metadata,
                                     start_ns, end_ns)
        f.seek(good)
        f.truncate()
        f.write(tail + rosbag2 + data_end + summary)
        f.flush()
        os.fsync(f.fileno())
        new_size = f.tell()
    return Finished(path, size, new_size, size - good, len(chunks), total, rebuilt)


def file_stats(path: str | os.PathLike) -> dict:
    """What a bag's metadata.yaml lists about the complete file at ``path`` (the ``part_stats`` of the writer:
    path (name), starting_time_ns, duration_ns, message_count, size, topics) and ``custom_data``, from its last
    ``rosbag2`` metadata record. RecordingError if the file has no footer or no such record."""
    import yaml
    path = Path(path)
    buf = path.read_bytes()
    summary_start = _footer_ok(buf)
    if not summary_start:
        raise RecordingError(f'{path} has no summary (not a complete MCAP file)')
    at = None
    pos = summary_start
    while pos + 9 <= len(buf) - 8 - 29:
        op, n = RECORD_HEAD.unpack_from(buf, pos)
        if op == OP_METADATA_INDEX:
            offset, _length = struct.unpack_from('<QQ', buf, pos + 9)
            if decode_string(buf, pos + 25)[0] == 'rosbag2':
                at = offset
        pos += 9 + n
    if at is None:
        raise RecordingError(f'{path} has no rosbag2 metadata record')
    meta, _ = decode_map(buf, decode_string(buf, at + 9)[1])
    info = yaml.safe_load(meta['serialized_metadata'])
    topics = [{'name': t['topic_metadata']['name'], 'type': t['topic_metadata']['type'],
               'serialization_format': t['topic_metadata'].get('serialization_format', 'cdr'),
               'offered_qos_profiles': qos_mod.profiles_from_items(t['topic_metadata'].get('offered_qos_profiles')),
               'type_description_hash': t['topic_metadata'].get('type_description_hash', ''),
               'message_count': int(t['message_count'])} for t in info.get('topics_with_message_count') or []]
    return {'path': path.name, 'starting_time_ns': int(info['starting_time']['nanoseconds_since_epoch']),
            'duration_ns': int(info['duration']['nanoseconds']), 'message_count': int(info['message_count']),
            'size': len(buf), 'topics': topics, 'custom_data': dict(info.get('custom_data') or {})}
