"""Message definitions and type hashes of ROS 2 types, read from the installed ``share/<pkg>/msg`` files (no rclpy).

The schema of a ROS 2 MCAP channel is the ``.msg`` text of the type followed by the text of every type it depends
on, each after a separator line ``=====...`` (80 '=') and ``MSG: pkg/Type``, exactly as rosbag2's
``LocalMessageDefinitionSource`` builds it: dependencies are the non-primitive field types found by its regular
expression, visited depth first in sorted order, each written once.

The type hash (``RIHS01_...``, the channel's ``topic_type_hash``) is the one the rosidl generator wrote into
``share/<pkg>/msg/<Type>.json``; rmw reports the same string in the graph.

Where the share directories are: every prefix on ``AMENT_PREFIX_PATH`` (a ROS install or a colcon workspace),
then the prefix of the Python environment (the ``ros-jazzy-*`` wheels put ``share/`` into the venv's root, and
leave ``AMENT_PREFIX_PATH`` unset), then the directories above the package's Python module.
"""
from __future__ import annotations

import functools
import importlib.util
import json
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path

SEPARATOR = '=' * 80 + '\n'
PRIMITIVE_TYPES = frozenset({'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
                             'int32', 'uint32', 'int64', 'uint64', 'string'})   # rosbag2's list, as is
# rosbag2_cpp local_message_definition_source.cpp: field types of a .msg definition
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_TYPE_NAME = re.compile(r'^([a-zA-Z][a-zA-Z0-9_]*)/(?:([a-zA-Z][a-zA-Z0-9_]*)/)?([a-zA-Z][a-zA-Z0-9_]*)$')


class DefinitionNotFound(LookupError):
    """No ``share/<pkg>/msg/<Type>.msg`` for a type."""


@dataclass(frozen=True)
class MessageDefinition:
    type_name: str          # 'pkg/msg/Type'
    encoding: str           # 'ros2msg'
    text: str               # full text with dependencies
    type_hash: str          # 'RIHS01_...' or '' when unknown


def split_type(type_name: str) -> tuple[str, str, str]:
    """'pkg/msg/Type' or 'pkg/Type' -> (pkg, 'msg', Type)."""
    m = _TYPE_NAME.match(type_name)
    if not m:
        raise ValueError(f'not a ROS 2 type name: {type_name!r}')
    return m.group(1), m.group(2) or 'msg', m.group(3)


def full_type_name(type_name: str) -> str:
    pkg, ns, name = split_type(type_name)
    return f'{pkg}/{ns}/{name}'


@functools.lru_cache(maxsize=None)
def share_candidates(package: str) -> tuple[Path, ...]:
    """Existing directories that may be ``share/<package>``, in search order."""
    out: list[Path] = []
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    prefixes += [sys.prefix, sys.base_prefix]
    for prefix in prefixes:
        out.append(Path(prefix) / 'share' / package)
    try:
        spec = importlib.util.find_spec(package)   # locates the package without importing it
    except (ImportError, ValueError):
        spec = None
    if spec is not None and spec.origin:
        here = Path(spec.origin).resolve().parent
        for parent in list(here.parents)[:6]:
            out.append(parent / 'share' / package)
    seen, result = set(), []
    for path in out:
        if path not in seen and path.is_dir():
            seen.add(path)
            result.append(path)
    return tuple(result)


def _find_file(type_name: str, suffix: str) -> Path | None:
    pkg, ns, name = split_type(type_name)
    for share in share_candidates(pkg):
        path = share / ns / f'{name}{suffix}'
        if path.is_file():
            return path
    return None


@functools.lru_cache(maxsize=None)
def msg_text(type_name: str) -> str:
    path = _find_file(type_name, '.msg')
    if path is None:
        raise DefinitionNotFound(f'no .msg definition of {type_name} (looked in share/{split_type(type_name)[0]} '
                                 'of AMENT_PREFIX_PATH and the Python environment)')
    return path.read_text()


def dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types of a .msg text, sorted, qualified with ``package`` when they have no '/'."""
    deps = set()
    for m in _FIELD_TYPE.finditer(text):
        t = m.group(1)
        if t in PRIMITIVE_TYPES:
            continue
        deps.add(t if '/' in t else f'{package}/{t}')
    return sorted(deps)


@functools.lru_cache(maxsize=None)
def full_text(type_name: str) -> str:
    """The rosbag2 ``ros2msg`` schema text of ``type_name`` (root text, then each dependency after a separator)."""
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise RecursionError(f'definition of {type_name} nests too deeply')
        text = msg_text(name)
        result = text
        for dep in dependencies(text, split_type(name)[0]):
            if dep not in seen:
                seen.add(dep)
                result += '\n' + SEPARATOR + 'MSG: ' + dep + '\n' + append(dep, depth - 1)
        return result

    return append(type_name, 50)


@functools.lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """``RIHS01_...`` of the type from its rosidl ``.json`` type description, '' when there is none."""
    path = _find_file(type_name, '.json')
    if path is None:
        return ''
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return ''
    wanted = full_type_name(type_name)
    for entry in doc.get('type_hashes', ()):
        if entry.get('type_name') == wanted:
            return str(entry.get('hash_string', ''))
    return ''


def definition(type_name: str) -> MessageDefinition:
    """Schema text and hash of a type; raises DefinitionNotFound when its .msg file is not installed."""
    name = full_type_name(type_name)
    return MessageDefinition(name, 'ros2msg', full_text(name), type_hash(name))
