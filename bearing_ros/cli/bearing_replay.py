"""``bearing_replay``: play a recorded touchdown back into a running bearing_node, or re-simulate it offline.

Live (needs ROS 2): republish the recorded input topics (``rotor/contact_force``, ``rotor/speed``, as recorded,
CDR bytes unchanged) with their recorded timing, so a running node re-processes the touchdown as it happened::

    bearing_replay RUN.mcap [--rate 0.5] [--loop] [--start 1.0] [--end 3.5] [--clock] [--remap FROM:=TO]

``--clock`` also publishes /clock with the recorded time (run the node with ``-p use_sim_time:=true``): set to
each message's recorded time just before the message goes out and held there until the next one (republished at
``--clock-rate``; a rotor speed sample less than ``--clock-step`` after the time on the clock shares it, a contact
force always gets its own), so a node on the replayed clock takes
every input at its recorded time even when it takes it late; ``--rate 0.25`` leaves a slow or loaded machine
the time to.

Offline (no DDS, no rclpy): re-simulate the recorded inputs as fast as the model allows, with the recorded bearing
or another one, and write ``DIR/<name>.mcap`` (inputs and re-simulated outputs), ``DIR/summary.json`` and
``DIR/<name>.png`` (recorded vs re-simulated race speed, heat rate, whirl risk)::

    bearing_replay --offline RUN.mcap [--bearing D | --bearing config/bearing_d.yaml] --out DIR

One touchdown of the life log (bearing_events), from wherever it is recorded: the event's row names its
recording (a bag directory, or one of its parts) and its times; the parts that hold ``--pre`` s before the
touchdown to ``--post`` s after it are cut to that window (``event_<bearing>_<id>.mcap``, beside the offline
output, or in a temporary directory for a live replay) and replayed live or ``--offline`` as above::

    bearing_replay --event 3 --db runs/bearing_events.sqlite [--event-bearing A] [--pre 2] [--post 1] [--offline]

A recording may hold several bearings (``/drive_end/rotor/contact_force`` and ``/non_drive_end/...``): choose one
with ``--namespace /drive_end``, or ``--namespace all`` (offline: each into ``DIR/<namespace>/`` with its own
summary.json, and ``DIR/index.json``; live: every bearing's inputs at once). Without a choice such a recording exits
with status 2, naming its bearings. ``--event`` takes the event's namespace from the life log.

RUN.mcap may also be a rosbag2 bag directory (metadata.yaml with .mcap files, or sqlite3 storage: .db3 files, read
through rosbags) or one .db3 file. A truncated recording (the recorder was killed) is replayed up to its last
complete message. Exit status 2, with one line on stderr, for a file that is empty, is not a recording, or has no
bearing (a namespace with rotor/contact_force or rotor/position and rotor/speed).
"""
from __future__ import annotations

import argparse
import datetime
import json
import math
import signal
import sys
import time
from pathlib import Path

EXIT_BAD_INPUT = 2
#: with --clock, how long before a message /clock is set to its time (wall s; --clock-lead)
CLOCK_LEAD_S = 0.002
#: after the subscribers are found, before the first message (s)
SETTLE_S = 0.3
#: after the last message, before the replay's node goes away (s)
LINGER_S = 0.3


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='bearing_replay', description=__doc__.split('\n\n')[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split('\n\n', 1)[1])
    p.add_argument('recording', nargs='?', help='a .mcap file or a rosbag2 bag directory (not with --event)')
    p.add_argument('--event', type=int, default=None, metavar='EVENT_ID',
                   help='replay this touchdown of the life log (--db): its recording, --pre s before to --post s after')
    p.add_argument('--db', help='--event: the life log (bearing_events.sqlite)')
    p.add_argument('--event-bearing', default=None, metavar='NAME',
                   help='--event: the bearing (hardware_id) when several have an event of that number')
    p.add_argument('--pre', type=float, default=2.0,
                   help='--event: seconds before the touchdown (default 2, the recorder\'s pre_trigger_time)')
    p.add_argument('--post', type=float, default=1.0, help='--event: seconds after the touchdown (default 1)')
    p.add_argument('--namespace', default=None, metavar='NS',
                   help='the bearing of a recording that holds several (its namespace, e.g. /drive_end), or "all"; '
                        'default: the only one (with --event: the event\'s)')
    p.add_argument('--offline', action='store_true', help='re-simulate without DDS (writes into --out)')
    p.add_argument('--out', help='output directory of --offline (default: replay_<name>/ beside the recording)')
    p.add_argument('--bearing', help='--offline: bearing A-D or a params file (default: the recorded bearing)')
    p.add_argument('--progress', choices=('auto', 'always', 'never'), default='auto',
                   help='--offline progress bar on stderr (auto: on a terminal, for recordings of a minute or more)')
    p.add_argument('--no-plot', action='store_true', help='--offline: skip the PNG')
    p.add_argument('--contact-source', choices=('force', 'position'), default=None,
                   help='--offline: the contact input the re-simulated node takes (default: the recorded node\'s); '
                        'a drop recording holds both')
    p.add_argument('--events-db', metavar='PATH',
                   help='--offline: also commit the re-simulated touchdown events to this life log (SQLite, created '
                        'if missing; numbered after the events already there for the bearing)')
    p.add_argument('--rate', type=float, default=1.0, help='live: playback speed factor (default 1)')
    p.add_argument('--loop', action='store_true', help='live: play again and again until Ctrl-C')
    p.add_argument('--start', type=float, default=None, help='live: start this many s into the recording')
    p.add_argument('--end', type=float, default=None, help='live: stop this many s into the recording')
    p.add_argument('--clock', action='store_true', help='live: publish /clock with the recorded time')
    p.add_argument('--clock-rate', type=float, default=100.0,
                   help='live: how often /clock is republished between messages, Hz (default 100)')
    p.add_argument('--clock-step', type=float, default=0.001,
                   help='live: with --clock, rotor speed samples less than this many s after the time on the '
                        'clock are sent without moving it (default 0.001: a speed sample received just after a '
                        'force sample shares its time); a contact force always goes out at its own recorded time')
    p.add_argument('--clock-lead', type=float, default=CLOCK_LEAD_S,
                   help='live: with --clock, how long (wall s) before a message /clock is set to its time, at most '
                        'half the gap to the previous message (default 0.002; more leaves a loaded node more time '
                        'to see the new time before the message). Kept when the replay runs late: the message then '
                        'goes out that long after its clock')
    p.add_argument('--remap', action='append', default=[], metavar='FROM:=TO',
                   help='live: publish topic FROM as TO (repeatable), e.g. /touchdown/rotor/speed:=/rotor1/rotor/speed')
    p.add_argument('--wait', type=float, default=5.0,
                   help='live: wait up to this many s for a subscriber on every input topic (on a namespace\'s force '
                        'or position: the node takes one) before playing')
    return p


def _fail(message: str) -> int:
    print(f'bearing_replay: {message}', file=sys.stderr)
    return EXIT_BAD_INPUT


def offline(args) -> int:
    from bearing_ros.model.parameters import ParameterError
    from bearing_ros.recording.mcap_reader import RecordingError
    from bearing_ros.recording.offline import replay_all, replay_offline

    src = Path(args.recording)
    out = Path(args.out) if args.out else src.parent / f'replay_{src.stem if src.is_file() else src.name}'
    options = dict(bearing=args.bearing, progress=args.progress, plot_png=not args.no_plot,
                   contact_source=args.contact_source)
    try:
        if args.namespace == 'all':
            index = replay_all(src, out, **options)
            results = [(json.loads((out / e['summary']).read_text()), out / e['summary']) for e in index['bearings']]
        else:
            result = replay_offline(src, out, namespace=args.namespace, **options)
            results = [(result, out / 'summary.json')]
    except (RecordingError, ParameterError) as exc:
        return _fail(str(exc))
    for result, summary_path in results:
        risk = result['whirl_risk_seconds']
        sync = 'reached sync' if result['reached_sync'] else (
            f"stalled at {result['stall_speed']:.0f} rad/s" if result['stall_speed'] else 'did not reach sync')
        where = f" in {result['namespace']}" if len(results) > 1 else ''
        print(f"bearing {result['bearing']}{where}: {result['messages_replayed']} inputs, {result['duration']:.2f} s "
              f"re-simulated in {result['simulation_wall_time_s']:.2f} s; race {result['final_race_speed']:.0f} "
              f"rad/s at the end, {sync}, whirl risk {risk:.2f} s, peak heat {result['peak_heat_rate']:.0f} W, "
              f"heat {result['heat_energy']:.0f} J")
        print(f"wrote {result['output_mcap']}, {summary_path}" + (f", {result['plot']}" if 'plot' in result else ''))
    if len(results) > 1 or args.namespace == 'all':
        print(f'wrote {out / "index.json"} ({len(results)} bearings)')
    if args.events_db:
        events = [e for result, _ in results for e in result['events']]
        try:
            committed = _commit_events(Path(args.events_db), events)
        except Exception as exc:  # noqa: BLE001 - sqlite3 / LifeLogError: one line
            return _fail(f'cannot write the events to {args.events_db}: {exc}')
        print(f"{len(events)} touchdown event(s) to {args.events_db}: " + (', '.join(
            f'{e.bearing} #{e.event_id} (damage {e.damage:.3g})' for e in committed) or 'none'))
    return 0


def _commit_events(db: Path, events: list[dict]) -> list:
    """The re-simulation's touchdowns committed to the life log ``db``: finished again against the totals the log
    holds for the bearing (:func:`~bearing_ros.monitor.touchdown.finish_event`), so they continue its counts."""
    from bearing_ros.events import LifeLog, finish_event
    from bearing_ros.monitor.touchdown import DERIVED_FIELDS

    committed = []
    with LifeLog(db) as log:
        for fields in events:
            event = finish_event({k: v for k, v in fields.items() if k not in DERIVED_FIELDS},
                                 log.totals(fields['bearing']))
            log.record(event)
            committed.append(event)
    return committed


# --- one touchdown of the life log -----------------------------------------------------------------------------
def _event_source(recording: str, db: Path) -> Path:
    """The recording an event names, found as it was written (relative to the node's working directory) or, when
    the log directory moved, beside the life log (``<db dir>/<bag>[/<part>]``); a part of a bag: the bag."""
    from bearing_ros.recording.mcap_reader import RecordingError
    given = Path(recording)
    candidates = [given]
    if not given.is_absolute():
        candidates.append(db.parent / given)
    tail = given.parts[-2:] if given.suffix == '.mcap' else given.parts[-1:]
    candidates.append(db.parent.joinpath(*tail))
    if given.suffix == '.mcap':
        candidates.append(db.parent / given.parent.name)          # the part is gone: the rest of its bag
    for c in candidates:
        if c.exists():
            if c.is_file() and c.suffix == '.mcap' and ((c.parent / 'metadata.yaml').is_file()
                                                        or len(list(c.parent.glob('*.mcap'))) > 1):
                return c.parent
            return c
    raise RecordingError(f'the recording of the event, {recording}, is not there (nor beside {db})')


def _parts_in_window(source: Path, lo: int, hi: int) -> list[Path]:
    """The files of ``source`` that may hold messages in [lo, hi] (metadata.yaml's file times; every file when
    they are not known)."""
    from bearing_ros.recording.mcap_reader import bag_files
    if source.is_file():
        return [source]
    files = bag_files(source)
    try:
        import yaml
        info = yaml.safe_load((source / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
        times = {Path(f['path']).name: (int(f['starting_time']['nanoseconds_since_epoch']),
                                        int(f['duration']['nanoseconds'])) for f in info['files']}
    except Exception:  # noqa: BLE001 - no metadata.yaml (a killed recorder): look in every file
        return files
    return [f for f in files if f.name not in times
            or (times[f.name][0] <= hi and times[f.name][0] + times[f.name][1] >= lo)]


def extract_window(files: list[Path], lo: int, hi: int, out: Path, where: str | None = None) -> int:
    """Write the messages of ``files`` logged in [lo, hi] (every topic, as recorded) to ``out`` with the recording's
    bearing_ros metadata (the offline replay's bearing and settings); the number of messages."""
    from bearing_ros.recording.mcap_reader import RecordingError, open_recording
    from bearing_ros.recording.mcap_writer import McapWriter
    from bearing_ros.recording.qos import parse_qos_yaml

    meta: list[tuple[str, dict]] = []
    pieces = []
    for f in files:
        rec = open_recording(f)
        for name, values in rec.metadata_records:        # every node's record (one per namespace), once each
            if name in ('bearing_ros', 'bearing_ros_parameters') and (name, values) not in meta:
                meta.append((name, dict(values)))
        for name, info in rec.topics.items():
            m = rec.messages(name)
            keep = [i for i, t in enumerate(m.log_ns.tolist()) if lo <= t <= hi]
            if keep:
                payloads = m.payloads()
                pieces.append((info, [(int(m.log_ns[i]), int(m.publish_ns[i]), payloads[i]) for i in keep]))
    if not pieces:
        where = where or (str(files[0]) if files else 'the recording')
        raise RecordingError(f'{where}: no message between {lo} and {hi} ns (the touchdown is not in the '
                             f'recording)')
    out.parent.mkdir(parents=True, exist_ok=True)
    w = McapWriter(out, exclusive=False, background=False, fsync_on_close=False, metadata=meta)
    topics = {}
    for info, _ in pieces:
        if info.name not in topics:
            try:
                profiles = parse_qos_yaml(info.offered_qos_profiles)
            except Exception:  # noqa: BLE001
                profiles = []
            topics[info.name] = w.add_topic(info.name, info.type_name, profiles, info.type_hash or None)
    messages = sorted(((t, p, d, info.name) for info, rows in pieces for t, p, d in rows), key=lambda e: e[0])
    for t, p, d, name in messages:
        w.write(topics[name], d, t, p)
    error = w.close()
    if error:
        raise RecordingError(error)
    return len(messages)


def event_recording(args, out_dir: Path | None) -> tuple[Path, str]:
    """(the window's MCAP, a line about it) of ``--event``; RecordingError/LifeLogError with a one-line reason."""
    from bearing_ros.events.log import LifeLog
    from bearing_ros.recording.mcap_reader import RecordingError

    if not args.db:
        raise RecordingError('--event needs --db (the life log, e.g. runs/bearing_events.sqlite)')
    db = Path(args.db)
    if not db.is_file():
        raise RecordingError(f'--db {db}: no such life log')
    if not (math.isfinite(args.pre) and math.isfinite(args.post) and 0 <= args.pre <= 600 and 0 <= args.post <= 600):
        raise RecordingError(f'--pre {args.pre} / --post {args.post}: allowed [0, 600] s')
    with LifeLog(db, create=False, readonly=True) as log:
        event = log.event(args.event, args.event_bearing)
        deleted_ns = log.recording_deleted_at(event.event_id, event.bearing) if event is not None else None
    if event is None:
        who = f' of bearing {args.event_bearing!r}' if args.event_bearing else ''
        raise RecordingError(f'--event {args.event}: no such event{who} in {db}')
    if not event.recording:
        raise RecordingError(f'event {event.event_id} of bearing {event.bearing} has no recording')
    lo = event.start_time_ns - int(args.pre * 1e9)
    hi = event.end_time_ns + int(args.post * 1e9)
    try:
        source = _event_source(event.recording, db)
        files = _parts_in_window(source, lo, hi)
        tag = f'event_{event.bearing}_{event.event_id}'
        out = (out_dir or source.parent) / f'{tag}.mcap'
        n = extract_window(files, lo, hi, out, where=str(source))
    except RecordingError as exc:
        if deleted_ns is None:
            raise
        when = datetime.datetime.fromtimestamp(deleted_ns / 1e9).astimezone().isoformat(timespec='seconds')
        raise RecordingError(f'event {event.event_id} of bearing {event.bearing}: its recording in {event.recording} '
                             f'was deleted by the disk budget (max_log_bytes) at {when} ({exc})') from None
    if args.namespace is None and event.namespace:
        args.namespace = event.namespace           # the event's bearing among those the recording holds
    where = f' in {event.namespace}' if event.namespace else ''
    line = (f'event {event.event_id} of bearing {event.bearing}{where}: {event.duration_s:.2f} s touchdown, {n} '
            f'messages from {", ".join(f.name for f in files)} of {source} ({args.pre:g} s before to {args.post:g} s '
            f'after)')
    return out, line


# --- live ----------------------------------------------------------------------------------------------------------
def _qos_from_recording(profiles_yaml: str):
    from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
    from bearing_ros.recording.qos import parse_qos_yaml

    try:
        profiles = parse_qos_yaml(profiles_yaml)
    except Exception:  # noqa: BLE001
        profiles = []
    reliable = bool(profiles) and all(p.get('reliability') == 'reliable' for p in profiles)
    latched = bool(profiles) and all(p.get('durability') == 'transient_local' for p in profiles)
    # what rosbag2 play offers: the recorded reliability/durability, default history
    return QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=100,
                      reliability=QoSReliabilityPolicy.RELIABLE if reliable else QoSReliabilityPolicy.BEST_EFFORT,
                      durability=QoSDurabilityPolicy.TRANSIENT_LOCAL if latched else QoSDurabilityPolicy.VOLATILE)


def _load_live(args):
    """(list of (log_ns, topic index, payload), [(topic, type, qos yaml)], t_first_ns) of the inputs."""
    from bearing_ros.recording import topics as T
    from bearing_ros.recording.mcap_reader import RecordingError, open_recording
    from bearing_ros.recording.offline import recorded_inputs

    rec = open_recording(args.recording, topic_suffixes=list(T.BEARING_INPUTS))
    chosen = rec.bearings() if args.namespace == 'all' else [rec.bearing(args.namespace)]
    for b in chosen or [rec.bearing(None)]:           # none: the one-line reason
        recorded_inputs(rec, b.namespace)              # the same checks as offline (exit 2 without inputs)
    if rec.truncated:
        print(f'bearing_replay: {args.recording} is truncated (recorder killed?): recovered {rec.message_count} '
              f'complete input messages of {rec.total_messages} complete messages', file=sys.stderr)
    remaps = {}
    for item in args.remap:
        if ':=' not in item:
            raise RecordingError(f'--remap {item!r}: expected FROM:=TO')
        a, b = item.split(':=', 1)
        remaps[a] = b
    events = []
    channels = []
    for name in (name for b in chosen for name in b.input_topics):
        m = rec.messages(name)
        k = len(channels)
        info = rec.topics[name]
        channels.append((remaps.get(name, name), info.type_name, info.offered_qos_profiles))
        events.extend(zip(m.log_ns.tolist(), [k] * len(m), m.payloads()))
    events.sort(key=lambda e: (e[0], e[1]))
    first = events[0][0]
    lo = first + int(args.start * 1e9) if args.start is not None else None
    hi = first + int(args.end * 1e9) if args.end is not None else None
    events = [e for e in events if (lo is None or e[0] >= lo) and (hi is None or e[0] <= hi)]
    if not events:
        raise RecordingError(f'{args.recording}: no input messages between --start and --end')
    return events, channels


def _shift_stamp(payload: bytes, shift_ns: int) -> bytes:
    """A WrenchStamped or PointStamped payload with its header stamp moved by shift_ns (for --loop: stamps keep
    increasing)."""
    import struct
    e = '<' if payload[1] == 1 else '>'
    sec, nsec = struct.unpack_from(e + 'iI', payload, 4)
    total = sec * 1_000_000_000 + nsec + shift_ns
    s, n = divmod(total, 1_000_000_000)
    return payload[:4] + struct.pack(e + 'iI', s, n) + payload[12:]


def _unmatched_inputs(subscribed: dict[str, bool]) -> list[str]:
    """The published topics (name: has a subscriber) still waiting for one: every topic, except that a namespace's
    two contact inputs are alternatives (a node takes ``rotor/contact_force`` or ``rotor/position``, its
    contact_source), so one subscribed stands for both."""
    from bearing_ros.recording import topics as T
    other = {T.CONTACT_FORCE: T.ROTOR_POSITION, T.ROTOR_POSITION: T.CONTACT_FORCE}
    missing = []
    for name, has in subscribed.items():
        if has:
            continue
        alternative = next((name[:-len(a)] + b for a, b in other.items() if name.endswith('/' + a)), None)
        if alternative is None or not subscribed.get(alternative, False):
            missing.append(name)
    return missing


def live(args) -> int:
    from bearing_ros.recording.mcap_reader import RecordingError

    if not args.rate > 0 or not math.isfinite(args.rate):
        return _fail(f'--rate {args.rate}: must be > 0')
    if not 0 <= args.clock_lead <= 1 or not 0 <= args.clock_step <= 10:
        return _fail(f'--clock-lead {args.clock_lead} / --clock-step {args.clock_step}: allowed [0, 1] s / [0, 10] s')
    try:
        events, channels = _load_live(args)
    except RecordingError as exc:
        return _fail(str(exc))

    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    from geometry_msgs.msg import PointStamped, WrenchStamped
    from std_msgs.msg import Float64
    from bearing_ros.recording import topics as T

    classes = {T.WRENCH_STAMPED: WrenchStamped, T.POINT_STAMPED: PointStamped, T.FLOAT64: Float64}
    rclpy.init(args=[sys.argv[0]])
    node = rclpy.create_node('bearing_replay')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    pubs = [node.create_publisher(classes[t], name, _qos_from_recording(q)) for name, t, q in channels]
    clock_pub = node.create_publisher(Clock, '/clock', 10) if args.clock else None
    stop = {'now': False}

    def on_signal(signum, frame):
        stop['now'] = True
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)

    deadline = time.monotonic() + max(args.wait, 0.0)
    waited = pubs + ([clock_pub] if clock_pub is not None else [])

    def unmatched() -> list[str]:
        return _unmatched_inputs({p.topic_name: p.get_subscription_count() > 0 for p in waited})
    while not stop['now'] and time.monotonic() < deadline and unmatched():
        executor.spin_once(timeout_sec=0.02)
    missing = unmatched()
    if missing:
        print(f'bearing_replay: no subscriber yet on {", ".join(missing)}; playing anyway', file=sys.stderr)
    elif args.wait > 0:
        # the publisher sees a subscriber before that subscriber has matched the publisher; a best-effort
        # subscriber (bearing_node's) would lose the first messages
        settle = time.monotonic() + SETTLE_S
        while not stop['now'] and time.monotonic() < settle:
            executor.spin_once(timeout_sec=0.02)
    is_stamped = [t in (T.WRENCH_STAMPED, T.POINT_STAMPED) for _, t, _ in channels]
    first, last = events[0][0], events[-1][0]
    span = last - first
    clock_period = 1.0 / args.clock_rate if args.clock and args.clock_rate > 0 else None
    clock_step_ns = max(int(args.clock_step * 1e9), 0)
    sent = loops = 0
    wall_start = time.monotonic()

    def publish_clock(t_ns: int) -> None:
        sec, nsec = divmod(t_ns, 1_000_000_000)
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = int(sec), int(nsec)
        clock_pub.publish(msg)

    try:
        while not stop['now']:
            shift = loops * (span + 1_000_000)      # a looped play keeps the recorded clock and stamps moving on
            t_wall0 = time.monotonic() + (args.clock_lead if clock_pub is not None else 0.0)
            next_clock = t_wall0
            previous_due = t_wall0 - 1.0
            clock_now = first + shift - clock_step_ns
            for log_ns, k, payload in events:
                due = t_wall0 + (log_ns - first) / 1e9 / args.rate
                # with --clock, /clock reaches the message's time a little before the message (--clock-lead, at
                # most half the gap to the previous message), so a node on use_sim_time has its clock at the
                # recorded time when the message comes in, and not yet at the next one's
                announce = due - min(args.clock_lead, max(due - previous_due, 0.0) / 2) if clock_pub else due
                # speed samples within --clock-step of the time on the clock share it (no new time for them); a
                # contact force, which drives the model (40 000 rad/s^2 at an impact: 40 rad/s per ms), never does:
                # one received just after a speed sample would otherwise be taken at the speed sample's time
                announced = clock_pub is None or (not is_stamped[k] and log_ns + shift - clock_now < clock_step_ns)
                if not announced:
                    previous_due = due
                while not stop['now']:
                    now = time.monotonic()
                    if not announced and now >= announce:
                        clock_now = log_ns + shift
                        publish_clock(clock_now)
                        announced = True
                        next_clock = now + clock_period if clock_period else now
                        # woken late (a busy or stolen CPU): the message still goes out its lead after its clock,
                        # not at once, so it cannot overtake its clock to the node
                        due = max(due, now + (due - announce))
                    elif clock_period is not None and now >= next_clock:
                        # between messages the clock holds the last message's time: a node that takes a message
                        # late still takes it at its recorded time
                        publish_clock(clock_now)
                        next_clock = now + clock_period
                    if now >= due and announced:
                        break
                    wait = (due if announced else announce) - now
                    if clock_period is not None:
                        wait = min(wait, next_clock - now)
                    if wait > 0:
                        time.sleep(wait)      # no busy wait: the node under test shares the CPU
                if stop['now']:
                    break
                if shift and is_stamped[k]:
                    payload = _shift_stamp(payload, shift)
                pubs[k].publish(payload)
                sent += 1
            loops += 1
            if not args.loop:
                break
        # the last messages are best effort to the node: keep the participant until they are delivered (a
        # loaded subscriber read the last one after the replay had gone, and never got it)
        linger = time.monotonic() + LINGER_S
        while not stop['now'] and time.monotonic() < linger:
            executor.spin_once(timeout_sec=0.02)
    except ExternalShutdownException:
        pass
    finally:
        elapsed = time.monotonic() - wall_start
        print(f'bearing_replay: published {sent} messages ({loops} pass{"es" if loops != 1 else ""}, '
              f'{elapsed:.2f} s) from {args.recording}', file=sys.stderr)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if '--ros-args' in argv:                          # `ros2 run` passes ROS arguments: not ours
        argv = argv[:argv.index('--ros-args')]
    args = _parser().parse_args(argv)
    if args.event is None:
        if not args.recording:
            return _fail('give a recording (a .mcap file or a bag directory) or --event EVENT_ID --db PATH')
        if args.offline:
            return offline(args)
        return live(args)
    if args.recording:
        return _fail('--event replays the recording the life log names: give no recording')
    if args.start is not None or args.end is not None:
        return _fail('--event chooses the window itself (--pre, --post): no --start/--end')
    import tempfile
    from bearing_ros.events.errors import LifeLogError
    from bearing_ros.recording.mcap_reader import RecordingError
    with tempfile.TemporaryDirectory(prefix='bearing_replay_') as tmp:
        out_dir = None
        if args.offline:
            out_dir = Path(args.out) if args.out else None
        try:
            window, line = event_recording(args, out_dir if args.offline else Path(tmp))
        except (RecordingError, LifeLogError, OSError) as exc:
            return _fail(str(exc))
        print(f'bearing_replay: {line}', file=sys.stderr)
        args.recording = str(window)
        if args.offline:
            if args.out is None:
                args.out = str(window.parent / f'replay_{window.stem}')
            return offline(args)
        return live(args)


if __name__ == '__main__':
    sys.exit(main())
