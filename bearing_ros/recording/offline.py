"""``bearing_replay --offline``: re-simulate a recording without DDS and write what the model says (ROS-free).

``replay_offline(path, out_dir, bearing=None)`` reads the recorded inputs (``rotor/contact_force``,
``rotor/speed`` under any namespace) of a ``.mcap`` file or a rosbag2 bag directory, takes the bearing and the node
settings from the recording's ``bearing_ros`` metadata (bearing A and the node defaults for a recording made by
something else), or the bearing from ``bearing`` (A-D or a params file), re-simulates them
(:mod:`.resim`) and writes into ``out_dir``:

- ``<name>.mcap``: the recorded inputs and the re-simulated outputs on the node's topics, written by the same
  writer as the live recorder (so it replays, and opens in Foxglove, like a live recording);
- ``summary.json``: messages_replayed, duration, final_race_speed, reached_sync, stall_speed, whirl_risk_seconds,
  peak_heat_rate, heat_energy, the model's validity (``outside_validity_seconds``, ``first_invalid_reason``,
  ``first_invalid_time`` s after the start, ``final_validity``), and more (bearing, truncation, time to sync, the
  recorded values for comparison);
- ``<name>.png``: recorded and re-simulated race speed, heat rate and whirl risk over time.
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import queue
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from bearing_ros.monitor import status_name
from bearing_ros.monitor.touchdown import event_status

from . import cdr, topics as T
from .mcap_format import byte_fields
from .mcap_reader import Recording, RecordingError, open_recording
from .mcap_writer import McapWriter
from .resim import Inputs, Outputs, Resimulator


def _stamped_rows(template: cdr.Template, t_ns: np.ndarray) -> np.ndarray:
    """``len(t_ns)`` copies of ``template`` as rows of a 2-D uint8 array, each with its header stamp."""
    n = len(t_ns)
    block = np.tile(np.frombuffer(template.data, np.uint8), (n, 1))
    sec, nsec = np.divmod(t_ns, 1_000_000_000)
    stamp = byte_fields(block, {'sec': (template.stamp, '<i4'), 'nsec': (template.stamp + 4, '<u4')})
    stamp['sec'] = sec
    stamp['nsec'] = nsec
    return block


def _set_doubles(block: np.ndarray, template: cdr.Template, name: str, *columns: np.ndarray) -> None:
    """Field ``name`` of every row of ``block`` from ``columns`` (one per double of the field)."""
    offset, count = template.fields[name]
    values = byte_fields(block, {f'v{k}': (offset + 8 * k, '<f8') for k in range(count)})
    for k, column in enumerate(columns):
        values[f'v{k}'] = column


def _float64_rows(values: np.ndarray) -> np.ndarray:
    """std_msgs/Float64 payloads (the non-finite values as 0, as the node publishes them)."""
    block = np.empty((len(values), 12), np.uint8)
    block[:, :4] = np.frombuffer(cdr.LE, np.uint8)
    byte_fields(block, {'data': (4, '<f8')})['data'] = np.nan_to_num(values)
    return block


def recorded_inputs(rec: Recording, namespace: str | None = None) -> tuple[Inputs, str]:
    """The inputs of the bearing in ``namespace`` (the only one when None, :meth:`Recording.bearing`) and that
    namespace; RecordingError if the recording has no such bearing, several and no choice, or no input message."""
    b = rec.bearing(namespace)
    empty_t, empty = np.zeros(0, np.int64), np.zeros(0)
    force = (empty_t, empty_t, empty, empty)
    if b.force_topic is not None:
        m = rec.messages(b.force_topic)
        stamp, fx, fy = m.wrench_force()
        force = (m.log_ns, stamp, fx, fy)
    position = (empty_t, empty_t, empty, empty)
    if b.position_topic is not None:
        m = rec.messages(b.position_topic)
        stamp, px, py = m.point_xy()
        position = (m.log_ns, stamp, px, py)
    m = rec.messages(b.speed_topic)
    inputs = Inputs(*force, m.log_ns, m.float64(), *position)
    if inputs.count == 0:
        what = 'is truncated before its first complete chunk' if rec.truncated else 'has no input messages'
        raise RecordingError(f'{rec.path} {what} (topics {", ".join(b.input_topics)})')
    return inputs, b.namespace


def recorded_setup(rec: Recording, bearing: str | None = None, namespace: str | None = None):
    """(BearingParameters, NodeSettings, recorded bearing name) for the re-simulation of the bearing in
    ``namespace`` (the only one when None): from its ``bearing_ros`` record (:meth:`Recording.bearing_metadata`),
    the bearing replaced by ``bearing`` (A-D or a params file) when given; bearing A and the node defaults without
    a record."""
    from bearing_ros.model.parameters import PRESET_VALUES, BearingParameters, preset, resolve_bearing
    from bearing_ros.monitor import NodeSettings

    meta = rec.bearing_metadata(rec.bearing(namespace).namespace)
    recorded = None
    if 'bearing' in meta:
        try:
            values = json.loads(meta['bearing'])
            name = str(values.get('name', 'A'))
            base = preset(name) if name.upper() in PRESET_VALUES else preset('A')
            recorded = BearingParameters.from_mapping(values, base=base)
        except Exception:  # noqa: BLE001 - a recording from another version: fall back to the defaults
            recorded = None
    params = resolve_bearing(bearing) if bearing else (recorded or preset('A'))
    settings = NodeSettings()
    if 'settings' in meta:
        try:
            values = json.loads(meta['settings'])
            known = {f.name for f in dataclasses.fields(NodeSettings)}
            settings = settings.replace(**{k: v for k, v in values.items() if k in known})
        except Exception:  # noqa: BLE001
            settings = NodeSettings()
    else:
        settings = settings.replace(rotor_radius=params.rotor_radius_m)
    if settings.rotor_radius >= params.bore_radius_m:
        settings = settings.replace(rotor_radius=params.rotor_radius_m)
    return params, settings, (recorded.name if recorded is not None else None)


#: the node's outputs that the summary compares with the re-simulation: (summary key, topic, type)
COMPARED_OUTPUTS = (('race_speed', T.RACE_SPEED, T.FLOAT64), ('heat_rate', T.HEAT_RATE, T.FLOAT64),
                    ('whirl_risk', T.WHIRL_RISK, T.BOOL))


def recorded_outputs(rec: Recording, namespace: str | None = None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Recorded race speed, heat rate and whirl risk (time ns, values) of the bearing in ``namespace`` (the only
    one when None), where the recording has them."""
    b = rec.bearing(namespace)
    out = {}
    for key, topic, type_name in COMPARED_OUTPUTS:
        name = b.topic(topic)
        if name not in rec.topics or rec.topics[name].type_name != type_name:
            continue
        m = rec.messages(name)
        if len(m):
            out[key] = (m.log_ns, m.bool_().astype(float) if type_name == T.BOOL else m.float64())
    return out


def _output_writer(path: Path, ns: str, params, settings, source_meta: dict[str, str],
                   compress_workers: int = 0) -> McapWriter:
    meta = {'format': 'bearing_ros recording 1', 'source': 'bearing_replay --offline', 'node': '(offline)',
            'namespace': ns, 'bearing': json.dumps(params.to_mapping(), sort_keys=True),
            'settings': json.dumps(dataclasses.asdict(settings), sort_keys=True), **source_meta}
    # an offline result can be made again: no fsync (it is the node's recordings that must survive a crash)
    w = McapWriter(path, exclusive=False, background=False, chunk_size=1 << 20, compression_level=1,
                   metadata={'bearing_ros': meta}, fsync_on_close=False, compress_workers=compress_workers)
    if w.error:
        raise RecordingError(w.error)
    return w


def _write_recorded_inputs(w: McapWriter, rec: Recording, ns: str) -> None:
    """The recorded input topics of the bearing in ``ns``, as recorded (their QoS, type hash, times and CDR
    bytes)."""
    from .qos import parse_qos_yaml
    for name in rec.bearing(ns).input_topics:
        info = rec.topics[name]
        try:
            profiles = parse_qos_yaml(info.offered_qos_profiles)
        except Exception:  # noqa: BLE001
            profiles = []
        topic = w.add_topic(name, info.type_name, profiles, info.type_hash or None)
        m = rec.messages(name)
        block = m.payload_block()
        w.write_batch(topic, m.log_ns, m.publish_ns, block if block is not None else m.payloads())


def _write_thermal_outputs(w: McapWriter, handles: dict, outputs: Outputs) -> None:
    """The temperatures (sensor_msgs/Temperature, degrees Celsius) and the internal clearance (Float64, m) of the
    rows where the node published them (at most publish_rate a second)."""
    rows = np.flatnonzero(outputs.thermal)
    t = outputs.t[rows]
    n = len(t)
    if not n:
        return
    for rel, kelvin in zip(T.TEMPERATURES, outputs.temperatures_k):
        block = _stamped_rows(cdr.TEMPERATURE_TEMPLATE, t)
        _set_doubles(block, cdr.TEMPERATURE_TEMPLATE, 'temperature', kelvin[rows] - 273.15)
        w.write_batch(handles[rel], t, t, block)
    w.write_batch(handles[T.INTERNAL_CLEARANCE], t, None, _float64_rows(outputs.internal_clearance[rows]))
    block = np.zeros((n, 8), np.uint8)
    block[:, :4] = np.frombuffer(cdr.LE, np.uint8)
    block[:, 4] = outputs.whirl_detected[rows].astype(np.uint8)
    w.write_batch(handles[T.WHIRL_DETECTED], t, None, block)


def _add_output_topics(w: McapWriter, ns: str) -> tuple[dict, Any]:
    """The node's output topics and /diagnostics in ``w``: ({relative name: topic}, the /diagnostics topic)."""
    from .qos import profile
    offered = [profile(reliability='reliable')]
    handles = {rel: w.add_topic(T.resolve(ns, rel), type_name, offered) for rel, type_name in T.OUTPUTS.items()}
    return handles, w.add_topic(T.DIAGNOSTICS, T.DIAGNOSTIC_ARRAY, offered)


def _write_output_rows(w: McapWriter, handles: dict, outputs: Outputs) -> None:
    """The re-simulated output rows on the node's topics (CDR built with numpy, one batch per topic)."""
    t = outputs.t
    n = len(t)
    if not n:
        return
    js = _stamped_rows(cdr.STATE_TEMPLATE, t)
    _set_doubles(js, cdr.STATE_TEMPLATE, 'position', outputs.race_angle, outputs.cage_angle)
    _set_doubles(js, cdr.STATE_TEMPLATE, 'velocity', outputs.race_speed, outputs.cage_speed)
    _set_doubles(js, cdr.STATE_TEMPLATE, 'effort', outputs.net_torque, np.zeros(n))
    w.write_batch(handles[T.STATE], t, t, js)
    for rel, values in ((T.RACE_SPEED, outputs.race_speed), (T.HEAT_RATE, outputs.heat_rate),
                        (T.CONTACT_HEAT_RATE, outputs.contact_heat_rate)):
        w.write_batch(handles[rel], t, None, _float64_rows(values))
    block = np.zeros((n, 8), np.uint8)
    block[:, :4] = np.frombuffer(cdr.LE, np.uint8)
    block[:, 4] = outputs.whirl_risk.astype(np.uint8)
    w.write_batch(handles[T.WHIRL_RISK], t, None, block)
    _write_thermal_outputs(w, handles, outputs)


def _write_events_and_diagnostics(w: McapWriter, handles: dict, diag_topic, outputs: Outputs, params) -> None:
    """The touchdown events (DiagnosticStatus) and /diagnostics of the re-simulation."""
    for t_event, event in outputs.touchdown_events:
        w.write(handles[T.TOUCHDOWN_EVENTS], cdr.diagnostic_status(*event_status(event)), t_event, t_event)
    valid = None
    for td, _, _, values in outputs.diagnostics:         # bearing/model_valid: at the first and every change
        now = values.get('model_validity', 'valid') == 'valid'
        if now != valid:
            w.write(handles[T.MODEL_VALID], cdr.bool_(now), td, td)
            valid = now
    name = status_name('bearing_node')
    for td, level, message, values in outputs.diagnostics:
        w.write(diag_topic, cdr.diagnostic_array(td, [(level, name, message, params.name, list(values.items()))]),
                td, td)


def _write_model_outputs(w: McapWriter, ns: str, outputs: Outputs, params) -> None:
    """The re-simulated outputs on the node's topics and /diagnostics."""
    handles, diag_topic = _add_output_topics(w, ns)
    _write_output_rows(w, handles, outputs)
    _write_events_and_diagnostics(w, handles, diag_topic, outputs, params)


class _StreamWriter:
    """A thread that writes the recorded inputs, then each slice of output rows handed to :meth:`put` while the
    re-simulation runs on (the compiled loop drops the GIL): only the last slice, the events and /diagnostics are
    left to write when the simulation ends."""

    def __init__(self, w: McapWriter, rec: Recording, ns: str):
        self.w = w
        self.namespace = ns
        self.handles, self.diag_topic = _add_output_topics(w, ns)
        self.inputs_wall_time_s = 0.0
        self.rows_wall_time_s = 0.0
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, args=(rec,), name='resim-writer', daemon=True)
        self._thread.start()

    def put(self, outputs: Outputs) -> None:
        self._queue.put(outputs)

    def _run(self, rec: Recording) -> None:
        try:
            t = time.perf_counter()
            _write_recorded_inputs(self.w, rec, self.namespace)
            self.inputs_wall_time_s = time.perf_counter() - t
            while (outputs := self._queue.get()) is not None:
                t = time.perf_counter()
                _write_output_rows(self.w, self.handles, outputs)
                self.rows_wall_time_s += time.perf_counter() - t
        except BaseException as exc:  # noqa: BLE001 (re-raised in finish)
            self.error = exc
            while self._queue.get() is not None:      # drain: the simulation goes on putting
                pass

    def close(self) -> None:
        """Wait for the writes handed over so far (what failed stays in :attr:`error`)."""
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join()

    def finish(self) -> None:
        """:meth:`close`, then raise what failed in the thread."""
        self.close()
        if self.error is not None:
            raise self.error


def _close(w: McapWriter) -> int:
    error = w.close()
    if error:
        raise RecordingError(error)
    return w.message_count


def write_outputs(path: Path, rec: Recording, ns: str, outputs: Outputs, params, settings,
                  source_meta: dict[str, str]) -> int:
    """The re-simulation as an MCAP recording: the recorded inputs (as recorded) and the model's outputs.
    Returns the number of messages written."""
    w = _output_writer(path, ns, params, settings, source_meta)
    try:
        _write_recorded_inputs(w, rec, ns)
        _write_model_outputs(w, ns, outputs, params)
    finally:
        count = _close(w)
    return count


#: threads that compress the output chunks (zstd releases the GIL)
COMPRESS_WORKERS = max(1, min(2, os.cpu_count() or 1))


def plot(path: Path, outputs: Outputs, recorded: dict, t0_ns: int, title: str, labels: tuple[str, str]) -> None:
    """PNG: race speed (with the sync speed), heat rate and whirl risk, recorded beside re-simulated, and the
    re-simulated temperatures of the journal, races and balls."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    def thin(t, v, n=4000):
        step = max(len(t) // n, 1)
        return (t[::step] - t0_ns) * 1e-9, v[::step]

    fig, axes = plt.subplots(4, 1, figsize=(9, 9.5), sharex=True)
    rec_label, sim_label = labels
    for ax, key, values, ylabel in ((axes[0], 'race_speed', outputs.race_speed, 'race speed [rad/s]'),
                                    (axes[1], 'heat_rate', outputs.heat_rate, 'heat rate [W]'),
                                    (axes[2], 'whirl_risk', outputs.whirl_risk.astype(float), 'whirl risk')):
        if key in recorded:
            tr, vr = thin(*recorded[key])
            ax.plot(tr, vr, color='0.55', lw=2.2, label=rec_label, drawstyle='steps-post' if key == 'whirl_risk'
                    else 'default')
        ts, vs = thin(outputs.t, values)
        ax.plot(ts, vs, color='tab:red', lw=1.0, label=sim_label, drawstyle='steps-post' if key == 'whirl_risk'
                else 'default')
        if key == 'race_speed':
            ts, vsync = thin(outputs.t, outputs.sync_speed)
            ax.plot(ts, vsync, color='tab:blue', lw=0.8, ls='--', label='sync speed')
        if key == 'whirl_risk':
            ax.set_yticks([0, 1])
            ax.set_yticklabels(['no', 'yes'])
            ax.set_ylim(-0.15, 1.15)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    for kelvin, label in zip(outputs.temperatures_k, ('journal', 'inner race', 'balls', 'outer race')):
        ts, vs = thin(outputs.t, kelvin - 273.15)
        axes[3].plot(ts, vs, lw=1.1, label=label)
    axes[3].set_ylabel('temperature [°C]')
    axes[3].legend(loc='best', fontsize=8)
    axes[3].grid(alpha=0.3)
    axes[0].legend(loc='best', fontsize=8)
    axes[-1].set_xlabel('time since the first input [s]')
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


class ProgressBar:
    """A one-line stderr bar: ``[######----]  60%  6.0/10.0 s of recording``."""

    def __init__(self, total_s: float, stream=None, width: int = 30):
        self.total_s = total_s
        self.stream = stream or sys.stderr
        self.width = width
        self._last = -1

    def __call__(self, done: int, total: int) -> None:
        pct = int(100 * done / total) if total else 100
        if pct == self._last:
            return
        self._last = pct
        fill = int(self.width * pct / 100)
        self.stream.write(f'\r[{"#" * fill}{"-" * (self.width - fill)}] {pct:3d}%  '
                          f'{self.total_s * pct / 100:.1f}/{self.total_s:.1f} s of recording')
        if done >= total:
            self.stream.write('\n')
        self.stream.flush()


#: a live output shows the model at some moment of the last ANSWER_WINDOW_NS before it was recorded (the node's
#: processing, its rate limit on outputs, its sub-step grid)
ANSWER_WINDOW_NS = 2_000_000


def _difference_within(tr, vr, outputs: Outputs, window_ns: int = ANSWER_WINDOW_NS) -> float | None:
    """Largest distance of a recorded race speed from the re-simulated race speed over the window before it."""
    if not len(tr) or not len(outputs.t):
        return None
    tr = np.asarray(tr, np.int64)
    ts, vs = outputs.t, outputs.race_speed
    inside = (tr >= ts[0] + window_ns) & (tr <= ts[-1])
    if not np.any(inside):
        return None
    tr, vr = tr[inside], np.asarray(vr)[inside]
    a, b = np.interp(tr - window_ns, ts, vs), np.interp(tr, ts, vs)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    return float(np.max(np.maximum(0.0, np.maximum(vr - hi, lo - vr))))


def _finite(x):
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


#: the bearing_ros input suffixes and outputs the offline replay reads (of every namespace)
READ_SUFFIXES = tuple(T.BEARING_INPUTS) + tuple(topic for _, topic, _ in COMPARED_OUTPUTS)


def replay_offline(path: str | Path, out_dir: str | Path, bearing: str | None = None, progress: str = 'auto',
                   plot_png: bool = True, log=None, amap=None,
                   compress_workers: int = COMPRESS_WORKERS, namespace: str | None = None,
                   recording: Recording | None = None, contact_source: str | None = None) -> dict[str, Any]:
    """Re-simulate the bearing in ``namespace`` of ``path`` (the only one when None) into ``out_dir`` (module
    docstring). Returns the summary dict (also summary.json). Raises RecordingError for a recording that cannot be
    replayed (none or several bearings without a choice among them). ``log(line)`` gets the notices.
    ``compress_workers``: threads compressing the output chunks (0: the writing thread itself; the same bytes).
    ``recording``: ``path`` already open (:func:`replay_all` reads a recording once for all its bearings).
    ``contact_source``: the contact input the re-simulated node takes ('force' or 'position'; default: the recorded
    node's, or 'position' for a recording of positions only). A recording without that input raises RecordingError,
    another value ParameterError."""
    from bearing_ros.model.accel_map import build_map

    log = log or (lambda line: print(line, file=sys.stderr))
    wall0 = time.perf_counter()
    path = Path(path)
    rec = recording if recording is not None else open_recording(path, topic_suffixes=READ_SUFFIXES)
    inputs, ns = recorded_inputs(rec, namespace)
    if rec.truncated:
        span = inputs.span_ns()
        log(f'bearing_replay: {path} is truncated (recorder killed?): recovered {rec.total_messages} complete '
            f'messages, {inputs.count} of them inputs ({(span[1] - span[0]) * 1e-9:.2f} s)')
    params, settings, recorded_bearing = recorded_setup(rec, bearing, ns)
    meta = rec.bearing_metadata(ns)
    if 'settings' not in meta and not len(inputs.force_t) and len(inputs.position_t):
        settings = settings.replace(contact_source='position')    # a recording of positions only, by anyone
    if contact_source is not None:
        settings = settings.replace(contact_source=contact_source)      # ParameterError naming it
        if not len(inputs.position_t if contact_source == 'position' else inputs.force_t):
            topic = T.ROTOR_POSITION if contact_source == 'position' else T.CONTACT_FORCE
            raise RecordingError(f'{path}: no {T.resolve(ns, topic)} samples for contact_source {contact_source!r}')
    inputs = inputs.for_contact_source(settings.contact_source)
    t_read = time.perf_counter() - wall0
    t_map = time.perf_counter()
    map_source = 'given' if amap is not None else None
    amap = amap if amap is not None else build_map(params)
    map_source = map_source or amap.source
    sim = Resimulator(amap, settings, recording=str(path), namespace=ns)
    compiled = sim.load_compiled()       # once per process, like the map: not part of the pipeline's time
    t_map = time.perf_counter() - t_map
    span = inputs.span_ns()
    starts = [span[0]]
    own = rec.bearing(ns)
    rng = rec.time_range_ns(own.input_topics + [own.topic(topic) for _, topic, _ in COMPARED_OUTPUTS])
    if rng is not None and meta.get('node', '(offline)') != '(offline)':
        starts.append(rng[0])     # a live recording: the node was already running at its first message
    t0 = min(starts)
    bar = None
    duration = (span[1] - t0) * 1e-9
    if progress == 'always' or (progress == 'auto' and sys.stderr.isatty() and duration >= 60.0):
        bar = ProgressBar(duration)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    name = path.stem if path.is_file() else path.name
    mcap_path = out_dir / f'{name}.mcap'
    if mcap_path.resolve() == path.resolve():
        mcap_path = out_dir / f'{name}_resim.mcap'
    # the simulation runs in this thread (the compiled loop drops the GIL) while a writer thread writes the recorded
    # inputs and then each slice of outputs as it comes; the chunks are compressed by COMPRESS_WORKERS more threads
    t1 = time.perf_counter()
    w = _output_writer(mcap_path, ns, params, settings,
                       {'replayed_from': str(path), 'recorded_bearing': recorded_bearing or 'unknown'},
                       compress_workers=compress_workers)
    writer = None
    try:
        writer = _StreamWriter(w, rec, ns)
        outputs, summary = sim.run(inputs, start_ns=t0, progress=bar, on_outputs=writer.put)
        t2 = time.perf_counter()
        writer.finish()
        _write_events_and_diagnostics(w, writer.handles, writer.diag_topic, outputs, params)
    except BaseException:
        if writer is not None:
            writer.close()
        w.close()
        mcap_path.unlink(missing_ok=True)
        raise
    written = _close(w)
    t_end = time.perf_counter()
    t_write = writer.inputs_wall_time_s + writer.rows_wall_time_s + (t_end - t2)
    t_pipeline = t_read + (t_end - t1)
    recorded = recorded_outputs(rec, ns)
    result: dict[str, Any] = {
        'namespace': ns,
        'messages_replayed': summary.messages_replayed,
        'duration': summary.duration,
        'final_race_speed': summary.final_race_speed,
        'reached_sync': summary.reached_sync,
        'stall_speed': _finite(summary.stall_speed),
        'whirl_risk_seconds': summary.whirl_risk_seconds,
        'peak_heat_rate': summary.peak_heat_rate,
        'heat_energy': summary.heat_energy,
        'bearing': params.name,
        'recorded_bearing': recorded_bearing,
        'final_sync_speed': summary.final_sync_speed,
        'time_to_sync': _finite(summary.time_to_sync),
        'stall_predicted': summary.stall_predicted,
        'contact_seconds': summary.contact_seconds,
        'peak_contact_heat_rate': summary.peak_contact_heat_rate,
        'contact_heat_energy': summary.contact_heat_energy,
        'inputs_rejected': summary.inputs_rejected,
        **{f'peak_{key}': value for key, value in summary.peak_temperatures_k.items()},
        'min_internal_clearance': summary.min_internal_clearance,
        'outside_validity_seconds': summary.outside_validity_seconds,
        'first_invalid_reason': summary.first_invalid_reason,
        'first_invalid_time': summary.first_invalid_time,
        'final_validity': summary.final_validity,
        'events': [event.as_dict() for event in summary.touchdowns],
        'damage': sum(event.damage for event in summary.touchdowns),
        'source': str(path),
        'truncated': rec.truncated,
        'recovered_messages': rec.total_messages if rec.truncated else None,
        'recovered_inputs': inputs.count if rec.truncated else None,
        'output_mcap': str(mcap_path),
        'output_messages': written,
        'output_samples': int(len(outputs.t)),
        'simulation_wall_time_s': summary.wall_time_s,
        'read_wall_time_s': t_read,
        'map_wall_time_s': t_map,
        'map_source': map_source,
        'compiled_loop': compiled,
        'write_wall_time_s': t_write,
        'pipeline_wall_time_s': t_pipeline,
    }
    if 'race_speed' in recorded:
        tr, vr = recorded['race_speed']
        result['recorded_final_race_speed'] = float(vr[-1])
        result['max_race_speed_difference'] = _difference_within(tr, vr, outputs)
    if 'heat_rate' in recorded:
        result['recorded_peak_heat_rate'] = float(np.max(recorded['heat_rate'][1]))
    if 'whirl_risk' in recorded:
        tr, vr = recorded['whirl_risk']
        dt = np.diff(tr, append=tr[-1]) * 1e-9
        result['recorded_whirl_risk_seconds'] = float(np.sum(dt * (vr > 0.5)))
    if plot_png:
        t2 = time.perf_counter()
        png = out_dir / f'{name}.png'
        rec_label = f'recorded (bearing {recorded_bearing})' if recorded_bearing else 'recorded'
        where = f' {ns}' if len(rec.bearings()) > 1 else ''
        plot(png, outputs, recorded, t0, f'{path.name}{where}: recorded vs re-simulated (bearing {params.name})',
             (rec_label, f're-simulated (bearing {params.name})'))
        result['plot'] = str(png)
        result['plot_wall_time_s'] = time.perf_counter() - t2
    result['wall_time_s'] = time.perf_counter() - wall0
    result['realtime_factor'] = summary.duration / t_pipeline if t_pipeline > 0 else None
    (out_dir / 'summary.json').write_text(json.dumps(result, indent=2, sort_keys=True) + '\n')
    return result


#: the summary fields :func:`replay_all`'s index repeats for each bearing
INDEX_FIELDS = ('bearing', 'recorded_bearing', 'messages_replayed', 'duration', 'final_race_speed', 'reached_sync',
                'stall_speed', 'whirl_risk_seconds', 'peak_heat_rate', 'heat_energy', 'damage', 'truncated')


def replay_all(path: str | Path, out_dir: str | Path, log=None, **options) -> dict[str, Any]:
    """Re-simulate every bearing of ``path`` (:meth:`Recording.bearings`), each into ``out_dir/<namespace>/``
    (:func:`~.topics.namespace_dir`) with its own summary.json, outputs and PNG, as :func:`replay_offline` (with
    ``options``) does one; the recording is read once. Writes and returns the index ``out_dir/index.json``:
    ``source`` and ``bearings``, one entry per bearing (``namespace``, ``dir``, ``summary``: the path of its
    summary.json relative to ``out_dir``, and the :data:`INDEX_FIELDS` of its summary). RecordingError for a
    recording without a bearing."""
    path, out_dir = Path(path), Path(out_dir)
    rec = open_recording(path, topic_suffixes=READ_SUFFIXES)
    found = rec.bearings()
    if not found:
        rec.bearing(None)                  # raises the one-line reason
    entries = []
    for b in found:
        sub = T.namespace_dir(b.namespace)
        summary = replay_offline(path, out_dir / sub, log=log, namespace=b.namespace, recording=rec, **options)
        entries.append({'namespace': b.namespace, 'dir': sub, 'summary': f'{sub}/summary.json',
                        **{k: summary.get(k) for k in INDEX_FIELDS}})
    index = {'source': str(path), 'bearings': entries}
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / 'index.json').write_text(json.dumps(index, indent=2, sort_keys=True) + '\n')
    return index
