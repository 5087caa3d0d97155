"""CDR (XCDR1, as rmw_fastrtps serialises ROS 2 messages) for the few types bearing_ros records, without rclpy.

A serialised message is a 4-byte encapsulation header (``00 01 00 00``: CDR little endian; ``00 00`` is big
endian) followed by the fields; every primitive is aligned to its size counted from the end of the header; a
string is a uint32 length (with the terminating NUL) and the bytes; a sequence is a uint32 count and the elements.
Padding is written as zeros (rclpy leaves whatever was in memory). Decoders read both endiannesses.

Encoders: ``float64``, ``bool_``, ``wrench_stamped``, ``point_stamped``, ``temperature``, ``joint_state``,
``diagnostic_array``, and :class:`Template` (``joint_state_template``, ``temperature_template``) for messages of a
fixed layout. Decoders: ``read_float64``, ``read_bool``, ``read_wrench_stamped``, ``read_point_stamped`` and
``read_header_stamp`` (the stamp of any type whose
first field is a std_msgs/Header). Byte-for-byte with rclpy apart from padding (checked by the tests).
"""
from __future__ import annotations

import struct

from .topics import JOINT_NAMES

LE = b'\x00\x01\x00\x00'
_D = struct.Struct('<d')
_I = struct.Struct('<I')
_ZEROS = (b'', b'\x00', b'\x00\x00', b'\x00\x00\x00')
_II = struct.Struct('<iI')
_DDD = struct.Struct('<ddd')


class CdrError(ValueError):
    """A buffer that is not a CDR message of the expected type."""


class _Out:
    __slots__ = ('buf',)

    def __init__(self):
        self.buf = bytearray(LE)

    def align(self, n: int) -> None:
        pad = (-(len(self.buf) - 4)) % n
        if pad:
            self.buf += b'\x00' * pad

    def u8(self, v: int) -> None:
        self.buf.append(v & 0xFF)

    def u32(self, v: int) -> None:
        self.align(4)
        self.buf += _I.pack(v)

    def stamp(self, sec: int, nsec: int) -> None:
        self.align(4)
        self.buf += _II.pack(sec, nsec)

    def string(self, s: str) -> None:
        buf = self.buf
        pad = (4 - len(buf)) % 4        # the length's 4-byte alignment, counted after the encapsulation header
        if pad:
            buf += _ZEROS[pad]
        b = s.encode()
        buf += _I.pack(len(b) + 1)
        buf += b
        buf += b'\x00'

    def doubles(self, values) -> None:
        values = list(values)
        self.u32(len(values))
        if values:
            self.align(8)
            self.buf += struct.pack(f'<{len(values)}d', *values)


def _split_ns(stamp_ns: int) -> tuple[int, int]:
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    return sec, nsec


def float64(value: float) -> bytes:
    return LE + _D.pack(value)


def bool_(value: bool) -> bytes:
    return LE + (b'\x01' if value else b'\x00') + b'\x00\x00\x00'   # padded to 8 like rmw_fastrtps


def wrench_stamped(stamp_ns: int, fx: float, fy: float, fz: float = 0.0, tx: float = 0.0, ty: float = 0.0,
                   tz: float = 0.0, frame_id: str = '') -> bytes:
    o = _Out()
    o.stamp(*_split_ns(stamp_ns))
    o.string(frame_id)
    o.align(8)
    o.buf += struct.pack('<6d', fx, fy, fz, tx, ty, tz)
    return bytes(o.buf)


def point_stamped(stamp_ns: int, x: float, y: float, z: float = 0.0, frame_id: str = '') -> bytes:
    """A geometry_msgs/PointStamped: header, point (m)."""
    o = _Out()
    o.stamp(*_split_ns(stamp_ns))
    o.string(frame_id)
    o.align(8)
    o.buf += _DDD.pack(x, y, z)
    return bytes(o.buf)


def temperature(stamp_ns: int, celsius: float, variance: float = 0.0, frame_id: str = '') -> bytes:
    """A sensor_msgs/Temperature: header, temperature in degrees Celsius, variance (0: unknown)."""
    o = _Out()
    o.stamp(*_split_ns(stamp_ns))
    o.string(frame_id)
    o.align(8)
    o.buf += struct.pack('<2d', celsius, variance)
    return bytes(o.buf)


def joint_state(stamp_ns: int, names, position, velocity, effort, frame_id: str = '') -> bytes:
    return _joint_state(stamp_ns, names, position, velocity, effort, frame_id)[0]


def _joint_state(stamp_ns, names, position, velocity, effort, frame_id):
    """The JointState bytes and the byte offsets of its stamp and of its three float64 sequences' elements."""
    o = _Out()
    o.stamp(*_split_ns(stamp_ns))
    stamp = len(o.buf) - 8
    o.string(frame_id)
    o.u32(len(names))
    for n in names:
        o.string(n)
    offsets = []
    for values in (position, velocity, effort):
        o.doubles(values)
        offsets.append(len(o.buf) - 8 * len(values))
    return bytes(o.buf), stamp, offsets


class Template:
    """A message whose layout is fixed (names, frame id, sequence lengths) as CDR bytes, with the byte offsets of
    its variable fields: ``stamp`` (int32 sec, uint32 nsec) and each float64 field (a run of little-endian
    doubles). :meth:`pack` writes a message from it, the node's way (struct); the offline writer fills many rows at
    once with numpy at the same offsets."""

    __slots__ = ('data', 'stamp', 'fields', '_packers')

    def __init__(self, data: bytes, stamp: int, fields: dict[str, tuple[int, int]]):
        """``fields``: name -> (byte offset, number of doubles)."""
        self.data = data
        self.stamp = stamp
        self.fields = fields
        self._packers = [(struct.Struct(f'<{count}d'), offset) for offset, count in fields.values()]

    def pack(self, stamp_ns: int, *values) -> bytes:
        """The message at ``stamp_ns`` with the float64 fields in the order of :attr:`fields` (a tuple for a run of
        several doubles, a float for one)."""
        buf = bytearray(self.data)
        _II.pack_into(buf, self.stamp, *divmod(int(stamp_ns), 1_000_000_000))
        for (packer, offset), value in zip(self._packers, values):
            if isinstance(value, tuple):
                packer.pack_into(buf, offset, *value)
            else:
                packer.pack_into(buf, offset, value)
        return bytes(buf)


def joint_state_template(names, frame_id: str = '') -> Template:
    """sensor_msgs/JointState for joints ``names``: fields ``position``, ``velocity``, ``effort``."""
    zeros = [0.0] * len(names)
    data, stamp, offsets = _joint_state(0, names, zeros, zeros, zeros, frame_id)
    return Template(data, stamp, {key: (offset, len(names)) for key, offset in
                                  zip(('position', 'velocity', 'effort'), offsets)})


def temperature_template(frame_id: str = '') -> Template:
    """sensor_msgs/Temperature: field ``temperature`` (degrees Celsius) and ``variance`` (0: unknown)."""
    data = temperature(0, 0.0, 0.0, frame_id)
    return Template(data, 4, {'temperature': (len(data) - 16, 1), 'variance': (len(data) - 8, 1)})


def _status(o: '_Out', level, name, message, hardware_id, values) -> None:
    o.u8(int(level))
    o.string(name)
    o.string(message)
    o.string(hardware_id)
    values = list(values)
    o.u32(len(values))
    string = o.string
    for key, value in values:
        string(key)
        string(value)


def diagnostic_array(stamp_ns: int, statuses, frame_id: str = '') -> bytes:
    """``statuses``: iterable of (level, name, message, hardware_id, [(key, value), ...])."""
    o = _Out()
    o.stamp(*_split_ns(stamp_ns))
    o.string(frame_id)
    statuses = list(statuses)
    o.u32(len(statuses))
    for status in statuses:
        _status(o, *status)
    return bytes(o.buf)


def diagnostic_status(level, name, message, hardware_id, values) -> bytes:
    """One diagnostic_msgs/DiagnosticStatus (a touchdown event on bearing/touchdown_events)."""
    o = _Out()
    _status(o, level, name, message, hardware_id, values)
    return bytes(o.buf)


def clock(stamp_ns: int) -> bytes:
    o = _Out()
    o.stamp(*_split_ns(stamp_ns))
    return bytes(o.buf)


# --- decoding ------------------------------------------------------------------------------------------------
#: bearing/state (joints :data:`~.topics.JOINT_NAMES`) and the temperatures as the node publishes them: the node
#: packs one message at a time, the offline writer many rows with numpy, at the same offsets
STATE_TEMPLATE = joint_state_template(JOINT_NAMES)
TEMPERATURE_TEMPLATE = temperature_template()


def _endian(data) -> str:
    if len(data) < 4 or data[0] != 0:
        raise CdrError('not a CDR message (bad encapsulation header)')
    kind = data[1]
    if kind == 1:
        return '<'
    if kind == 0:
        return '>'
    raise CdrError(f'unsupported CDR encapsulation {kind}')


def read_float64(data) -> float:
    e = _endian(data)
    if len(data) < 12:
        raise CdrError('std_msgs/Float64 needs 12 bytes')
    return struct.unpack_from(e + 'd', data, 4)[0]


def read_bool(data) -> bool:
    _endian(data)
    if len(data) < 5:
        raise CdrError('std_msgs/Bool needs 5 bytes')
    return data[4] != 0


def read_header_stamp(data) -> int:
    """The header.stamp, in ns, of a message whose first field is std_msgs/Header."""
    e = _endian(data)
    if len(data) < 12:
        raise CdrError('message too short for a std_msgs/Header')
    sec, nsec = struct.unpack_from(e + 'iI', data, 4)
    return sec * 1_000_000_000 + nsec


def read_stamped_xy(data, type_name: str = 'geometry_msgs/WrenchStamped') -> tuple[int, float, float]:
    """(header stamp ns, and the first two float64 after the header) of a message of ``type_name``: a std_msgs/Header
    then float64 fields (WrenchStamped: force.x, force.y; PointStamped: point.x, point.y)."""
    e = _endian(data)
    try:
        sec, nsec, n = struct.unpack_from(e + 'iII', data, 4)
        pos = 12 + n                     # relative to the CDR origin (after the header)
        pos += (-pos) % 8
        x, y = struct.unpack_from(e + 'dd', data, 4 + pos)
    except struct.error as exc:
        raise CdrError(f'not a {type_name}: {exc}') from None
    return sec * 1_000_000_000 + nsec, x, y


def read_wrench_stamped(data) -> tuple[int, float, float]:
    """(header stamp ns, force.x, force.y) of a geometry_msgs/WrenchStamped."""
    return read_stamped_xy(data, 'geometry_msgs/WrenchStamped')


def read_point_stamped(data) -> tuple[int, float, float]:
    """(header stamp ns, point.x, point.y) of a geometry_msgs/PointStamped."""
    return read_stamped_xy(data, 'geometry_msgs/PointStamped')
