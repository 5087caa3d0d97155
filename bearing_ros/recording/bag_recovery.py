"""The bags of killed recorders made readable, as ``ros2 bag reindex`` does (ROS-free; decision 0022).

A recorder killed with SIGKILL leaves its bag directory without metadata.yaml and its last part without summary and
footer. :func:`recover_killed_bags` finishes such parts in place (:func:`.mcap_recover.finish_file`) and writes the
bag's metadata.yaml, for every bag of a log directory that no writer holds.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Callable

from .bag_layout import FILE_PREFIX, parse_contact, write_bag_metadata
from .errors import RecordingError
from .mcap_reader import bag_files
from .mcap_recover import file_in_use, file_stats, finish_file


def recover_killed_bags(log_dir: str | os.PathLike, current_bag: Path | None = None,
                        log: Callable[[str, str], None] | None = None) -> list[Path]:
    """Make the bags of killed recorders in log_dir readable, as ``ros2 bag reindex`` does: each bag directory
    ``bearing_*`` without metadata.yaml (other than ``current_bag``) whose files no writer holds gets its files
    finished (:func:`~.mcap_recover.finish_file`: a killed part keeps every complete chunk and gets its summary and
    footer; a tail the kill cut off is logged as a warning) and a metadata.yaml listing them. A killed part's
    touchdowns are not known (``bearing_ros.contact: unknown``): the budget counts it among the parts that hold one.
    A file that cannot be read is left out of metadata.yaml (and logged). Returns the bags given a metadata.yaml."""
    def say(message: str, level: str = 'info') -> None:
        if log is not None:
            log(message, level)

    out = []
    root = Path(log_dir)
    if not root.is_dir():
        return out
    for bag in sorted(root.glob(f'{FILE_PREFIX}*')):
        if not bag.is_dir() or (bag / 'metadata.yaml').exists() or (
                current_bag is not None and bag.resolve() == Path(current_bag).resolve()):
            continue
        try:
            files = bag_files(bag)
        except RecordingError:
            continue                                       # no .mcap (yet)
        if any(file_in_use(f) for f in files):
            continue                                       # being recorded by another node
        parts = []
        for f in files:
            try:
                stats = finished_part(f, say)
            except (RecordingError, OSError, ValueError, KeyError, TypeError) as exc:
                say(f'recording: {f} of a killed recording cannot be read, left out of {bag.name}/metadata.yaml: '
                    f'{exc}', 'warn')
                continue
            parts.append(stats)
        if not parts:
            continue
        write_bag_metadata(bag, parts)
        say(f'recording: {bag} of a killed recorder reindexed: metadata.yaml lists {len(parts)} part'
            f'{"s" if len(parts) != 1 else ""}, {sum(p["message_count"] for p in parts)} messages')
        out.append(bag)
    return out


def finished_part(path: Path, say: Callable[[str, str], None] = lambda message, level: None,
                  contact: bool | None = None, touchdowns: int | None = None, cause: str = 'killed') -> dict:
    """The stats of the part at ``path`` (what metadata.yaml lists, with ``contact`` and ``touchdowns``), finished
    first if its writer did not close it (:func:`~.mcap_recover.finish_file`; ``say(message, level)`` is told what
    was kept and what cut, the part having been ``cause``). A part finished here has the ``contact`` and
    ``touchdowns`` given (None: not known); a complete one its own record's. RecordingError (or OSError) for a file
    that cannot be read or written."""
    custom = {'bearing_ros.contact': 'unknown' if contact is None else str(bool(contact)).lower()}
    if touchdowns is not None:
        custom['bearing_ros.touchdowns'] = str(touchdowns)
    done = finish_file(path, custom_data=custom)
    stats = file_stats(path)
    recorded = stats.pop('custom_data')
    if done is not None:
        stats.update(contact=contact, touchdowns=touchdowns)
        if done.dropped_bytes:
            say(f'recording: {path} was {cause} mid-write: its tail was truncated ({done.dropped_bytes} bytes of an '
                f'unfinished record dropped); {done.messages} messages in {done.chunks} complete chunks kept'
                + (', their last message indexes rebuilt' if done.indexes_rebuilt else '')
                + ', summary and footer written', 'warn')
        else:
            say(f'recording: {path} was {cause}: {done.messages} messages in {done.chunks} chunks kept, summary and '
                f'footer written', 'info')
        return stats
    try:
        count = int(recorded.get('bearing_ros.touchdowns'))
    except (TypeError, ValueError):
        count = None
    stats.update(contact=parse_contact(recorded.get('bearing_ros.contact')), touchdowns=count)
    return stats
