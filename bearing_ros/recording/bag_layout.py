"""The layout of bearing_ros's rosbag2 bags and what their metadata.yaml says of them (ROS-free).

One bag directory per run, ``<log_dir>/bearing_<YYYYmmdd-HHMMSS>/`` (``-2``, ``-3``... when the name is taken), its
parts ``bearing_<stamp>_0.mcap``, ``_1``... (:func:`run_path`, :func:`part_path`), and ``metadata.yaml`` written when
the run closes (:func:`write_bag_metadata`). Whether a part holds a touchdown is rosbag2 ``custom_data``:
``bearing_ros.contact`` ('true', 'false', or 'unknown' for a killed part recovered without its record) and
``bearing_ros.touchdowns``, for each part (:func:`part_custom_data`) and for the bag, which for several parts also
lists each part's path, contact, touchdowns and message counts by topic (``bearing_ros.parts``,
:func:`bag_custom_data`): what the budget needs to delete a part and keep metadata.yaml right
(:func:`remove_part_from_bag`).
"""
from __future__ import annotations

import json
import os
from datetime import datetime
from pathlib import Path

from .mcap_format import ROS_DISTRO
from .mcap_writer import bag_metadata_file_text

FILE_PREFIX = 'bearing_'
#: what metadata.yaml lists of each part (the writer's ``part_stats``)
PART_FIELDS = ('path', 'starting_time_ns', 'duration_ns', 'message_count', 'topics')


def run_path(log_dir: str | os.PathLike, start: datetime | None = None) -> Path:
    """The first file of a new bag directory, as rosbag2 lays a bag out: ``<log_dir>/bearing_<YYYYmmdd-HHMMSS>/
    bearing_<YYYYmmdd-HHMMSS>_0.mcap`` (the first free name; ``-2``, ``-3``... when taken). The directory gets its
    ``metadata.yaml`` when the recording closes."""
    stamp = (start or datetime.now()).strftime('%Y%m%d-%H%M%S')
    name = f'{FILE_PREFIX}{stamp}'
    k = 2
    while (Path(log_dir) / name).exists():
        name = f'{FILE_PREFIX}{stamp}-{k}'
        k += 1
    return Path(log_dir) / name / f'{name}_0.mcap'


def part_path(bag: Path, index: int) -> Path:
    """Part ``index`` of the bag directory ``bag``: ``<bag>/<bag name>_<index>.mcap``."""
    return bag / f'{bag.name}_{index}.mcap'


def public_part(part: dict) -> dict:
    """The fields of a part's stats that metadata.yaml lists (:data:`PART_FIELDS`)."""
    return {k: part[k] for k in PART_FIELDS}


def contact_word(contacts) -> str:
    """'true' if one of ``contacts`` (True, False, or None: not known) is True, else 'unknown' if one is None, else
    'false': what ``bearing_ros.contact`` says of a bag or a part."""
    contacts = list(contacts)
    if any(c for c in contacts):
        return 'true'
    return 'unknown' if any(c is None for c in contacts) else 'false'


def parse_contact(value) -> bool | None:
    """True / False of a ``contact`` as metadata.yaml holds it ('true', 'false', a bool), None for anything else
    ('unknown': a killed part)."""
    text = str(value).lower() if value is not None else ''
    return True if text == 'true' else False if text == 'false' else None


def part_custom_data(contact: bool, touchdowns: int) -> dict[str, str]:
    """rosbag2 ``custom_data`` of one part (its own 'rosbag2' record): whether it holds a touchdown, how many."""
    return {'bearing_ros.contact': 'true' if contact else 'false', 'bearing_ros.touchdowns': str(touchdowns)}


def bag_custom_data(parts: list[dict]) -> dict[str, str]:
    """rosbag2 ``custom_data`` of a bag of ``parts`` (each with ``contact``: True, False or None, and
    ``touchdowns``): whether it holds a touchdown, and for a bag of several parts each part's (``bearing_ros.parts``:
    path, contact, touchdowns, message counts by topic). For one part it is the part's own 'rosbag2' record's."""
    data = {'bearing_ros.contact': contact_word(p['contact'] for p in parts),
            'bearing_ros.touchdowns': str(sum(p['touchdowns'] or 0 for p in parts))}
    if len(parts) > 1:
        data['bearing_ros.parts'] = json.dumps([
            {'path': p['path'], 'contact': None if p['contact'] is None else bool(p['contact']),
             'touchdowns': p['touchdowns'], 'topics': {t['name']: t['message_count'] for t in p['topics']}}
            for p in parts], sort_keys=True)
    return data


def write_bag_metadata(bag: Path, parts: list[dict], ros_distro: str = ROS_DISTRO) -> None:
    """``bag/metadata.yaml`` listing ``parts`` (stats with contact and touchdowns, in part order), replaced
    atomically. OSError if it cannot be written."""
    tmp = bag / 'metadata.yaml.tmp'
    tmp.write_text(bag_metadata_file_text([public_part(p) for p in parts], ros_distro, bag_custom_data(parts)))
    os.replace(tmp, bag / 'metadata.yaml')


def load_bag_metadata(bag: Path) -> dict | None:
    """``rosbag2_bagfile_information`` of ``bag/metadata.yaml``; None if absent or unreadable."""
    import yaml
    try:
        doc = yaml.safe_load((bag / 'metadata.yaml').read_text())
        return doc['rosbag2_bagfile_information']
    except Exception:  # noqa: BLE001 - absent or unreadable: the bag's parts are kept
        return None


def bag_contacts(info: dict) -> dict[str, tuple[bool | None, int | None]]:
    """Whether each file of a bag holds a touchdown and how many (file name -> (True / False / None, count or
    None)), from its custom_data (bearing_ros writes it); {} if not known."""
    custom = info.get('custom_data') or {}
    files = [Path(p).name for p in info.get('relative_file_paths') or []]
    if 'bearing_ros.parts' in custom:
        try:
            return {Path(p['path']).name: (parse_contact(p.get('contact')), p.get('touchdowns'))
                    for p in json.loads(custom['bearing_ros.parts'])}
        except (ValueError, KeyError, TypeError, AttributeError):
            return {}
    if 'bearing_ros.contact' in custom and len(files) == 1:
        try:
            touchdowns = int(custom.get('bearing_ros.touchdowns'))
        except (TypeError, ValueError):
            touchdowns = None
        return {files[0]: (parse_contact(custom['bearing_ros.contact']), touchdowns)}
    return {}


def bag_file_times(info: dict) -> dict[str, tuple[int, int]]:
    """File name -> (start, duration) in ns of log time, as metadata.yaml lists them (files it cannot read left
    out)."""
    times = {}
    for f in info.get('files') or []:
        try:
            times[Path(f['path']).name] = (int(f['starting_time']['nanoseconds_since_epoch']),
                                           int(f['duration']['nanoseconds']))
        except (KeyError, TypeError, ValueError):
            pass
    return times


def remove_part_from_bag(part: Path) -> None:
    """Delete a closed part of a closed bag and rewrite the bag's metadata.yaml without it (the bag directory goes
    when its last part does)."""
    bag = part.parent
    part.unlink()
    info = load_bag_metadata(bag)
    remaining = sorted(bag.glob('*.mcap'))
    if not remaining:
        for f in (bag / 'metadata.yaml',):
            try:
                f.unlink()
            except OSError:
                pass
        try:
            bag.rmdir()
        except OSError:
            pass
        return
    if info is None:
        return
    import yaml
    name = part.name
    info['relative_file_paths'] = [p for p in info.get('relative_file_paths') or [] if Path(p).name != name]
    files = [f for f in info.get('files') or [] if Path(f['path']).name != name]
    info['files'] = files
    custom = info.get('custom_data') or {}
    if 'bearing_ros.parts' in custom:
        parts = json.loads(custom['bearing_ros.parts'])
        gone = [p for p in parts if Path(p['path']).name == name]
        parts = [p for p in parts if Path(p['path']).name != name]
        for p in gone:
            for t in info.get('topics_with_message_count') or []:
                removed = int(p['topics'].get(t['topic_metadata']['name'], 0))
                t['message_count'] = max(0, int(t['message_count']) - removed)
        custom['bearing_ros.parts'] = json.dumps(parts, sort_keys=True)
        custom['bearing_ros.contact'] = contact_word(parse_contact(p.get('contact')) for p in parts)
        custom['bearing_ros.touchdowns'] = str(sum(p.get('touchdowns') or 0 for p in parts))
    info['message_count'] = sum(int(f['message_count']) for f in files)
    timed = [f for f in files if int(f['message_count'])]
    if timed:
        start = min(int(f['starting_time']['nanoseconds_since_epoch']) for f in timed)
        end = max(int(f['starting_time']['nanoseconds_since_epoch']) + int(f['duration']['nanoseconds'])
                  for f in timed)
        info['starting_time'] = {'nanoseconds_since_epoch': start}
        info['duration'] = {'nanoseconds': end - start}
    tmp = bag / 'metadata.yaml.tmp'
    tmp.write_text(yaml.safe_dump({'rosbag2_bagfile_information': info}, sort_keys=False))
    os.replace(tmp, bag / 'metadata.yaml')
