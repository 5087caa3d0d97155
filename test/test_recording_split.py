"""Recordings split into parts, a disk budget that deletes touchdown parts last, the bags of killed recorders made
readable, and the idle modes (issue 13 item 7); the part size window, the budget end to end and a full disk
(issue 26).

Most tests drive the recorder's policy (bearing_ros.recording.recorder.Recorder) without ROS, on a recording clock
the test sets (``clock_ns``): the recorded time runs as the test says, so a 35 s run takes well under a second and
nothing depends on wall-clock time. Over real DDS: the parameters of bearing_node's recorder, the ratio of decimated
to full-rate recording (two nodes, one per setting, taking the same input at once), the budget deleting touchdown
parts by itself with the life log marking their events, and a full disk (a small tmpfs of the node's own).
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml

from ros_helpers import wait_for

REPO = Path(__file__).resolve().parents[1]
S = 1_000_000_000
T0 = 1_797_000_000 * S


class Fake:
    """A recorder fed as the node feeds it (inputs and an output per sample, /diagnostics, the contact state), on a
    clock the test sets; no ROS."""

    def __init__(self, log_dir: Path, name='rec', flush_period_s: float = 0.5, **settings):
        from bearing_ros.recording import cdr, topics as T
        from bearing_ros.recording.recorder import Recorder

        self.now = T0
        self.logged: list[tuple[str, str]] = []
        self.rec = Recorder({'log_dir': str(log_dir), **settings}, metadata=lambda: {
            'format': 'bearing_ros recording 1', 'node': f'/{name}', 'namespace': '/'}, clock_ns=lambda: self.now,
            log=lambda message, level: self.logged.append((level, message)), flush_period_s=flush_period_s)
        if self.rec.setting('record'):
            self.rec.start()
        self.out = self.rec.add_topic('/bearing/race_speed', T.FLOAT64)
        self.diag = self.rec.add_topic(T.DIAGNOSTICS, T.DIAGNOSTIC_ARRAY, has_header=True)
        self.force = self.rec.add_topic('/rotor/contact_force', T.WRENCH_STAMPED, has_header=True)
        self.speed = self.rec.add_topic('/rotor/speed', T.FLOAT64)
        self.cdr = cdr
        self.sent = 0

    def step(self, dt_ns: int, contact: bool = False, diagnostics: bool = False) -> None:
        """One input sample (force and speed), one output, the contact state; at the recorder's clock."""
        self.now += dt_ns
        rec, cdr = self.rec, self.cdr
        recording = rec.recording
        rec.record(self.force, cdr.wrench_stamped(self.now, 1000.0 if contact else 0.0, 0.0), self.now, self.now)
        rec.record(self.speed, cdr.float64(3000.0), self.now, self.now)
        rec.record(self.out, cdr.float64(float(self.sent)))
        n = 3
        if diagnostics:
            rec.record(self.diag, cdr.diagnostic_array(self.now, []), None, self.now)
            n += 1
        self.sent += n if recording else 0
        rec.note_contact(contact)

    def run(self, seconds: float, rate_hz: float = 100.0, contact=lambda t: False, diag_hz: float = 1.0) -> None:
        n = int(round(seconds * rate_hz))
        every = max(int(round(rate_hz / diag_hz)), 1)
        start = self.now
        for k in range(n):
            self.step(int(S / rate_hz), contact((self.now - start) / S), diagnostics=k % every == 0)

    def close(self) -> None:
        self.rec.close()


def _check_part(path: Path) -> int:
    """A complete, readable MCAP on its own (CRCs of the chunks and of the data section, summary, the bearing_ros
    record): its message count."""
    from mcap.reader import make_reader
    from mcap.stream_reader import StreamReader
    from bearing_ros.recording.mcap_reader import open_recording
    rec = open_recording(path)
    assert not rec.truncated and 'bearing_ros' in rec.metadata, path
    with open(path, 'rb') as f:
        reader = make_reader(f, validate_crcs=True)
        count = sum(1 for _ in reader.iter_messages())
        assert reader.get_summary().statistics.message_count == count == rec.total_messages
    with open(path, 'rb') as f:
        assert sum(1 for _ in StreamReader(f, validate_crcs=True).records) > count
    return count


def test_a_35_s_run_split_every_10_s_gives_4_readable_parts(tmp_path):
    """max_file_duration 10 s, 35 s recorded: parts _0 to _3 (10, 10, 10, 5 s), each a complete MCAP with its own
    metadata, metadata.yaml lists all four; the bag reads in order with bearing_ros's reader and with rosbags."""
    from rosbags.rosbag2 import Reader
    from bearing_ros.recording.mcap_reader import open_recording

    fake = Fake(tmp_path / 'runs', max_file_duration=10.0)
    try:
        fake.run(35.0)
    finally:
        fake.close()
    bag = fake.rec.bag_dir
    names = [f'{bag.name}_{k}.mcap' for k in range(4)]
    assert sorted(p.name for p in bag.glob('*.mcap')) == sorted(names)
    assert [p.name for p in fake.rec.files] == names
    counts = [_check_part(bag / n) for n in names]
    assert sum(counts) == fake.sent
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['relative_file_paths'] == names
    assert [f['path'] for f in info['files']] == names
    assert [f['message_count'] for f in info['files']] == counts and info['message_count'] == fake.sent
    durations = [f['duration']['nanoseconds'] / S for f in info['files']]
    assert all(d < 10.0 for d in durations) and durations[-1] < 5.0
    starts = [f['starting_time']['nanoseconds_since_epoch'] for f in info['files']]
    assert starts == sorted(starts) and starts[1] - starts[0] == 10 * S
    rec = open_recording(bag)
    speed = rec.messages('/rotor/speed')
    assert len(speed) == 3500 and (speed.log_ns[1:] > speed.log_ns[:-1]).all()
    assert [f.path.name for f in rec.files] == names
    with Reader(bag) as reader:
        assert reader.message_count == fake.sent
        assert sum(1 for _ in reader.messages()) == fake.sent
        assert sum(c.msgcount for c in reader.connections if c.topic == '/rotor/speed') == 3500


def test_parts_sort_by_number_and_split_by_size(tmp_path):
    """max_file_size: a new part once the file has that many bytes on disk, so a part exceeds it by one chunk at
    most (docs/recording.md): no chunk of a part starts at or past max_file_size, and each part but the last has
    reached it by the end of its last chunk (its message indexes); a bag of 11+ parts reads _10 after _9. The
    chunks here are the test's (a flush every 0.1 s of recording, about 7.5 KB; the writer's own period an
    hour)."""
    from bearing_ros.recording.mcap_format import OP_CHUNK, OP_MESSAGE_INDEX
    from bearing_ros.recording.mcap_reader import bag_files, open_recording

    limit = 65536
    fake = Fake(tmp_path / 'runs', flush_period_s=3600.0, max_file_size=limit)
    try:
        for _ in range(600):
            fake.run(0.1, rate_hz=1000.0)
            fake.rec.flush()                  # a chunk of 0.1 s: the size counts what is on disk
    finally:
        fake.close()
    bag = fake.rec.bag_dir
    parts = bag_files(bag)
    assert len(parts) >= 11
    (bag / 'metadata.yaml').rename(bag / 'metadata.saved')          # without metadata.yaml: by part number
    assert [int(p.stem.rsplit('_', 1)[1]) for p in bag_files(bag)] == list(range(len(parts)))
    (bag / 'metadata.saved').rename(bag / 'metadata.yaml')
    chunk_sizes = []
    for k, part in enumerate(parts):
        records = _records(part)
        chunks = [(off, n) for op, off, n in records if op == OP_CHUNK]
        last = chunks[-1][0]
        indexes_end = max(off + n for op, off, n in records if op == OP_MESSAGE_INDEX and off > last)
        assert all(off < limit for off, _ in chunks), (part.name, chunks)       # never written past the limit
        if k < len(parts) - 1:
            assert indexes_end >= limit, part.name                             # split once it got there
        assert len(chunks) >= 5, part.name
        chunk_sizes.append(indexes_end - last)         # the one chunk that crossed the limit, with its indexes
    assert max(chunk_sizes) < limit // 4
    assert sum(_check_part(p) for p in parts) == fake.sent == open_recording(bag).total_messages


def test_idle_modes_and_the_pre_trigger_ring(tmp_path):
    """record_idle none: only /diagnostics while idle, then the pre_trigger_time before the touchdown at full rate
    (written in time order when the contact starts) and the touchdown itself; decimated: one message in
    idle_decimation of each topic while idle."""
    from bearing_ros.recording.mcap_reader import open_recording

    def contact(t):
        return 5.0 <= t < 6.0

    runs = {}
    for mode in ('full', 'decimated', 'none'):
        fake = Fake(tmp_path / mode, name=f'rec_{mode}', record_idle=mode, idle_decimation=10,
                    pre_trigger_time=1.5)
        try:
            fake.run(10.0, contact=contact)
        finally:
            fake.close()
        runs[mode] = (fake, open_recording(fake.rec.bag_dir))
    full = runs['full'][1].messages('/rotor/speed').log_ns
    assert len(full) == 1000
    touchdown_start = T0 + 501 * S // 100            # the first sample with contact (t = 5.0 s after the start)
    for mode in ('decimated', 'none'):
        fake, rec = runs[mode]
        log = rec.messages('/rotor/speed').log_ns
        assert (log[1:] > log[:-1]).all()
        window = full[(full >= touchdown_start - int(1.5 * S)) & (full <= touchdown_start + S)]
        assert set(window.tolist()) <= set(log.tolist())          # pre-trigger + touchdown at full rate
        idle = log[(log < touchdown_start - int(1.5 * S)) | (log > touchdown_start + S)]
        if mode == 'none':
            assert len(idle) == 0
        else:
            idle_full = len(full) - len(window)
            assert idle_full // 10 - 2 <= len(idle) <= idle_full // 10 + 2
        assert len(rec.messages('/diagnostics')) == len(runs['full'][1].messages('/diagnostics')) == 10
        assert fake.rec.idle_skipped > 0
        # the forces of the pre-trigger seconds are the zero forces sent then, in order
        stamps, fx, _ = rec.messages('/rotor/contact_force').wrench_force()
        assert (stamps[1:] > stamps[:-1]).all()
    info = yaml.safe_load((runs['none'][0].rec.bag_dir / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    custom = {k: str(v).lower() for k, v in info['custom_data'].items()}
    assert custom['bearing_ros.contact'] == 'true' and custom['bearing_ros.touchdowns'] == '1'


def _check_bag(bag: Path) -> None:
    """metadata.yaml lists the bag's files and their messages; our reader and rosbags read them all."""
    from rosbags.rosbag2 import Reader
    from bearing_ros.recording.mcap_reader import open_recording
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    files = sorted(p.name for p in bag.glob('*.mcap'))
    assert sorted(info['relative_file_paths']) == files == sorted(f['path'] for f in info['files'])
    total = sum(_check_part(bag / f) for f in files)
    assert info['message_count'] == total == open_recording(bag).total_messages
    with Reader(bag) as reader:
        assert reader.message_count == total == sum(1 for _ in reader.messages())
        assert sum(c.msgcount for c in reader.connections) == total


def test_idle_chunks_are_closed_every_5_s_and_a_touchdown_every_flush_period(tmp_path):
    """record_idle decimated: the writer closes a chunk every IDLE_FLUSH_PERIOD_S while idle, every flush period (the
    node's 0.5 s) from the moment a contact starts, and again every 5 s once it has ended; 'full' never waits."""
    from bearing_ros.recording.recorder_settings import IDLE_FLUSH_PERIOD_S

    fake = Fake(tmp_path / 'runs', record_idle='decimated')
    try:
        periods = [fake.rec.writer.flush_period_s]
        fake.step(S // 100, contact=True)
        periods.append(fake.rec.writer.flush_period_s)
        fake.step(S // 100, contact=False)
        periods.append(fake.rec.writer.flush_period_s)
        fake.rec.apply({'record_idle': 'full'})
        periods.append(fake.rec.writer.flush_period_s)
    finally:
        fake.close()
    assert IDLE_FLUSH_PERIOD_S == 5.0 and periods == [5.0, 0.5, 5.0, 0.5]


def test_budget_deletes_idle_parts_first_then_the_oldest_touchdown_part(tmp_path):
    """max_log_bytes, across the runs in log_dir: the oldest closed parts with no touchdown go first; when none is
    left and log_dir is still over, the oldest closed part with a touchdown (a WARN, counted in /diagnostics);
    the part being written never. metadata.yaml is rewritten for a bag that lost a part."""
    log_dir = tmp_path / 'runs'
    # an earlier run: 4 parts of 2 s, touchdowns in the second and the third
    old = Fake(log_dir, name='old', max_file_duration=2.0)
    try:
        old.run(8.0, contact=lambda t: 2.5 <= t < 3.0 or 4.5 <= t < 5.0)
    finally:
        old.close()
    ob = old.rec.bag_dir
    old_info = yaml.safe_load((ob / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert [p['contact'] for p in json.loads(old_info['custom_data']['bearing_ros.parts'])] == [False, True, True,
                                                                                                False]
    # this run: parts of 2 s, a touchdown in the third, the fourth being written
    new = Fake(log_dir, name='new', max_file_duration=2.0)
    new.now += 100 * S                                               # recorded after the earlier run
    logged = new.logged
    try:
        new.run(7.0, contact=lambda t: 4.5 <= t < 5.0)
        new.rec.join_closers()
        new.rec.flush()                       # nothing more is written: the part being written keeps its size
        nb = new.rec.bag_dir

        def part(bag, k):
            return bag / f'{bag.name}_{k}.mcap'
        size = {p: p.stat().st_size for p in log_dir.glob('bearing_*/*.mcap')}
        assert part(nb, 3) in size and new.rec.writer.file_size == size[part(nb, 3)]
        idle = [part(ob, 0), part(ob, 3), part(nb, 0), part(nb, 1)]
        # a budget that the idle parts and the oldest touchdown part just make
        budget = sum(size.values()) - sum(size[p] for p in idle) - size[part(ob, 1)]
        new.rec.apply({'max_log_bytes': budget})
        new.rec.enforce_budget()         # (the change started one in the background too: either does the work)
        assert new.rec.deleted == idle + [part(ob, 1)]
        assert [level for level, m in logged if 'recording budget: deleted' in m] == ['info'] * 4 + ['warn']
        warning = next(m for level, m in logged if level == 'warn')
        assert str(part(ob, 1)) in warning and '1 touchdown' in warning and 'life log' in warning
        assert new.rec.diagnostic_values()['recording_touchdown_parts_deleted'] == '1'
        problems = new.rec.problems()
        assert len(problems) == 1 and '1 recorded part holding touchdowns deleted' in problems[0]
        assert sorted(ob.glob('*.mcap')) == [part(ob, 2)]
        _check_bag(ob)
        # everything over the budget: the touchdown parts, oldest first; never the part being written
        new.rec.apply({'max_log_bytes': 1})
        new.rec.enforce_budget()
        assert new.rec.deleted[len(idle) + 1:] == [part(ob, 2), part(nb, 2)]
        assert not ob.exists() and sorted(nb.glob('*.mcap')) == [part(nb, 3)]
        assert new.rec.diagnostic_values()['recording_touchdown_parts_deleted'] == '2'
        assert 'over max_log_bytes 1 in the part being written' in new.rec.problems()[0]
        new.rec.apply({'max_log_bytes': 0})
    finally:
        new.close()
    _check_bag(nb)                       # closed: metadata.yaml of the part that is left


def _records(path: Path) -> list[tuple[int, int, int]]:
    """(opcode, offset, length) of the top-level records of an MCAP file."""
    from bearing_ros.recording.mcap_format import RECORD_HEAD
    buf = path.read_bytes()
    out, pos = [], 8
    while pos + 9 <= len(buf) - 8:
        op, n = RECORD_HEAD.unpack_from(buf, pos)
        out.append((op, pos, 9 + n))
        pos += 9 + n
    return out


def test_bags_of_a_killed_recorder_are_finished_and_reindexed(tmp_path):
    """A bag without metadata.yaml whose parts end where a kill leaves them (cleanly after a chunk's indexes, in a
    chunk, in a chunk's message indexes): recover_killed_bags keeps every complete chunk, says which tails were
    truncated, and writes metadata.yaml; rosbags and mcap (CRCs validated) read every message our reader recovers
    from the killed files. A bag being written (its writer's lock) is left alone."""
    from rosbags.rosbag2 import Reader
    from bearing_ros.recording.bag_recovery import recover_killed_bags
    from bearing_ros.recording.retention import LogPart, enforce_log_budget, log_parts
    from bearing_ros.recording.mcap_format import OP_CHUNK, OP_DATA_END, OP_MESSAGE_INDEX
    from bearing_ros.recording.mcap_reader import open_recording
    from bearing_ros.recording.mcap_writer import McapWriter

    fake = Fake(tmp_path / 'made', max_file_duration=2.0)
    try:
        for _ in range(8):
            fake.run(0.75, rate_hz=1000.0)
            fake.rec.flush()                             # several chunks per part, as the flusher makes them
    finally:
        fake.close()
    parts = sorted(fake.rec.bag_dir.glob('*.mcap'))[:3]
    log_dir = tmp_path / 'runs'
    bag = log_dir / fake.rec.bag_dir.name
    bag.mkdir(parents=True)
    cuts = {}
    for k, src in enumerate(parts):                     # where a kill may leave each part
        records = _records(src)
        data_end = next(off for op, off, _ in records if op == OP_DATA_END)
        chunks = [(off, n) for op, off, n in records if op == OP_CHUNK]
        index = [(off, n) for op, off, n in records if op == OP_MESSAGE_INDEX and off > chunks[-1][0]]
        cut = {0: chunks[-1][0] + chunks[-1][1] // 2,           # in the last chunk
               1: index[1][0] + 5,                              # in its second message index
               2: index[-1][0] + index[-1][1]}[k]               # right after its last message index: a clean cut
        assert cut < data_end
        (bag / src.name).write_bytes(src.read_bytes()[:cut])
        cuts[src.name] = cut
    killed = {p.name: open_recording(p) for p in sorted(bag.glob('*.mcap'))}
    assert all(r.truncated for r in killed.values())
    live = McapWriter(log_dir / 'bearing_live' / 'bearing_live_0.mcap')     # another node recording
    logged = []
    try:
        assert recover_killed_bags(log_dir, log=lambda m, level: logged.append((level, m))) == [bag]
        assert not (log_dir / 'bearing_live' / 'metadata.yaml').exists()
        assert not any(p.deletable for p in log_parts(log_dir) if p.path.parent.name == 'bearing_live')
    finally:
        live.close()
    tails = [m for level, m in logged if 'its tail was truncated' in m]
    assert [level for level, m in logged if 'was killed' in m] == ['warn', 'warn', 'info']
    assert parts[0].name in tails[0] and parts[1].name in tails[1] and 'indexes rebuilt' in tails[1]
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['relative_file_paths'] == [p.name for p in parts]
    assert info['custom_data']['bearing_ros.contact'] == 'unknown'
    for name, rec in killed.items():                    # every message the reader recovered, nothing else
        assert _check_part(bag / name) == rec.total_messages > 0
    kept = [rec.total_messages for rec in killed.values()]
    assert [f['message_count'] for f in info['files']] == kept and info['message_count'] == sum(kept)
    with Reader(bag) as reader:
        assert reader.message_count == sum(kept) == sum(1 for _ in reader.messages())
    _check_bag(bag)
    # done once; the other node's bag, closed meanwhile (complete, no metadata.yaml), gets one, its file untouched
    size = (log_dir / 'bearing_live' / 'bearing_live_0.mcap').stat().st_size
    assert recover_killed_bags(log_dir) == [log_dir / 'bearing_live']
    assert (log_dir / 'bearing_live' / 'bearing_live_0.mcap').stat().st_size == size
    shutil.rmtree(log_dir / 'bearing_live')
    # a killed part counts as one that holds a touchdown: it goes after the idle ones
    found = [p for p in log_parts(log_dir) if p.path.parent == bag]
    assert len(found) == 3 and all(p.contact is None and p.deletable for p in found)
    idle = LogPart(tmp_path / 'idle.mcap', 10, 0, False, live=True)
    idle.path.write_bytes(b'x' * 10)
    deleted, _ = enforce_log_budget(log_dir, sum(p.size for p in found) - 1, current_parts=[idle])
    assert deleted == [idle.path, bag / parts[0].name]


def _node_recorder(context, log_dir: Path, name='rec', **parameters):
    """A plain rclpy node with bearing_ros's NodeRecorder (its parameters declared on the node)."""
    import rclpy
    from rclpy.parameter import Parameter
    from bearing_ros.nodes.recorder import NodeRecorder
    overrides = [Parameter('log_dir', value=str(log_dir))] + [Parameter(k, value=v) for k, v in parameters.items()]
    node = rclpy.create_node(name, context=context, parameter_overrides=overrides)
    try:
        return node, NodeRecorder(node)
    except Exception:
        node.destroy_node()
        raise


@pytest.mark.ros
def test_bad_values_are_refused_at_run_time_and_at_start(ros_context, tmp_path, bearing_maps):
    from rclpy.parameter import Parameter
    from bearing_ros.nodes.recorder import RecorderParameterError

    node, rec = _node_recorder(ros_context, tmp_path / 'runs', max_file_duration=10)   # an integer for a double
    try:
        assert rec.recorder.setting('max_file_duration') == 10.0
        for name, value in (('record_idle', 'sometimes'), ('max_file_duration', 0.5), ('max_file_size', 1000),
                            ('max_log_bytes', -1), ('pre_trigger_time', 61.0), ('idle_decimation', 0)):
            result = node.set_parameters([Parameter(name, value=value)])[0]
            assert not result.successful and f"parameter '{name}' = {value!r} is invalid: allowed" in result.reason
        assert node.set_parameters([Parameter('record_idle', value='none')])[0].successful
        assert rec.diagnostic_values()['recording_idle'] == 'none'
    finally:
        rec.close()
        node.destroy_node()
    # RecorderParameterError, or bearing_node's StartupError once that module is loaded (so the node exits 2)
    with pytest.raises(Exception, match=r"parameter 'record_idle' = 'x' is invalid: allowed one of") as caught:
        _node_recorder(ros_context, tmp_path / 'x', name='bad', record_idle='x')
    assert isinstance(caught.value, RecorderParameterError) or type(caught.value).__name__ == 'StartupError'
    with pytest.raises(RecorderParameterError, match=r"parameter 'record_idle' = 'x' is invalid"):
        Fake(tmp_path / 'y', record_idle='x')                     # the policy checks on its own too

    bearing_maps['A']
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (str(REPO), os.environ.get('PYTHONPATH', '')) if p))
    proc = subprocess.run([sys.executable, '-m', 'bearing_ros.nodes.bearing_node', '--ros-args', '-p',
                           f'log_dir:={tmp_path / "p"}', '-p', 'max_file_duration:=0.25'],
                          env=env, capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert proc.returncode == 2, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.startswith('bearing_node: error')]
    assert lines == ["bearing_node: error: parameter 'max_file_duration' = 0.25 is invalid: allowed 0 (no split) "
                     "or [1, 604800] s"]


# --- over DDS: bearing_node, decimated against full rate ---------------------------------------------------------
def _start_node(context, name, **parameters):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from bearing_ros.nodes.bearing_node import BearingNode
    node = BearingNode(node_name=name, context=context,
                       parameter_overrides=[Parameter('bearing', value='A')]
                       + [Parameter(k, value=v) for k, v in parameters.items()])
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    return node, executor, thread


def _payload_bytes(bag: Path) -> tuple[int, int]:
    """(messages, bytes of their CDR payloads) in a bag."""
    from bearing_ros.recording.mcap_reader import open_recording
    rec = open_recording(bag)
    n = size = 0
    for name in rec.topics:
        m = rec.messages(name)
        n += len(m)
        size += sum(len(p) for p in m.payloads())
    return n, size


@pytest.mark.ros
@pytest.mark.validation
def test_decimated_idle_writes_at_most_a_twentieth_of_full_rate(ros_context, tmp_path, bearing_maps):
    """(``make validate``: a minute of real-time input; ``make test`` checks the decimation itself without DDS,
    :func:`test_idle_modes_and_the_pre_trigger_ring`.)

    Issue 13: "a 60 s idle run at 1 kHz input with record_idle: decimated writes at most a twentieth of what
    full-rate recording writes". 60 s of idle input at (nominally) 1 kHz over real DDS (the driver's Python timer
    reaches about 500 Hz on a loaded machine): two bearing_nodes, one recording in full and one decimated
    (idle_decimation 50), take the same published input at once; the ratio compares what the two wrote of it, per
    input taken (best-effort inputs are dropped differently for each node): the bytes of the files, and of the
    messages written (CDR payloads, /diagnostics included) and their number, never a duration."""
    from test_recording_topics import Driver
    from bearing_ros.recording.scenario import Touchdown

    bearing_maps['A']
    nodes = [_start_node(ros_context, 'bearing_full', log_dir=str(tmp_path / 'full'), input_timeout=30.0),
             _start_node(ros_context, 'bearing_decimated', log_dir=str(tmp_path / 'decimated'),
                         record_idle='decimated', input_timeout=30.0)]
    driver = Driver(ros_context, rate=1000.0)
    driver.scenario = Touchdown(duration=60.0, drop_at=1000.0)          # no drop: 60 s of idle rotor
    try:
        wait_for(lambda: driver.pub_force.get_subscription_count() >= 2
                 and driver.pub_speed.get_subscription_count() >= 2, 30.0, executor=driver.executor,
                 what='both nodes subscribed')
        driver.run(timeout=240.0)
        # best-effort inputs at 1 kHz to two nodes on a shared machine: some are dropped, differently for each
        # node; the comparison below is per input the node took. Wait until neither takes any more.
        seen = {'counts': None, 'same': 0}

        def settled():
            counts = [n.monitor.get('inputs_received') for n, _, _ in nodes]
            seen['same'] = seen['same'] + 1 if counts == seen['counts'] else 0
            seen['counts'] = counts
            return seen['same'] >= 50
        wait_for(settled, 30.0, executor=driver.executor, what='the nodes to take the last inputs', poll_s=0.02)
        received = seen['counts']
        # enough of the 2 per sample taken for the per-input comparison: both nodes and the driver share this
        # process (one GIL), and on a slow or loaded machine they drop best-effort inputs (24 % taken in one
        # fresh-clone run); a tenth is still more than 6000 inputs each
        assert all(r >= 0.1 * 2 * driver.sent for r in received), (received, driver.sent)
        assert all(not n.monitor.get('contact_open') for n, _, _ in nodes)
    finally:
        for node, executor, thread in nodes:
            executor.shutdown(timeout_sec=5.0)
            thread.join(timeout=5.0)
            node.destroy_node()
        driver.close()
    (full, _, _), (dec, _, _) = nodes
    full_n, full_bytes = _payload_bytes(full._recorder.bag_dir)
    dec_n, dec_bytes = _payload_bytes(dec._recorder.bag_dir)
    full_file = sum(p.stat().st_size for p in full._recorder.bag_dir.glob('*.mcap'))
    dec_file = sum(p.stat().st_size for p in dec._recorder.bag_dir.glob('*.mcap'))
    per_input = [received[1] / received[0]] * 2           # what the decimated node wrote, per input the full one took
    payload_ratio = dec_bytes / full_bytes * per_input[0] ** -1
    file_ratio = dec_file / full_file * per_input[1] ** -1
    print(f'\nsent {driver.sent} samples, inputs taken {received[0]} (full) and {received[1]} (decimated); full: '
          f'{full_n} messages, {full_bytes} payload bytes, {full_file} file bytes; decimated: {dec_n} messages, '
          f'{dec_bytes} payload bytes, {dec_file} file bytes; ratios per input taken {payload_ratio:.4f} '
          f'(payload), {file_ratio:.4f} (file)')
    # the files also hold what does not grow with the run (metadata records, schemas, channels, summary: about 40 KB)
    assert file_ratio <= 1 / 20
    assert payload_ratio <= 1 / 20
    assert dec_n / full_n * per_input[0] ** -1 <= 1 / 20


def _events(db: Path) -> list[tuple]:
    """(event_id, recording, recording_start_ns, recording_end_ns, recording_deleted_ns) of the life log, read-only
    (the node writes it meanwhile); [] before it exists."""
    if not db.is_file():
        return []
    with sqlite3.connect(f'file:{db}?mode=ro', uri=True, timeout=5.0) as con:
        return con.execute('SELECT event_id, recording, recording_start_ns, recording_end_ns, recording_deleted_ns '
                           'FROM events ORDER BY event_id').fetchall()


@pytest.mark.ros
def test_the_budget_deletes_touchdown_parts_by_itself_and_the_life_log_says_when(ros_context, tmp_path, bearing_maps):
    """End to end (issue 26.6): bearing_node with parts of 1 s and a budget of one byte deletes every closed part by
    itself, those that held a touchdown too (a WARN, counted in /diagnostics), and its life log gives the touchdown's
    row the time its recording went (``recording_deleted_ns``); ``bearing_replay --event`` says so. Nothing is
    called by hand: the test drives inputs and waits on the life log."""
    from test_recording_topics import Driver
    from bearing_ros.recording.scenario import Touchdown

    bearing_maps['A']
    log_dir = tmp_path / 'runs'
    node, executor, thread = _start_node(ros_context, 'bearing_budget', log_dir=str(log_dir), max_file_duration=1.0,
                                         max_log_bytes=1, input_timeout=30.0)
    driver = Driver(ros_context, rate=200.0)
    db = log_dir / 'bearing_events.sqlite'
    try:
        wait_for(lambda: driver.pub_force.get_subscription_count() and driver.pub_speed.get_subscription_count(),
                 30.0, executor=driver.executor, what='the node subscribed')
        t_sent = time.time_ns()
        for scenario in [Touchdown(duration=1.5, drop_at=0.3, contact_s=0.3)] * 4 + [Touchdown(3.0, drop_at=1e3)]:
            driver.scenario = scenario            # four short touchdowns, then idle input: their parts close
            driver.done = False
            driver.run(timeout=60.0)
        wait_for(lambda: len(_events(db)) == 4, 30.0, executor=driver.executor, what='four touchdowns committed')
        rows = wait_for(lambda: (rows := _events(db)) and all(r[4] is not None for r in rows) and rows, 60.0,
                        executor=driver.executor, what='the life log to mark every touchdown whose recording the '
                                                       'budget deleted')
        values = node._recorder.diagnostic_values()
        assert int(values['recording_touchdown_parts_deleted']) >= 1
        assert any('holding touchdowns deleted' in p for p in node._recorder.problems())
        bag = node._recorder.bag_dir
    finally:
        executor.shutdown(timeout_sec=5.0)
        thread.join(timeout=5.0)
        node.destroy_node()
        driver.close()
    from bearing_ros.recording.mcap_reader import open_recording
    for (event_id, recording, start_ns, end_ns, deleted_ns) in rows:
        assert Path(recording) == bag and t_sent < start_ns < end_ns and t_sent < deleted_ns < time.time_ns()
        # no part that held the touchdown's window is left (the bag itself goes with its last part)
        for part in bag.glob('*.mcap'):
            first, last = open_recording(part).time_range_ns()
            assert last < start_ns or first > end_ns, part
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (str(REPO), os.environ.get('PYTHONPATH', '')) if p))
    proc = subprocess.run([sys.executable, '-m', 'bearing_ros.cli.bearing_replay', '--event', str(event_id), '--db',
                           str(db), '--offline', '--out', str(tmp_path / 'event')], env=env, capture_output=True,
                          text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert proc.returncode == 2 and 'was deleted by the disk budget (max_log_bytes)' in proc.stderr, proc.stderr


# --- a full disk ------------------------------------------------------------------------------------------------
def _private_tmpfs_command(mount_point: Path, size: str, copy_to: Path) -> list[str] | None:
    """The command prefix that runs a program in a mount namespace of its own with a tmpfs of ``size`` at
    ``mount_point`` and, when the program has ended, copies the tmpfs's contents to ``copy_to`` (root: ``unshare
    --mount``; otherwise a user namespace too, where the kernel allows one); None where neither works on this
    machine. The tmpfs goes with the namespace; while it runs, the test reaches it through ``/proc/<pid>/root``."""
    unshare = shutil.which('unshare')
    if unshare is None or not sys.platform.startswith('linux'):
        return None
    mount_point.mkdir(parents=True, exist_ok=True)
    copy_to.mkdir(parents=True, exist_ok=True)
    script = ('mount -t tmpfs -o size="$1" tmpfs "$2" || exit 97; d="$2"; c="$3"; shift 3; "$@"; rc=$?; '
              'cp -a "$d"/. "$c"/; exit $rc')
    for flags in (['--mount', '--propagation', 'private'], ['--mount', '--map-root-user', '--propagation', 'private']):
        if '--map-root-user' not in flags and os.geteuid() != 0:
            continue
        cmd = [unshare, *flags, 'sh', '-c', script, 'sh', size, str(mount_point), str(copy_to)]
        probe = subprocess.run(cmd + ['true'], capture_output=True, timeout=30)
        if probe.returncode == 0:
            return cmd
    return None


def _diagnostic(status) -> dict:
    return {'level': status.level[0] if isinstance(status.level, bytes) else int(status.level),
            'message': status.message, **{kv.key: kv.value for kv in status.values}}


@pytest.mark.ros
@pytest.mark.timeout(300)
def test_a_full_disk_suspends_recording_and_it_resumes_in_a_new_part(ros_context, tmp_path, bearing_maps):
    """Issue 26.3. bearing_node records into a tmpfs of 4 MiB of its own (a mount namespace: nothing on the host is
    mounted); the test fills it up to a few KB. The recording stops ('No space left on device') while monitoring goes
    on: the outputs keep coming, a touchdown meanwhile is committed to the life log (on another disk), and
    /diagnostics says why recording stopped (WARN, recording 'suspended'). The test frees the space: the recording
    resumes by itself in a new part of the same bag and the part the disk cut is finished. Full again, and freed to
    less than RESUME_FREE_BYTES: it stays suspended until record:=true resumes it at once, in another part. At the
    end metadata.yaml lists the three parts and each is a complete MCAP (CRCs checked by the mcap library)."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    from test_recording_topics import Driver
    from bearing_ros.recording.mcap_reader import bag_files
    from bearing_ros.recording.recorder import RESUME_FREE_BYTES
    from bearing_ros.recording.scenario import Touchdown

    mount = tmp_path / 'disk'
    kept = tmp_path / 'kept'
    prefix = _private_tmpfs_command(mount, '4m', kept)
    if prefix is None:
        pytest.skip('no mount namespace with a tmpfs on this machine (needs root, or unprivileged user namespaces)')
    bearing_maps['A']
    db = tmp_path / 'life' / 'bearing_events.sqlite'
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (str(REPO), os.environ.get('PYTHONPATH', '')) if p))
    log = open(tmp_path / 'node.log', 'w')
    proc = subprocess.Popen(prefix + [sys.executable, '-m', 'bearing_ros.nodes.bearing_node', '--ros-args', '-r',
                                      '__ns:=/full', '-p', 'bearing:=A', '-p', f'log_dir:={mount / "runs"}', '-p',
                                      f'event_db:={db}', '-p', 'input_timeout:=60.0'],
                            env=env, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    disk = Path(f'/proc/{proc.pid}/root') / mount.relative_to('/')          # the node's tmpfs, seen from here
    driver = Driver(ros_context, ns='/full', rate=200.0)
    seen: list[dict] = []
    driver.node.create_subscription(DiagnosticArray, '/diagnostics',
                                    lambda m: seen.extend(_diagnostic(s) for s in m.status), 100)
    set_params = driver.node.create_client(SetParameters, '/full/bearing_node/set_parameters')

    def diag(pred):
        return next((d for d in reversed(seen) if 'recording' in d and pred(d)), None)

    def feed(seconds: float, drop_at: float = 1000.0):
        driver.scenario = Touchdown(duration=seconds, drop_at=drop_at, contact_s=0.5)
        driver.done = False
        driver.run(timeout=seconds + 30.0)

    def fill(leave: int):
        free = shutil.disk_usage(disk).free
        with open(disk / 'filler', 'ab') as f:
            f.write(b'\0' * max(free - leave, 0))
    try:
        wait_for(lambda: driver.pub_force.get_subscription_count() and driver.pub_speed.get_subscription_count(),
                 60.0, executor=driver.executor, what='the node subscribed')
        feed(1.0)
        on = wait_for(lambda: diag(lambda d: d['recording'] == 'on'), 20.0, executor=driver.executor,
                      what='recording on')
        bag = Path(on['recording_file']).parent
        fill(8192)
        outputs_before = len(driver.race_speed)
        feed(3.0, drop_at=1.0)                                  # a touchdown while the disk is full
        full = wait_for(lambda: diag(lambda d: d['recording'] == 'suspended'), 30.0, executor=driver.executor,
                        what='/diagnostics to say recording is suspended')
        assert 'No space left on device' in full['recording_error'] and full['level'] >= 1
        assert 'recording suspended' in full['message'] and full['recording_gaps'] == '1'
        assert len(driver.race_speed) > outputs_before + 100                       # monitoring went on
        (event,) = wait_for(lambda: _events(db), 30.0, executor=driver.executor, what='the touchdown in the life log')
        assert event[1] == ''                                   # its recording was suspended then
        (disk / 'filler').unlink()                              # space returns
        assert shutil.disk_usage(disk).free >= RESUME_FREE_BYTES
        feed(2.0)
        resumed = wait_for(lambda: diag(lambda d: d['recording'] == 'on' and d['recording_part'] == '1'), 30.0,
                           executor=driver.executor, what='recording resumed in part 1')
        assert Path(resumed['recording_file']) == bag / f'{bag.name}_1.mcap' and resumed['recording_error'] == 'none'
        # full again, then less than RESUME_FREE_BYTES free: suspended over several checks, until record:=true
        fill(8192)
        feed(2.0)
        wait_for(lambda: diag(lambda d: d['recording'] == 'suspended' and d['recording_gaps'] == '2'), 30.0,
                 executor=driver.executor, what='suspended a second time')
        os.truncate(disk / 'filler', (disk / 'filler').stat().st_size - RESUME_FREE_BYTES // 2)
        count = len(seen)
        feed(3.0)
        wait_for(lambda: len(seen) >= count + 3, 30.0, executor=driver.executor, what='three more diagnostics')
        assert all(d['recording'] == 'suspended' for d in seen[count:] if 'recording' in d)
        assert set_params.wait_for_service(timeout_sec=10.0)
        future = set_params.call_async(SetParameters.Request(
            parameters=[Parameter('record', value=True).to_parameter_msg()]))
        rclpy.spin_until_future_complete(driver.node, future, executor=driver.executor, timeout_sec=10.0)
        assert future.result() is not None and future.result().results[0].successful
        feed(0.5)
        wait_for(lambda: diag(lambda d: d['recording'] == 'on' and d['recording_part'] == '2'), 30.0,
                 executor=driver.executor, what='recording resumed in part 2 on record:=true')
        # Ctrl-C to the node (the shell's child): the bag is closed, then the shell copies the tmpfs out
        (node_pid,) = map(int, Path(f'/proc/{proc.pid}/task/{proc.pid}/children').read_text().split())
        os.kill(node_pid, signal.SIGINT)
        assert proc.wait(timeout=60) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
        log.close()
        driver.close()
    text = (tmp_path / 'node.log').read_text()
    assert text.count('recording resumed in') == 2 and text.count('recording suspended: ') == 2, text
    copied = kept / bag.relative_to(mount)
    parts = bag_files(copied)
    assert [p.name for p in parts] == [f'{bag.name}_{k}.mcap' for k in range(3)]
    assert all(_check_part(p) > 0 for p in parts)
    info = yaml.safe_load((copied / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['message_count'] == sum(f['message_count'] for f in info['files']) > 0
    assert [p['contact'] for p in json.loads(info['custom_data']['bearing_ros.parts'])] == [False, False, False]
