"""QoS profiles and bag metadata as YAML text, in the form rosbag2 (Jazzy, metadata version 9) writes them.

``offered_qos_profiles`` of an MCAP channel is ``YAML::Dump`` of a sequence of profiles (rosbag2_storage
``serialize_rclcpp_qos_vector``): enums as the rmw strings (``keep_last``, ``reliable``, ``volatile``,
``automatic``; ``unknown`` for an unknown policy), durations as ``{sec, nsec}``, "infinite" as
``sec: 9223372036, nsec: 854775807`` (RMW_DURATION_INFINITE). A profile read from the ROS graph (what rosbag2
records: the publishers' offered QoS) has history ``unknown`` and depth 0, because DDS discovery does not carry them.

Profiles are plain dicts here (no rclpy); ``bearing_ros.nodes.recorder`` converts rclpy QoSProfiles to them.
"""
from __future__ import annotations

from typing import Any, Iterable, Mapping

INFINITE = (9223372036, 854775807)      # RMW_DURATION_INFINITE as {sec, nsec}
UNSPECIFIED = (0, 0)                    # RMW_DURATION_UNSPECIFIED
INFINITE_NS = 9223372036854775807

HISTORY = {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
RELIABILITY = {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown', 4: 'best_available'}
DURABILITY = {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown', 4: 'best_available'}
LIVELINESS = {0: 'system_default', 1: 'automatic', 3: 'manual_by_topic', 4: 'unknown', 5: 'best_available'}

_PROFILE_KEYS = ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan', 'liveliness',
                 'liveliness_lease_duration', 'avoid_ros_namespace_conventions')


def duration(ns: int | None) -> tuple[int, int]:
    """(sec, nsec) of a duration in ns; None or >= 2^63-1 ns is infinite."""
    if ns is None or ns >= INFINITE_NS:
        return INFINITE
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return sec, nsec


def profile(history: str = 'unknown', depth: int = 0, reliability: str = 'reliable', durability: str = 'volatile',
            deadline: tuple[int, int] = INFINITE, lifespan: tuple[int, int] = INFINITE,
            liveliness: str = 'automatic', liveliness_lease_duration: tuple[int, int] = INFINITE,
            avoid_ros_namespace_conventions: bool = False) -> dict[str, Any]:
    """One profile as rosbag2 records it (defaults: a reliable volatile publisher seen through the graph)."""
    return {'history': history, 'depth': int(depth), 'reliability': reliability, 'durability': durability,
            'deadline': tuple(deadline), 'lifespan': tuple(lifespan), 'liveliness': liveliness,
            'liveliness_lease_duration': tuple(liveliness_lease_duration),
            'avoid_ros_namespace_conventions': bool(avoid_ros_namespace_conventions)}


def _scalar(value: Any) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int):
        return str(value)
    if value is None:
        return '~'
    text = str(value)
    if text == '':
        return '""'
    if any(c in text for c in ':#{}[],&*?|<>=!%@`"\'\n') or text.strip() != text or text.lower() in (
            'true', 'false', 'null', 'yes', 'no', 'on', 'off', '~'):
        return '"' + text.replace('\\', '\\\\').replace('"', '\\"').replace('\n', '\\n') + '"'
    return text


def _profile_lines(p: Mapping[str, Any], indent: str) -> list[str]:
    lines = []
    for key in _PROFILE_KEYS:
        value = p[key]
        if isinstance(value, tuple):
            lines.append(f'{indent}{key}:')
            lines.append(f'{indent}  sec: {int(value[0])}')
            lines.append(f'{indent}  nsec: {int(value[1])}')
        else:
            lines.append(f'{indent}{key}: {_scalar(value)}')
    return lines


def _sequence_of_profiles(profiles: Iterable[Mapping[str, Any]], indent: str) -> list[str]:
    lines: list[str] = []
    for p in profiles:
        body = _profile_lines(p, indent + '  ')
        body[0] = indent + '- ' + body[0][len(indent) + 2:]
        lines.extend(body)
    return lines


def qos_yaml(profiles: Iterable[Mapping[str, Any]]) -> str:
    """The ``offered_qos_profiles`` channel metadata string (yaml-cpp's Dump: block style, no final newline)."""
    profiles = list(profiles)
    if not profiles:
        return '[]'
    return '\n'.join(_sequence_of_profiles(profiles, ''))


def parse_qos_yaml(text: str) -> list[dict[str, Any]]:
    """Profiles back from ``offered_qos_profiles`` (durations as (sec, nsec)); for replay and tests."""
    import yaml
    items = yaml.load(text, Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader)) if text else []   # libyaml: 8x
    return profiles_from_items(items)


def profiles_from_items(items) -> list[dict[str, Any]]:
    """Profiles from parsed ``offered_qos_profiles`` items (YAML mappings), the durations as (sec, nsec)."""
    out = []
    for item in items or []:
        p = dict(item)
        for key in ('deadline', 'lifespan', 'liveliness_lease_duration'):
            v = p.get(key) or {}
            p[key] = (int(v.get('sec', 0)), int(v.get('nsec', 0)))
        out.append(p)
    return out


def bag_metadata_yaml(*, storage_identifier: str, duration_ns: int, starting_time_ns: int, message_count: int,
                      topics: Iterable[Mapping[str, Any]], relative_file_paths: list[str],
                      files: Iterable[Mapping[str, Any]], ros_distro: str, compression_format: str = '',
                      compression_mode: str = '', custom_data: Mapping[str, str] | None = None,
                      version: int = 9) -> str:
    """rosbag2 BagMetadata (version 9) as yaml-cpp dumps it: the ``serialized_metadata`` of the MCAP 'rosbag2'
    metadata record. ``topics``: dicts with name, type, serialization_format, offered_qos_profiles (list of
    profile dicts), type_description_hash, message_count. ``files``: dicts with path, starting_time_ns,
    duration_ns, message_count."""
    lines = [f'version: {version}', f'storage_identifier: {_scalar(storage_identifier)}',
             'duration:', f'  nanoseconds: {int(duration_ns)}',
             'starting_time:', f'  nanoseconds_since_epoch: {int(starting_time_ns)}',
             f'message_count: {int(message_count)}']
    topics = list(topics)
    if topics:
        lines.append('topics_with_message_count:')
        for t in topics:
            lines.append('  - topic_metadata:')
            lines.append(f'      name: {_scalar(t["name"])}')
            lines.append(f'      type: {_scalar(t["type"])}')
            lines.append(f'      serialization_format: {_scalar(t["serialization_format"])}')
            profiles = list(t.get('offered_qos_profiles') or ())
            if profiles:
                lines.append('      offered_qos_profiles:')
                lines.extend(_sequence_of_profiles(profiles, '        '))
            else:
                lines.append('      offered_qos_profiles: []')
            lines.append(f'      type_description_hash: {_scalar(t.get("type_description_hash", ""))}')
            lines.append(f'    message_count: {int(t["message_count"])}')
    else:
        lines.append('topics_with_message_count: []')
    lines.append(f'compression_format: {_scalar(compression_format)}')
    lines.append(f'compression_mode: {_scalar(compression_mode)}')
    lines.append('relative_file_paths:')
    lines.extend(f'  - {_scalar(p)}' for p in relative_file_paths)
    files = list(files)
    if files:
        lines.append('files:')
        for f in files:
            lines.append(f'  - path: {_scalar(f["path"])}')
            lines.append('    starting_time:')
            lines.append(f'      nanoseconds_since_epoch: {int(f["starting_time_ns"])}')
            lines.append('    duration:')
            lines.append(f'      nanoseconds: {int(f["duration_ns"])}')
            lines.append(f'    message_count: {int(f["message_count"])}')
    else:
        lines.append('files: []')
    if custom_data:
        lines.append('custom_data:')
        lines.extend(f'  {_scalar(k)}: {_scalar(v)}' for k, v in custom_data.items())
    else:
        lines.append('custom_data: ~')
    lines.append(f'ros_distro: {_scalar(ros_distro)}')
    return '\n'.join(lines)
