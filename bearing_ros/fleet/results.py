"""The fleet's results: rows from the offline summaries, the journal they are appended to, the tables (ROS-free).

A *pair* is one re-simulation: one bearing of a recording (a recording may hold several, one per namespace) under one
bearing design; its key is (absolute recording path, namespace, bearing spec). The journal ``DIR/results.jsonl``
gets one JSON line per finished pair (``{"recording", "namespace", "bearing", "rows": [...]}``),
flushed and synced as each task completes, so an interrupted run leaves everything finished so far on disk.
``results.csv`` and ``results.parquet`` are rewritten from it (deduplicated by pair key) at the end of a run and
on Ctrl-C.

Rows: one per pair, or one per touchdown event when the summary has a non-empty ``events`` list (then each
event's fields, prefixed ``event_``, beside the pair fields). Which summary fields a row takes:
:data:`PAIR_FIELDS` always (None where the summary has none), and every field whose name starts with one of
:data:`EXTRA_PREFIXES` when the summary has it (the thermal and damage fields flow through without a change
here). A pair that failed has one row with ``error`` set and the model fields None.
"""
from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path
from typing import Any, Iterable

#: columns of every row, in this order
KEY_FIELDS = ('recording', 'namespace', 'bearing')
PAIR_FIELDS = ('reached_sync', 'time_to_sync', 'stall_speed', 'whirl_risk_seconds', 'heat_energy',
               'contact_heat_energy', 'peak_heat_rate', 'duration', 'messages_replayed', 'outside_validity_seconds',
               'first_invalid_reason')
#: summary fields taken when present (prefix match): temperatures, clearance, damage
EXTRA_PREFIXES = ('peak_temperature_', 'min_internal_clearance', 'damage')
EVENT_PREFIX = 'event_'
JOURNAL = 'results.jsonl'


def pair_key(recording: str | os.PathLike, namespace: str | None, bearing: str) -> tuple[str, str, str]:
    """(absolute recording path, namespace ('/drive_end'; '' for a recording whose bearings are not known: one that
    cannot be read), bearing spec)."""
    ns = '/' + str(namespace).strip('/') if namespace else ''
    return (os.path.abspath(recording), ns, str(bearing))


def _cell(value: Any) -> Any:
    """A value a table cell can hold: scalars as they are, anything else as JSON text."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if hasattr(value, 'item') and callable(value.item):      # a numpy scalar
        try:
            return value.item()
        except (TypeError, ValueError):
            pass
    return json.dumps(value, sort_keys=True, default=str)


def rows_from_summary(recording: str, bearing: str, summary: dict[str, Any],
                      namespace: str | None = None) -> list[dict[str, Any]]:
    """The result rows of one pair from the summary dict of :func:`bearing_ros.recording.offline.replay_offline`
    (the namespace is the summary's, else ``namespace``)."""
    base: dict[str, Any] = {'recording': str(recording), 'namespace': str(summary.get('namespace') or namespace or ''),
                            'bearing': str(bearing)}
    for name in PAIR_FIELDS:
        base[name] = _cell(summary.get(name))
    for name, value in summary.items():
        if name.startswith(EXTRA_PREFIXES) and name not in base:
            base[name] = _cell(value)
    base['bearing_name'] = _cell(summary.get('bearing'))
    base['error'] = ''
    events = summary.get('events')
    if not isinstance(events, list) or not events:
        return [base]
    rows = []
    for index, event in enumerate(events):
        row = dict(base)
        fields = event if isinstance(event, dict) else {'value': event}
        row[EVENT_PREFIX + 'index'] = index
        for name, value in fields.items():
            row[EVENT_PREFIX + str(name)] = _cell(value)
        rows.append(row)
    return rows


def error_row(recording: str, bearing: str, error: str, namespace: str | None = None) -> dict[str, Any]:
    row: dict[str, Any] = {'recording': str(recording), 'namespace': str(namespace or ''), 'bearing': str(bearing)}
    row.update({name: None for name in PAIR_FIELDS})
    row['bearing_name'] = None
    row['error'] = error or 'failed'
    return row


def record_failed(record: dict[str, Any]) -> bool:
    return any(row.get('error') for row in record['rows'])


class Journal:
    """Append-only JSON lines, one finished pair a line, flushed and synced per line."""

    def __init__(self, path: Path, fresh: bool = False):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.path, 'w' if fresh else 'a', encoding='utf-8')

    def append(self, record: dict[str, Any]) -> None:
        self._fh.write(json.dumps(record, sort_keys=True, allow_nan=True) + '\n')
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def record_key(record: dict[str, Any]) -> tuple[str, str, str]:
    """The pair key of a journal record (a record of a journal written before namespaces: namespace '')."""
    return pair_key(record['recording'], record.get('namespace'), record['bearing'])


def read_journal(path: Path) -> dict[tuple[str, str, str], dict[str, Any]]:
    """Pair key -> record, in the order the pairs first finished. A pair written twice (a retried task, a resumed
    run) counts once: a successful record wins over a failed one, else the later one; a failed record of a
    recording whose bearings were not known (namespace '') goes once the recording has records of its bearings.
    Lines that do not parse (the last line of a run killed while it wrote) are skipped."""
    records: dict[tuple[str, str], dict[str, Any]] = {}
    path = Path(path)
    if not path.is_file():
        return records
    with open(path, encoding='utf-8') as fh:
        for line in fh:
            line = line.strip()
            if not line:
                continue
            try:
                record = json.loads(line)
                key = record_key(record)
                rows = record['rows']
            except (ValueError, KeyError, TypeError):
                continue
            if not isinstance(rows, list) or not rows:
                continue
            old = records.get(key)
            if old is not None and not record_failed(old) and record_failed(record):
                continue
            records[key] = record
    # a recording that could not be read has one failed pair without a namespace; once it has been read (a resumed
    # run), the pairs of its bearings replace it
    named = {(r, b) for r, ns, b in records if ns}
    return {k: v for k, v in records.items() if k[1] or not record_failed(v) or (k[0], k[2]) not in named}


def table_rows(records: dict[tuple[str, str, str], dict[str, Any]]) -> list[dict[str, Any]]:
    return [row for record in records.values() for row in record['rows']]


def columns(rows: Iterable[dict[str, Any]]) -> list[str]:
    """Key fields, pair fields, then every other column in the order it first appears; ``error`` last."""
    cols = list(KEY_FIELDS) + list(PAIR_FIELDS)
    seen = set(cols)
    for row in rows:
        for name in row:
            if name not in seen:
                seen.add(name)
                cols.append(name)
    if 'error' in cols:
        cols.remove('error')
    cols.append('error')
    return cols


def _csv_text(value: Any) -> str:
    if value is None:
        return ''
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    return str(value)


def write_csv(path: Path, rows: list[dict[str, Any]], cols: list[str] | None = None) -> None:
    """CSV with a header; floats written with repr (they read back to the same bits), None as an empty cell."""
    cols = cols or columns(rows)
    tmp = Path(str(path) + '.tmp')
    with open(tmp, 'w', newline='', encoding='utf-8') as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for row in rows:
            w.writerow([_csv_text(row.get(c)) for c in cols])
    os.replace(tmp, path)


def write_parquet(path: Path, rows: list[dict[str, Any]], cols: list[str] | None = None) -> None:
    """Parquet (pyarrow), one column per field; a column whose values pyarrow cannot type together is text."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    cols = cols or columns(rows)
    arrays = []
    for c in cols:
        values = [row.get(c) for row in rows]
        try:
            arr = pa.array(values)
        except (pa.ArrowInvalid, pa.ArrowTypeError, TypeError, OverflowError):
            arr = pa.array([None if v is None else json.dumps(v) if not isinstance(v, str) else v
                            for v in values], pa.string())
        if c == 'error':
            arr = arr.cast(pa.string()) if len(arr) else pa.array([], pa.string())
        arrays.append(arr)
    table = pa.Table.from_arrays(arrays, names=cols)
    tmp = Path(str(path) + '.tmp')
    pq.write_table(table, tmp)
    os.replace(tmp, path)


def read_parquet_rows(path: Path) -> list[dict[str, Any]]:
    import pyarrow.parquet as pq
    return pq.read_table(path).to_pylist()
