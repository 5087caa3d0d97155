"""rosbag2 bags in sqlite3 storage (``.db3``, rosbag2's default before Iron), read through ``rosbags``.

:func:`read_sqlite_bag` reads a bag directory whose ``metadata.yaml`` names the storage ``sqlite3`` (or one ``.db3``
file) with ``rosbags.rosbag2.Reader`` and returns what :func:`.mcap_reader.open_recording` builds its recording
from: the topics (type, offered QoS as rosbag2's YAML, type hash, message count) and, of the wanted topics, the CDR
payloads and their log times (rosbag2's ``timestamp``, the receive time; sqlite3 storage keeps no publish time).
A sqlite3 bag has no MCAP metadata records, so no ``bearing_ros`` record. rosbags' errors become
:class:`~.errors.RecordingError` with a one-line reason.
"""
from __future__ import annotations

import sqlite3
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from . import qos as qos_mod
from .errors import RecordingError


@dataclass
class SqliteTopic:
    """A topic of a sqlite3 bag: its type, QoS, hash and count, and the messages read (log ns, payloads)."""

    name: str
    type_name: str
    offered_qos_profiles: str
    type_hash: str
    message_count: int
    log_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    payloads: list = field(default_factory=list)


@dataclass
class SqliteBag:
    """What :func:`read_sqlite_bag` read: the bag's files, topics (by name) and its total message count."""

    files: list[Path]
    topics: dict[str, SqliteTopic]
    message_count: int


def is_sqlite_bag(path: Path) -> bool:
    """A ``.db3`` file, or a bag directory whose metadata.yaml names the storage ``sqlite3``."""
    if path.is_file():
        return path.suffix == '.db3'
    meta = path / 'metadata.yaml'
    if not meta.is_file():
        return False
    import yaml
    try:
        info = yaml.safe_load(meta.read_text())['rosbag2_bagfile_information']
    except Exception:  # noqa: BLE001 - not rosbag2 metadata: the MCAP reader says what is wrong
        return False
    return info.get('storage_identifier') == 'sqlite3'


def _profile(q) -> dict:
    """A rosbags Qos as the profile dict of :mod:`.qos`."""
    def name(enum_value) -> str:
        return getattr(enum_value, 'name', str(enum_value)).lower()

    def span(t) -> tuple[int, int]:
        return (int(t.sec), int(t.nsec))
    return qos_mod.profile(history=name(q.history), depth=int(q.depth), reliability=name(q.reliability),
                           durability=name(q.durability), deadline=span(q.deadline), lifespan=span(q.lifespan),
                           liveliness=name(q.liveliness),
                           liveliness_lease_duration=span(q.liveliness_lease_duration),
                           avoid_ros_namespace_conventions=bool(q.avoid_ros_namespace_conventions))


def read_sqlite_bag(path: str | Path, wanted: Callable[[str], bool] | None = None) -> SqliteBag:
    """The topics of the sqlite3 bag at ``path`` and the messages of those ``wanted(name)`` accepts (all without
    it), in log-time order per topic. RecordingError for a bag rosbags cannot read."""
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.errors import ReaderError

    path = Path(path)
    try:
        reader = Reader(path)
        reader.open()
    except (ReaderError, OSError, ValueError, KeyError, sqlite3.Error) as exc:
        raise RecordingError(f'{path}: not a readable rosbag2 sqlite3 bag ({exc})') from None
    try:
        topics: dict[str, SqliteTopic] = {}
        for c in reader.connections:
            ext = c.ext
            profiles = [_profile(q) for q in getattr(ext, 'offered_qos_profiles', None) or []]
            known = topics.get(c.topic)
            if known is None:
                topics[c.topic] = SqliteTopic(c.topic, c.msgtype, qos_mod.qos_yaml(profiles) if profiles else '',
                                              '', int(c.msgcount))
            else:
                known.message_count += int(c.msgcount)
        chosen = [c for c in reader.connections if wanted is None or wanted(c.topic)]
        logs: dict[str, list[int]] = {}
        if chosen:
            for c, t_ns, raw in reader.messages(connections=chosen):
                logs.setdefault(c.topic, []).append(int(t_ns))
                topics[c.topic].payloads.append(bytes(raw))
        for name, times in logs.items():
            topic = topics[name]
            log = np.asarray(times, np.int64)
            order = np.argsort(log, kind='stable')
            topic.log_ns = log[order]
            topic.payloads = [topic.payloads[i] for i in order.tolist()]
        files = [path] if path.is_file() else sorted(path.glob('*.db3'))
        return SqliteBag(files, topics, int(reader.message_count))
    except (ReaderError, OSError, ValueError, sqlite3.Error) as exc:
        raise RecordingError(f'{path}: cannot read the sqlite3 bag ({exc})') from None
    finally:
        reader.close()
