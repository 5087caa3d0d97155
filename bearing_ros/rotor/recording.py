"""A rotor drop as a recording in the node's layout: a rosbag2 bag directory (MCAP), no ROS.

Each bearing plane's inputs under its namespace (``/drive_end``, ``/non_drive_end``), as a machine would publish them
to a ``bearing_node`` there: ``rotor/position`` (geometry_msgs/PointStamped, m: the journal centre in the bearing
plane from the bearing's place in the frame, frame ``<plane>_bearing``), ``rotor/contact_force``
(geometry_msgs/WrenchStamped, N: the force of the journal on the race, W along the contact normal) and
``rotor/speed`` (std_msgs/Float64, rad/s). The simulator's truth on topics of its own, under ``/drop/<plane>/``
(std_msgs/Float64): ``race_speed`` and ``sync_speed`` (rad/s), ``whirl_speed`` (rad/s, the journal centre's angular
rate about the bearing centre), ``slip_speed`` (m/s), ``friction_force`` (N, on the race along the slip),
``heat_rate`` and ``contact_heat_rate`` (W), ``penetration`` (m), ``temperature_inner_race`` (K). One ``bearing_ros``
metadata record per namespace (its bearing, node settings and the rotor, as a node records its own), and
``bearing_ros_drop`` with the drop's summary (without its wall time: the same drop gives the same bytes).
"""
from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from bearing_ros.monitor import NodeSettings
from bearing_ros.recording import cdr, qos, topics as T
from bearing_ros.recording.mcap_writer import McapWriter

from .drop import DropResult
from .parameters import PLANE_NAMESPACES, PLANES

#: the recording's clock starts here (ns since the epoch; a fixed origin keeps a drop's bytes reproducible)
START_NS = 1_797_000_000_000_000_000
#: receive latency added to the log times of the inputs, ns (what DDS on localhost takes)
LATENCY_NS = 150_000
DEFAULT_RATE_HZ = 2000.0
#: the truth topics (relative to ``/drop/<plane>``) and the sample column (per plane) each carries
TRUTH_TOPICS = {'race_speed': 'race_speed_rad_s', 'sync_speed': 'sync_speed_rad_s',
                'whirl_speed': 'whirl_speed_rad_s', 'slip_speed': 'slip_speed_m_s',
                'friction_force': 'friction_force_n', 'heat_rate': 'heat_rate_w',
                'contact_heat_rate': 'contact_heat_rate_w', 'penetration': 'penetration_m'}


def truth_topic(plane: int, name: str) -> str:
    """The resolved name of truth topic ``name`` of bearing plane ``plane``."""
    return f'/drop/{PLANES[plane]}/{name}'


def publish_indices(result: DropResult, rate_hz: float) -> np.ndarray:
    """The sample indices published at ``rate_hz`` (every k-th sample, k = sample rate / rate)."""
    period = result.options.sample_period_s
    every = max(int(round(1.0 / (rate_hz * period))), 1)
    return np.arange(0, len(result.samples['time_s']), every)


def contact_force_xy(result: DropResult, plane: int, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The force of the journal on the race at the samples ``index``: W along the contact normal (r - u)/|r - u|,
    (F_x, F_y) N."""
    s = result.samples
    rx = s['position_x_m'][index, plane] - s['housing_x_m'][index, plane]
    ry = s['position_y_m'][index, plane] - s['housing_y_m'][index, plane]
    dist = np.hypot(rx, ry)
    w = s['contact_force_n'][index, plane]
    safe = np.where(dist > 0.0, dist, 1.0)
    return w * rx / safe, w * ry / safe


def drop_inputs(result: DropResult, plane: int, rate_hz: float = DEFAULT_RATE_HZ):
    """The contact force and rotor speed samples of plane ``plane`` as its node takes them
    (:class:`bearing_ros.recording.resim.Inputs`: receive times ns = header stamps + :data:`LATENCY_NS`), at
    ``rate_hz``: what :func:`write_drop_bag` records, read back without the file."""
    from bearing_ros.recording.resim import Inputs
    index = publish_indices(result, rate_hz)
    stamps = START_NS + np.round(result.samples['time_s'][index] * 1e9).astype(np.int64)
    fx, fy = contact_force_xy(result, plane, index)
    return Inputs(stamps + LATENCY_NS, stamps, fx, fy, stamps + LATENCY_NS,
                  np.asarray(result.samples['spin_speed_rad_s'][index], float))


def drop_events(result: DropResult, plane: int, rate_hz: float = DEFAULT_RATE_HZ, contact_source: str = 'force'):
    """The input events of plane ``plane``'s node (:class:`bearing_ros.monitor.Events`, on the receive times of
    :func:`drop_inputs`): the rotor speed with the contact force, or with the rotor position for a node with
    ``contact_source = position``."""
    from bearing_ros.monitor import Events
    inputs = drop_inputs(result, plane, rate_hz)
    if contact_source == 'force':
        return inputs.events()
    index = publish_indices(result, rate_hz)
    s = result.samples
    return Events.merge((), (), (), (), inputs.speed_t, inputs.speed, inputs.force_t, inputs.force_stamp,
                        s['position_x_m'][index, plane], s['position_y_m'][index, plane])


def _rows(payloads: list[bytes]) -> np.ndarray:
    return np.frombuffer(b''.join(payloads), np.uint8).reshape(len(payloads), -1)


def node_metadata(result: DropResult, plane: int) -> dict[str, str]:
    """The ``bearing_ros`` metadata of plane ``plane``'s namespace: what a node there would record of itself."""
    bearing = result.bearings[plane]
    namespace = PLANE_NAMESPACES[plane]
    settings = NodeSettings().replace(rotor_radius=bearing.rotor_radius_m)
    return {'format': 'bearing_ros recording 1', 'node': T.resolve(namespace, 'bearing_node'),
            'namespace': namespace, 'bearing': json.dumps(bearing.to_mapping(), sort_keys=True),
            'settings': json.dumps(dataclasses.asdict(settings), sort_keys=True),
            'rotor': json.dumps(result.rotor.to_mapping(), sort_keys=True),
            'source': 'bearing-model drop: the rotor drop simulator (bearing_ros.rotor), no DDS'}


def write_drop_bag(result: DropResult, bag_dir: str | Path, rate_hz: float = DEFAULT_RATE_HZ) -> Path:
    """The drop as a rosbag2 bag directory ``bag_dir`` (``<name>_0.mcap`` and ``metadata.yaml``); returns the
    directory. Inputs and truth at ``rate_hz`` (at most the sample rate)."""
    if not (math.isfinite(rate_hz) and 0.0 < rate_hz <= 1.0 / result.options.sample_period_s + 1e-9):
        raise ValueError(f'rate_hz = {rate_hz!r}: allowed (0, {1.0 / result.options.sample_period_s:g}] Hz '
                         '(the drop\'s sample rate)')
    bag_dir = Path(bag_dir)
    bag_dir.mkdir(parents=True, exist_ok=True)
    path = bag_dir / f'{bag_dir.name}_0.mcap'
    s = result.samples
    index = publish_indices(result, rate_hz)
    writer = McapWriter(path, exclusive=False, background=False, fsync_on_close=False)
    offered = [qos.profile(reliability='reliable')]
    for plane, namespace in enumerate(PLANE_NAMESPACES):
        writer.add_metadata('bearing_ros', node_metadata(result, plane))
        frame = f'{PLANES[plane]}_bearing'
        inputs = drop_inputs(result, plane, rate_hz)
        stamps, logs, fx, fy = inputs.force_stamp, inputs.force_t, inputs.fx, inputs.fy
        px, py = s['position_x_m'][index, plane], s['position_y_m'][index, plane]
        topic = writer.add_topic(T.resolve(namespace, T.ROTOR_POSITION), T.POINT_STAMPED, offered)
        writer.write_batch(topic, logs, stamps, _rows([cdr.point_stamped(int(t), float(x), float(y), 0.0, frame)
                                                       for t, x, y in zip(stamps, px, py)]))
        topic = writer.add_topic(T.resolve(namespace, T.CONTACT_FORCE), T.WRENCH_STAMPED, offered)
        writer.write_batch(topic, logs, stamps, _rows([cdr.wrench_stamped(int(t), float(x), float(y), frame_id=frame)
                                                       for t, x, y in zip(stamps, fx, fy)]))
        topic = writer.add_topic(T.resolve(namespace, T.ROTOR_SPEED), T.FLOAT64, offered)
        writer.write_batch(topic, logs, None, _rows([cdr.float64(float(v)) for v in inputs.speed]))
        for name, column in TRUTH_TOPICS.items():
            topic = writer.add_topic(truth_topic(plane, name), T.FLOAT64, offered)
            writer.write_batch(topic, logs, None, _rows([cdr.float64(float(v)) for v in s[column][index, plane]]))
        topic = writer.add_topic(truth_topic(plane, 'temperature_inner_race'), T.FLOAT64, offered)
        writer.write_batch(topic, logs, None,
                           _rows([cdr.float64(float(v)) for v in s['temperature_k'][index, plane, 1]]))
    summary = {k: v for k, v in result.summary().items() if k not in ('wall_time_s', 'realtime_factor')}
    writer.add_metadata('bearing_ros_drop', {'summary': json.dumps(summary, default=_json_default)})
    error = writer.close()
    if error:
        raise OSError(error)
    (bag_dir / 'metadata.yaml').write_text(writer.bag_metadata_file_text())
    return bag_dir


def _json_default(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.bool_):
        return bool(value)
    raise TypeError(f'not JSON: {value!r}')
