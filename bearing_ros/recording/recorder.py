"""The recorder's policy, without ROS: one rosbag2 bag per run, split into parts, the idle modes and the pre-trigger
ring buffer, the ``max_log_bytes`` budget, the recovery of killed bags, and a full disk.

:class:`Recorder` is driven by its adapter (:class:`bearing_ros.nodes.recorder.NodeRecorder` on a node, or a test):
``add_topic`` once per topic, ``record(topic, cdr_bytes, log_ns, publish_ns)`` for every message (after the node
published or took it), ``note_contact(open)`` after every input and tick, ``apply({parameter: value})`` for a change
of its parameters (:mod:`.recorder_settings`), ``close()`` at the end. What it writes: :mod:`.bag_layout`; the
budget: :mod:`.retention`; killed bags: :mod:`.bag_recovery`; the file format: :mod:`.mcap_writer`.

Failures never raise into the caller: the recorder stops, :meth:`Recorder.problems` names the failure (the node
turns it into a WARN in /diagnostics) and monitoring goes on. A full disk (ENOSPC, EDQUOT, or EFBIG: the file-size
limit of the process) suspends the recording instead of ending it: every :data:`RESUME_CHECK_PERIOD_S` (at the next
``note_contact``) the free space of log_dir is looked at, and once it has :data:`RESUME_FREE_BYTES` the part the disk
cut is finished (its complete chunks kept, summary and footer written) and the recording goes on in the next part of
the same bag; ``apply({'record': True})`` resumes at once.
"""
from __future__ import annotations

import dataclasses
import errno
import json
import shutil
import threading
import time
from collections import deque
from pathlib import Path
from typing import Any, Callable, Mapping

from .bag_layout import part_custom_data, part_path, run_path, write_bag_metadata
from .bag_recovery import finished_part, recover_killed_bags
from .mcap_writer import McapWriter
from .recorder_settings import (BUDGET_PERIOD_NS, IDLE_FLUSH_PERIOD_S, PARAMETERS, check_parameter,
                                default_settings)
from .retention import LogPart, budget_problem, enforce_log_budget

#: the errors of a full disk: no space, the quota, the process's file-size limit (RLIMIT_FSIZE)
DISK_FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG})
#: how often a recording suspended by a full disk looks at the free space of log_dir, s (monotonic)
RESUME_CHECK_PERIOD_S = 1.0
#: the free bytes of log_dir that resume a recording suspended by a full disk (a few flush periods of a 1 kHz
#: full-rate recording, about 60 KB/s compressed): less would open a part that fails again at once
RESUME_FREE_BYTES = 1 << 20
DIAGNOSTIC_ARRAY = 'diagnostic_msgs/msg/DiagnosticArray'


@dataclasses.dataclass
class RecordedTopic:
    """A topic the recorder records: its resolved name, type, whether messages of its type have a header, the QoS
    profiles to record when the ROS graph reports none, and its channel in the part being written (``handle``: None
    while nothing is recorded, which is what the adapter's fast path looks at)."""

    name: str
    type_name: str
    has_header: bool = False
    fallback_qos: list | None = None
    handle: Any = None        # the writer's Topic of the current part
    always: bool = False      # recorded whatever record_idle says (/diagnostics)
    idle_count: int = 0       # messages of this topic since the last one kept while idle (decimated)


@dataclasses.dataclass
class Suspension:
    """A recording suspended by a full disk: why, since when (monotonic s)."""

    reason: str
    since_s: float


@dataclasses.dataclass
class CutPart:
    """A part a full disk cut (its writer failed): finished once there is space again, or when the bag closes."""

    path: Path
    index: int
    contact: bool
    touchdowns: int


class Recorder:
    """One node's recording (module docstring). ``settings``: values of the recorder parameters (missing ones at
    their defaults; each checked, RecorderParameterError for one out of range). ``metadata()``: the node's
    ``bearing_ros`` record (node, namespace, bearing, settings, ...), asked for at each part; ``clock_ns()``: the log
    time of what is recorded without one; ``log(message, level)`` ('info', 'warn', 'error');
    ``on_part_deleted(part)``: called (from the budget's thread) for each part the budget deletes that held a
    touchdown or whose contents were not known; ``offered_qos(topic)``: the publishers' QoS profiles the graph
    reports for a topic, read when its first message is recorded."""

    def __init__(self, settings: Mapping[str, Any] | None = None, metadata: Callable[[], dict] | None = None,
                 clock_ns: Callable[[], int] = time.time_ns, log: Callable[[str, str], None] | None = None,
                 on_part_deleted: Callable[[LogPart], None] | None = None, flush_period_s: float = 0.5,
                 offered_qos: Callable[[RecordedTopic], list] | None = None):
        self._cfg: dict[str, Any] = default_settings()
        for name, value in (settings or {}).items():
            self._cfg[name] = check_parameter(name, value)
        self._metadata_of = metadata or dict
        self.clock_ns = clock_ns
        self._log_fn = log
        self._on_part_deleted = on_part_deleted
        self._offered_qos_of = offered_qos
        self._flush_period_s = flush_period_s
        self._topics: list[RecordedTopic] = []
        self._writer: McapWriter | None = None
        self._error: str | None = None
        self.path: Path | None = None          # the part being written (the last one once closed)
        self.files: list[Path] = []            # every part written, in order
        self.deleted: list[Path] = []          # parts the max_log_bytes budget deleted
        self._pending_change: tuple[int, str] | None = None
        self._contact = False
        # parts of the current bag
        self._lock = threading.Lock()          # _parts, _closers
        self._parts: list[dict] = []           # closed parts: McapWriter.part_stats() + index, contact, touchdowns
        self._closers: list[threading.Thread] = []
        self._bag: Path | None = None
        self._part = 0
        self._part_t0: int | None = None
        self._part_contact = False
        self._part_touchdowns = 0
        # a full disk
        self._suspended: Suspension | None = None
        self._cut_parts: list[CutPart] = []    # parts a full disk cut, to finish
        self._next_resume_check_s = 0.0
        self.gaps = 0                          # times a full disk suspended the recording, this run
        # idle recording
        self._ring: deque = deque()            # (log ns, topic, data, publish ns) of the last pre_trigger_time
        self.idle_skipped = 0                  # idle messages not recorded (decimated away, or out of the ring)
        # budget
        self._budget_lock = threading.Lock()
        self._budget_problem: str | None = None
        self._budget_over = 0                  # bytes over max_log_bytes after the last pass
        self.touchdown_parts_deleted = 0       # parts with touchdowns (or not known) the budget deleted, this run
        self._touchdown_part_last: Path | None = None
        self._budget_next_ns = 0
        self._record_on = bool(self._cfg['record'])
        self._log_dir = str(self._cfg['log_dir'])
        self._apply_cfg()

    # --- settings ------------------------------------------------------------------------------------------------
    def _apply_cfg(self) -> None:
        """The settings as the hot path reads them."""
        cfg = self._cfg
        self._idle_mode = None if cfg['record_idle'] == 'full' else cfg['record_idle']
        self._decimation = int(cfg['idle_decimation'])
        self._pre_ns = int(round(cfg['pre_trigger_time'] * 1e9))
        self._split_ns = int(round(cfg['max_file_duration'] * 1e9))
        self._split_bytes = int(cfg['max_file_size'])
        self._budget_bytes = int(cfg['max_log_bytes'])

    def setting(self, name: str) -> Any:
        """The value of recorder parameter ``name`` in use."""
        return self._cfg[name]

    @property
    def log_dir(self) -> str:
        return self._log_dir

    def apply(self, changes: Mapping[str, Any]) -> None:
        """New values of recorder parameters (each checked: RecorderParameterError for one out of range).
        ``record``: false closes the bag, true starts a new one (or, while a full disk suspends the recording,
        resumes it in the next part); a new ``log_dir`` starts a new bag there; ``max_log_bytes`` applies the
        budget at once, with its own count of deleted touchdown parts; the others apply from the next message."""
        values = {name: check_parameter(name, value) for name, value in changes.items()}
        restart = budget = False
        for name, value in values.items():
            if name == 'record':
                restart = 'resume' if value and self._record_on and self._suspended is not None else True
                self._record_on = value
            elif name == 'log_dir':
                if value != self._log_dir:
                    self._log_dir = value
                    restart = True
            else:
                if name == 'record_idle' and value == 'full' and self._ring:
                    self._flush_ring()
                if name == 'max_log_bytes':
                    budget = True
                    self.touchdown_parts_deleted = 0          # a new budget: its own count
                    self._touchdown_part_last = None
                self._cfg[name] = value
                self._apply_cfg()
                self._apply_flush_period()
                if not self._pre_ns:
                    self.idle_skipped += len(self._ring)
                    self._ring.clear()
        self._cfg['record'], self._cfg['log_dir'] = self._record_on, self._log_dir
        if restart == 'resume':
            self._resume(force=True)
        elif restart:
            if self._record_on:
                self.start()
            else:
                self.stop()
                self._error = None
                self._suspended = None
        elif budget and self._writer is not None:
            self._budget_async()

    def note_parameter_change(self, t_ns: int, changes: Mapping[str, Any]) -> None:
        """Other parameters of the node changed at ``t_ns``: a ``bearing_ros_parameters`` record (the changes, the
        bearing and settings as they are then) goes with the next recorded message."""
        if self._writer is not None:
            self._pending_change = (t_ns, json.dumps(dict(changes), default=str, sort_keys=True))

    def _note_change(self) -> None:
        (t_ns, changes), self._pending_change = self._pending_change, None
        meta = self._metadata_of()
        self._writer.queue_metadata('bearing_ros_parameters', {
            'time_ns': str(t_ns), 'changes': changes, **{k: meta[k] for k in ('bearing', 'settings') if k in meta}})

    def _flush_period_now(self) -> float:
        """The writer's flush period, s: the node's while a touchdown is open or everything is recorded, at least
        :data:`~.recorder_settings.IDLE_FLUSH_PERIOD_S` while idle with record_idle 'decimated' or 'none'."""
        if self._idle_mode is not None and not self._contact:
            return max(self._flush_period_s, IDLE_FLUSH_PERIOD_S)
        return self._flush_period_s

    def _apply_flush_period(self) -> None:
        writer = self._writer
        if writer is not None and writer.flush_period_s != self._flush_period_now():
            writer.set_flush_period(self._flush_period_now())

    # --- topics --------------------------------------------------------------------------------------------------
    def add_topic(self, name: str, type_name: str, has_header: bool = False,
                  fallback_qos: list | None = None) -> RecordedTopic:
        """A topic to record (its resolved name and ``pkg/msg/Type``); /diagnostics is recorded whatever
        record_idle says. ``fallback_qos``: the profiles recorded when the graph reports no publisher."""
        topic = RecordedTopic(name, type_name, has_header, fallback_qos, always=type_name == DIAGNOSTIC_ARRAY)
        self._topics.append(topic)
        if self._writer is not None:
            self._register(self._writer, topic)
        return topic

    def _register(self, writer: McapWriter, topic: RecordedTopic) -> None:
        previous = topic.handle
        topic.handle = writer.add_topic(topic.name, topic.type_name,
                                        previous.offered_qos_profiles if previous is not None else None)

    def _offered_qos(self, topic: RecordedTopic) -> list:
        profiles = []
        if self._offered_qos_of is not None:
            try:
                profiles = list(self._offered_qos_of(topic))
            except Exception:  # noqa: BLE001 - the graph is a nicety: the fallback
                profiles = []
        return profiles or list(topic.fallback_qos or [])

    # --- files ---------------------------------------------------------------------------------------------------
    def _metadata(self) -> dict[str, str]:
        meta = {k: v if isinstance(v, str) else json.dumps(v) for k, v in self._metadata_of().items()}
        meta['part'] = str(self._part)
        meta['record_idle'] = self._cfg['record_idle']
        return meta

    def _open(self, path: Path) -> McapWriter | None:
        """A new part's writer (None, with the error set or the recording suspended, if it cannot be opened: a file
        it began holds nothing yet and is removed)."""
        made: list[McapWriter] = []
        try:
            writer = McapWriter(path, flush_period_s=self._flush_period_now(),
                                metadata={'bearing_ros': self._metadata()},
                                on_error=lambda message: self._writer_failed(made[0] if made else None, message))
        except Exception as exc:  # noqa: BLE001 - the recorder must never stop the node
            self._set_error(f'cannot record to {path.parent}: {exc}')
            return None
        made.append(writer)
        if writer.error is not None:
            writer.close()
            try:
                if path.is_file():
                    path.unlink()
            except OSError:
                pass
            self._failed(writer.error, writer.error_errno)
            return None
        return writer

    def start(self) -> Path | None:
        """Open a new bag in log_dir (closing the current one). None (and ``problems()``) if it cannot."""
        self.stop()
        self._error = None
        self._suspended = None
        self.gaps = 0
        self._budget_problem = None
        self._budget_over = 0
        self.touchdown_parts_deleted = 0
        self._touchdown_part_last = None
        self._part = 0
        try:
            path = run_path(self._log_dir)
        except Exception as exc:  # noqa: BLE001
            self._set_error(f'cannot record to {self._log_dir}: {exc}')
            return None
        with self._lock:
            self._parts = []
        self._bag = path.parent
        self._part_contact = self._contact
        self._part_touchdowns = 0
        if not self._begin_part(path):
            return None
        self._log(f'recording to {path}')
        threading.Thread(target=self._start_pass, args=(self._log_dir, path.parent), name='recording-recover',
                         daemon=True).start()
        return path

    def _begin_part(self, path: Path) -> bool:
        """Open part ``path`` of the bag and record into it from now on."""
        writer = self._open(path)
        if writer is None:
            return False
        for topic in self._topics:
            topic.handle = None
            topic.idle_count = 0
        self._writer = writer                   # before the handles: a handle set means a writer to write to
        for topic in self._topics:
            self._register(writer, topic)
        self._part_t0 = None
        self._ring.clear()
        self.path = path
        self.files.append(path)
        self._budget_next_ns = 0
        return True

    def _start_pass(self, log_dir: str, bag: Path) -> None:
        """When a run starts: the bags of killed recorders in log_dir made readable (:func:`recover_killed_bags`),
        then the budget."""
        with self._budget_lock:
            try:
                recover_killed_bags(log_dir, current_bag=bag, log=self._log)
            except Exception as exc:  # noqa: BLE001 - never into the node
                self._log(f'recording: recovering the bags of killed recorders in {log_dir} failed: {exc}', 'error')
        if self._budget_bytes:
            self.enforce_budget()

    def _part_info(self) -> dict:
        return {'index': self._part, 'contact': bool(self._part_contact), 'touchdowns': self._part_touchdowns}

    def _finish_part(self, writer: McapWriter, info: dict) -> tuple[dict, str | None]:
        """Close a part: its ``bearing_ros_part`` record and rosbag2 custom data say whether it holds a touchdown."""
        writer.custom_data = part_custom_data(info['contact'], info['touchdowns'])
        writer.queue_metadata('bearing_ros_part', {'part': str(info['index']), **{
            k.split('.', 1)[1]: v for k, v in writer.custom_data.items()}, 'record_idle': self._cfg['record_idle']})
        error = writer.close()
        stats = writer.part_stats()
        stats.update(info)
        return stats, error

    def _split(self) -> bool:
        """Close the part being written (in a thread: the caller only opens the next one) and go on in
        ``<bag>_<k+1>.mcap``."""
        old = self._writer
        info = self._part_info()
        self._part += 1
        path = part_path(self._bag, self._part)
        writer = self._open(path)
        if writer is None:
            self._part -= 1
            if self._suspended is None:
                self.stop()
            return False
        self._writer = writer
        for topic in self._topics:
            self._register(writer, topic)
        self.path = path
        self.files.append(path)
        self._part_t0 = None
        self._part_contact = self._contact
        self._part_touchdowns = 0
        self._in_thread(f'close:{old.path.name}', self._close_part, old, info)
        return True

    def _in_thread(self, name: str, target, *args) -> None:
        thread = threading.Thread(target=target, args=args, name=name, daemon=True)
        with self._lock:
            self._closers = [t for t in self._closers if t.is_alive()] + [thread]
        thread.start()

    def _close_part(self, writer: McapWriter, info: dict) -> None:
        try:
            stats, error = self._finish_part(writer, info)
            if error and writer.error_errno in DISK_FULL_ERRNOS:
                self._cut_parts.append(CutPart(writer.path, info['index'], info['contact'], info['touchdowns']))
            else:
                self._add_part(stats)
            if error:
                self._failed(error, writer.error_errno)
            if self._budget_bytes:
                self.enforce_budget()
        except Exception as exc:  # noqa: BLE001 - a closing thread must not die silently
            self._set_error(f'closing {writer.path} failed: {exc}')

    def _add_part(self, stats: dict) -> None:
        with self._lock:
            self._parts.append(stats)
            self._parts.sort(key=lambda p: p['index'])

    def join_closers(self, timeout_s: float = 30.0) -> None:
        """Wait for the parts being closed (and finished after a full disk) in their threads."""
        with self._lock:
            closers, self._closers = self._closers, []
        for t in closers:
            if t is not threading.current_thread():
                t.join(timeout=timeout_s)

    def flush(self) -> None:
        """Write the chunk in memory to the part now (the writer's thread does it every flush period)."""
        writer = self._writer
        if writer is not None:
            writer.flush()

    def stop(self) -> None:
        """Close the bag: the part being written, then metadata.yaml listing every part; the budget once more."""
        if self._pending_change is not None and self._writer is not None:
            self._note_change()
        writer, self._writer = self._writer, None
        for topic in self._topics:
            topic.handle = None
        self._ring.clear()
        self._suspended = None
        if writer is None and not self._cut_parts:
            self.join_closers()
            return
        error = None
        if writer is not None:
            stats, error = self._finish_part(writer, self._part_info())
            if error and writer.error_errno in DISK_FULL_ERRNOS:
                self._cut_parts.append(CutPart(writer.path, self._part, bool(self._part_contact),
                                               self._part_touchdowns))
                error = None
            else:
                self._add_part(stats)
        self.join_closers()
        self._finish_cut_parts()
        with self._lock:
            parts = sorted(self._parts, key=lambda p: p['index'])
            self._parts = []
        bag = self._bag
        if error is None and parts:
            try:
                write_bag_metadata(bag, parts)
            except OSError as exc:
                error = f'cannot write {bag / "metadata.yaml"}: {exc.strerror or exc}'
        if error:
            self._set_error(error)
        elif parts:
            count = sum(p['message_count'] for p in parts)
            self._log(f'recorded {count} messages to {bag}' + (f' in {len(parts)} parts' if len(parts) > 1 else ''))
        if self._budget_bytes:
            self.enforce_budget()

    def close(self) -> None:
        """Finalise the recording (the node's shutdown)."""
        self.stop()

    @property
    def bag_dir(self) -> Path | None:
        """The bag directory of the run (being) recorded."""
        return self._bag

    @property
    def writer(self) -> McapWriter | None:
        """The writer of the part being written (None while nothing is recorded)."""
        return self._writer

    # --- a full disk ---------------------------------------------------------------------------------------------
    def _failed(self, message: str, code: int | None) -> None:
        """A writer failed: a full disk suspends the recording (:meth:`_resume` goes on in a new part), anything
        else stops it."""
        if code not in DISK_FULL_ERRNOS or not self._record_on:
            self._set_error(message)
            return
        if self._suspended is not None:
            return
        self._suspended = Suspension(message, time.monotonic())
        self._next_resume_check_s = time.monotonic() + RESUME_CHECK_PERIOD_S
        self.gaps += 1
        self._log(f'recording suspended: {message}; monitoring goes on, and the recording resumes in a new part once '
                  f'{self._log_dir} has {RESUME_FREE_BYTES} bytes free (or on record:=true)', 'error')

    def _writer_failed(self, writer: McapWriter | None, message: str) -> None:
        """A writer's ``on_error`` (from the thread that hit the failure). The part being written: a full disk
        suspends the recording and the part is finished later; a part being closed: :meth:`_close_part` says."""
        if writer is None or writer is not self._writer:
            return
        self._failed(message, writer.error_errno)
        if self._suspended is not None:
            self._cut_parts.append(CutPart(writer.path, self._part, bool(self._part_contact), self._part_touchdowns))
            self._drop_writer()

    def _drop_writer(self) -> None:
        """Nothing more goes to the writer a full disk stopped (the handles first: the adapter's fast path)."""
        for topic in self._topics:
            topic.handle = None
        self._writer = None
        self._ring.clear()

    def _free_bytes(self) -> int:
        try:
            return shutil.disk_usage(self._log_dir).free
        except OSError:
            return 0

    def _resume(self, force: bool = False) -> None:
        """A recording suspended by a full disk goes on in the next part of its bag when log_dir has
        :data:`RESUME_FREE_BYTES` free (at once with ``force``); the parts the disk cut are finished in a thread."""
        suspended = self._suspended
        if suspended is None or (not force and self._free_bytes() < RESUME_FREE_BYTES):
            return
        self._suspended = None
        writer = self._writer
        if writer is not None and writer.error is None:
            pass                                # a split could not open the next part: the next write splits
        elif self._bag is None:
            self.start()
            return
        else:
            self._drop_writer()
            self._part += 1
            self._part_contact = self._contact
            self._part_touchdowns = 0
            if not self._begin_part(part_path(self._bag, self._part)):
                return                          # suspended again (or failed)
        gap = time.monotonic() - suspended.since_s
        self._log(f'recording resumed in {self.path} after {gap:.1f} s (suspended: {suspended.reason})', 'warn')
        self._in_thread('finish:cut-parts', self._finish_cut_parts)

    def _finish_cut_parts(self) -> None:
        """The parts a full disk cut, made complete files (their complete chunks kept) and listed with the bag's
        parts; one that cannot be finished is left for the next start's recovery."""
        while self._cut_parts:
            try:
                cut = self._cut_parts.pop(0)
            except IndexError:                  # taken by another thread meanwhile
                break
            if not cut.path.is_file():
                continue
            try:
                stats = finished_part(cut.path, self._log, cut.contact, cut.touchdowns, cause='stopped by a full disk')
            except Exception as exc:  # noqa: BLE001
                self._log(f'recording: {cut.path}, cut by a full disk, cannot be finished: {exc}', 'warn')
                continue
            stats['index'] = cut.index
            self._add_part(stats)

    # --- budget ------------------------------------------------------------------------------------------------
    def _budget_async(self) -> None:
        threading.Thread(target=self.enforce_budget, name='recording-budget', daemon=True).start()

    def enforce_budget(self) -> list[Path]:
        """Apply ``max_log_bytes`` to log_dir now (see :func:`~.retention.enforce_log_budget`); the parts deleted."""
        limit = self._budget_bytes
        if not limit:
            self._budget_problem = None
            return []
        with self._budget_lock:
            writer = self._writer
            bag = self._bag if writer is not None else None       # a closed bag is one of log_dir's like any
            with self._lock:
                live = [LogPart(bag / p['path'], p['size'], p['starting_time_ns'], bool(p['contact']), live=True,
                                duration_ns=p['duration_ns'], touchdowns=p['touchdowns'])
                        for p in self._parts] if bag is not None else []
            open_bytes = writer.file_size if writer is not None else 0
            try:
                deleted, over = enforce_log_budget(self._log_dir, limit, current_bag=bag, current_parts=live,
                                                   open_bytes=open_bytes, log=self._log, on_delete=self._part_deleted)
            except Exception as exc:  # noqa: BLE001 - never into the node
                self._budget_problem = f'recording budget: {exc}'
                return []
            if deleted:
                gone = {p.name for p in deleted if bag is not None and p.parent == bag}
                with self._lock:
                    self._parts = [p for p in self._parts if p['path'] not in gone]
                self.deleted.extend(deleted)
            self._budget_over = over
            self._budget_problem = budget_problem(limit, self.touchdown_parts_deleted, self._touchdown_part_last,
                                                  over)
            return deleted

    def _part_deleted(self, part: LogPart) -> None:
        """The budget deleted ``part``: counted (and told to ``on_part_deleted``) if it held a touchdown."""
        if part.contact is False:
            return
        self.touchdown_parts_deleted += 1
        self._touchdown_part_last = part.path
        if self._on_part_deleted is not None:
            try:
                self._on_part_deleted(part)
            except Exception as exc:  # noqa: BLE001 - a reporting callback must not stop the budget
                self._log(f'recording budget: on_part_deleted failed: {exc}', 'error')

    # --- recording ---------------------------------------------------------------------------------------------
    def record(self, topic: RecordedTopic, data: bytes, t_ns: int | None = None, stamp: int | None = None) -> None:
        """Record the CDR bytes ``data`` of ``topic`` at log time ``t_ns`` (None: :attr:`clock_ns` now) with publish
        time ``stamp`` (None: the log time).

        While no touchdown is open and record_idle is not 'full': the idle_decimation-th message of each topic is
        written ('decimated'), the others go to the pre-trigger ring buffer (written when a contact starts)."""
        if topic.handle is None:
            return
        try:
            if t_ns is None:
                t_ns = self.clock_ns()
            if self._idle_mode is not None and not self._contact and not topic.always:
                if self._idle_mode == 'decimated':
                    topic.idle_count += 1
                    if topic.idle_count >= self._decimation:
                        topic.idle_count = 0
                        self._write(topic, data, t_ns, stamp)
                        return
                if self._pre_ns:
                    ring = self._ring
                    ring.append((t_ns, topic, data, stamp))
                    cutoff = t_ns - self._pre_ns
                    while ring[0][0] < cutoff:
                        ring.popleft()
                        self.idle_skipped += 1
                else:
                    self.idle_skipped += 1
                return
            self._write(topic, data, t_ns, stamp)
        except Exception as exc:  # noqa: BLE001 - never into the node's callback
            self._set_error(f'recording {topic.name} failed: {exc}')
            self.stop()

    def _write(self, topic: RecordedTopic, data: bytes, t_ns: int, stamp: int | None) -> None:
        writer = self._writer
        if writer is None:
            return
        if self._part_t0 is None:
            self._part_t0 = t_ns
        elif ((self._split_ns and t_ns - self._part_t0 >= self._split_ns)
              or (self._split_bytes and writer.file_size >= self._split_bytes)):
            if not self._split():
                return
            writer = self._writer
            self._part_t0 = t_ns
        if not self._write_message(writer, topic, data, t_ns, stamp):
            return
        if self._pending_change is not None:
            self._note_change()
        if self._budget_bytes and t_ns >= self._budget_next_ns:
            if self._budget_next_ns:
                self._budget_async()
            self._budget_next_ns = t_ns + BUDGET_PERIOD_NS

    def _write_message(self, writer, topic, data, t_ns: int, stamp) -> bool:
        """One message into ``writer`` on ``topic``'s channel (its offered QoS profiles set with its first
        message). False: the topic has no channel."""
        handle = topic.handle
        if handle is None:
            return False
        if not handle.emitted and not handle.offered_qos_profiles:
            handle.offered_qos_profiles = self._offered_qos(topic)
        writer.write(handle, data, t_ns, stamp)
        return True

    def _flush_ring(self) -> None:
        """The pre-trigger messages, in log-time order, into the part being written."""
        ring = sorted(self._ring, key=lambda e: e[0])
        self._ring.clear()
        writer = self._writer
        if writer is None:
            return
        try:
            for t_ns, topic, data, stamp in ring:
                self._write_message(writer, topic, data, t_ns, stamp)
            if self._part_t0 is None and ring:
                self._part_t0 = ring[0][0]
        except Exception as exc:  # noqa: BLE001
            self._set_error(f'recording the pre-trigger buffer failed: {exc}')
            self.stop()

    def note_contact(self, active: bool) -> None:
        """The node's touchdown state (a contact session open, the monitor's touchdown rule), told after every
        input and tick: what the recording keeps at full rate and which parts hold a touchdown. A contact that
        starts writes the pre-trigger ring buffer first. A recording suspended by a full disk looks here, at most
        every :data:`RESUME_CHECK_PERIOD_S`, whether it can resume."""
        if self._suspended is not None and time.monotonic() >= self._next_resume_check_s:
            self._next_resume_check_s = time.monotonic() + RESUME_CHECK_PERIOD_S
            self._resume()
        if active:
            if not self._contact:
                self._contact = True
                if self._writer is not None:
                    self._part_contact = True
                    self._part_touchdowns += 1
                    if self._ring:
                        self._flush_ring()
                    self._apply_flush_period()        # the touchdown at the node's flush period, from now
        elif self._contact:
            self._contact = False
            self._apply_flush_period()

    # --- status ------------------------------------------------------------------------------------------------
    def _log(self, message: str, level: str = 'info') -> None:
        if self._log_fn is not None:
            self._log_fn(message, level)

    def _set_error(self, message: str) -> None:
        if self._error is None:
            self._error = message
            self._log(f'recording stopped: {message}', 'error')

    @property
    def error(self) -> str | None:
        w = self._writer
        return self._error or (w.error if w is not None else None)

    @property
    def suspended(self) -> Suspension | None:
        """Why and since when a full disk suspends the recording (None while it does not)."""
        return self._suspended

    @property
    def recording(self) -> bool:
        return self._writer is not None and self._writer.error is None

    def problems(self) -> list[str]:
        """['recording failed: <reason>'] while recording was asked for and does not work, or 'recording
        suspended: ...' while a full disk holds it; the budget's problem (parts holding touchdowns deleted in this
        run, log_dir over max_log_bytes in what is kept); else []."""
        out = []
        if self._record_on:
            suspended = self._suspended
            err = self.error
            if suspended is not None:
                out.append(f'recording suspended: {suspended.reason}; it resumes in a new part once {self._log_dir} '
                           f'has {RESUME_FREE_BYTES} bytes free (or on record:=true)')
            elif err:
                out.append(f'recording failed: {err}')
            if self._budget_problem:
                out.append(self._budget_problem)
        return out

    def diagnostic_values(self) -> dict[str, str]:
        w = self._writer
        err = self.error
        if self._suspended is not None:
            state = 'suspended'
            err = self._suspended.reason
        elif w is not None and err is None:
            state = 'on'
        elif err:
            state = 'failed'
        else:
            state = 'off'
        return {'recording': state, 'recording_file': str(self.path) if (self.path and state != 'off') else 'none',
                'recorded_messages': str(w.message_count if w is not None else 0),
                'recording_dropped': str(w.dropped if w is not None else 0),
                'recording_error': err or 'none',
                'recording_part': str(self._part if (w is not None or self._suspended) else 0),
                'recording_gaps': str(self.gaps),
                'recording_idle': self._cfg['record_idle'],
                'recording_idle_skipped': str(self.idle_skipped),
                'recording_touchdown_parts_deleted': str(self.touchdown_parts_deleted)}


__all__ = ['DISK_FULL_ERRNOS', 'PARAMETERS', 'RESUME_CHECK_PERIOD_S', 'RESUME_FREE_BYTES', 'RecordedTopic',
           'CutPart', 'Recorder', 'Suspension']
