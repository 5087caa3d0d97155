"""Per-design summary of a fleet run (``DIR/summary.json``) and the side-by-side plot (``DIR/fleet.png``).

A *touchdown* is a result row: one per pair, or one per event once the summaries have events. For each design
(bearing spec):

- ``pairs``, ``failed_pairs``, ``touchdowns`` (rows of the pairs that worked);
- ``reached_sync_fraction``: touchdowns that reached sync / touchdowns;
- ``stalls`` and ``worst_stall``: the stall with the lowest race speed (rad/s, its recording and namespace), null
  if none;
- ``total_heat_energy`` / ``total_contact_heat_energy`` (J, over all the pairs), ``max_peak_heat_rate`` (W),
  ``total_whirl_risk_seconds``, ``max_time_to_sync`` (s);
- ``worst_temperature``: the highest ``peak_temperature_*`` of any row (K) and which one (null until the thermal
  model writes them); ``total_damage``: the sum of ``damage`` (null until the damage model writes it).

An event field (``event_<name>``) is used where a row has it, the pair's field otherwise; a pair-level total
(heat energy, damage) is counted once per pair, not once per event row.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from .discover import bearing_label
from .results import EVENT_PREFIX, record_failed

TEMPERATURE_PREFIX = 'peak_temperature_'


def _value(row: dict[str, Any], name: str):
    v = row.get(EVENT_PREFIX + name)
    return row.get(name) if v is None else v


def _number(v) -> float | None:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None


def _pair_total(records: list[dict[str, Any]], name: str) -> float | None:
    """Sum over pairs of the field: per-event values where the events have it, the pair's value once otherwise."""
    total, any_value = 0.0, False
    for record in records:
        rows = record['rows']
        events = [_number(r.get(EVENT_PREFIX + name)) for r in rows]
        if any(v is not None for v in events):
            values = [v for v in events if v is not None]
        else:
            values = [_number(rows[0].get(name))]
        for v in values:
            if v is not None:
                total += v
                any_value = True
    return total if any_value else None


def design_summary(spec: str, records: list[dict[str, Any]]) -> dict[str, Any]:
    ok = [r for r in records if not record_failed(r)]
    rows = [row for r in ok for row in r['rows']]
    touchdowns = len(rows)
    synced = sum(1 for row in rows if _value(row, 'reached_sync') is True)
    stalls = [(float(_value(row, 'stall_speed')), row['recording'], row.get('namespace') or '') for row in rows
              if _number(_value(row, 'stall_speed')) is not None]
    worst_stall = min(stalls) if stalls else None
    temps = [(float(v), name, row['recording'], row.get('namespace') or '') for row in rows
             for name, v in row.items()
             if (name.startswith(TEMPERATURE_PREFIX) or name.startswith(EVENT_PREFIX + TEMPERATURE_PREFIX))
             and _number(v) is not None]
    worst_temp = max(temps) if temps else None

    def extreme(name, fn):
        values = [_number(_value(row, name)) for row in rows]
        values = [v for v in values if v is not None]
        return fn(values) if values else None

    return {
        'bearing': spec,
        'label': bearing_label(spec),
        'pairs': len(records),
        'failed_pairs': len(records) - len(ok),
        'touchdowns': touchdowns,
        'reached_sync': synced,
        'reached_sync_fraction': synced / touchdowns if touchdowns else None,
        'stalls': len(stalls),
        'worst_stall': ({'stall_speed': worst_stall[0], 'recording': worst_stall[1], 'namespace': worst_stall[2]}
                        if worst_stall else None),
        'total_heat_energy': _pair_total(ok, 'heat_energy'),
        'total_contact_heat_energy': _pair_total(ok, 'contact_heat_energy'),
        'max_peak_heat_rate': extreme('peak_heat_rate', max),
        'total_whirl_risk_seconds': _pair_total(ok, 'whirl_risk_seconds'),
        'max_time_to_sync': extreme('time_to_sync', max),
        'worst_temperature': ({'temperature': worst_temp[0], 'field': worst_temp[1], 'recording': worst_temp[2],
                               'namespace': worst_temp[3]} if worst_temp else None),
        'total_damage': _pair_total(ok, 'damage'),
    }


def fleet_summary(records: dict[tuple[str, str, str], dict[str, Any]], bearings: list[str]) -> dict[str, Any]:
    """{'designs': {spec: design summary}, 'pairs', 'failed_pairs', 'recordings', 'bearings' (recorded bearings:
    distinct (recording, namespace))} over the journal's records; designs in the order of ``bearings`` (then any
    other design found in the records)."""
    by_design: dict[str, list[dict[str, Any]]] = {b: [] for b in bearings}
    for (_, _, spec), record in records.items():
        by_design.setdefault(spec, []).append(record)
    designs = {spec: design_summary(spec, recs) for spec, recs in by_design.items()}
    return {
        'designs': designs,
        'pairs': len(records),
        'failed_pairs': sum(1 for r in records.values() if record_failed(r)),
        'recordings': len({k[0] for k in records}),
        'bearings': len({k[:2] for k in records}),
        'errors': [{'recording': r['recording'], 'namespace': r.get('namespace') or '', 'bearing': r['bearing'],
                    'error': r['rows'][0].get('error')} for r in records.values() if record_failed(r)],
    }


def write_summary(path: Path, summary: dict[str, Any]) -> None:
    tmp = Path(str(path) + '.tmp')
    tmp.write_text(json.dumps(summary, indent=2, sort_keys=True) + '\n')
    os.replace(tmp, path)


#: panels of fleet.png: (design summary key, title, how to read a value)
PANELS = (
    ('reached_sync_fraction', 'touchdowns that reached sync', lambda d: d['reached_sync_fraction']),
    ('worst_stall', 'worst stall: lowest stall speed [rad/s]',
     lambda d: d['worst_stall']['stall_speed'] if d['worst_stall'] else None),
    ('total_heat_energy', 'total heat energy into the bearing [J]', lambda d: d['total_heat_energy']),
    ('max_peak_heat_rate', 'highest peak heat rate [W]', lambda d: d['max_peak_heat_rate']),
    ('total_whirl_risk_seconds', 'total time at whirl risk [s]', lambda d: d['total_whirl_risk_seconds']),
    ('max_time_to_sync', 'longest time to sync [s]', lambda d: d['max_time_to_sync']),
    ('worst_temperature', 'worst peak temperature [K]',
     lambda d: d['worst_temperature']['temperature'] if d['worst_temperature'] else None),
    ('total_damage', 'total damage', lambda d: d['total_damage']),
)


def plot_fleet(path: Path, summary: dict[str, Any]) -> None:
    """Bar charts of the designs side by side, one panel per figure of merit (panels with no value are left out)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    designs = list(summary['designs'].values())
    labels = [d['label'] for d in designs]
    panels = [(title, [get(d) for d in designs]) for _, title, get in PANELS
              if any(get(d) is not None for d in designs)]
    if not panels:
        panels = [('no results', [None] * len(designs))]
    ncols = min(3, len(panels))
    nrows = (len(panels) + ncols - 1) // ncols
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.2 * ncols, 3.2 * nrows), squeeze=False)
    colors = plt.rcParams['axes.prop_cycle'].by_key()['color']
    for ax, (title, values) in zip(axes.flat, panels):
        heights = [v if v is not None else 0.0 for v in values]
        bars = ax.bar(range(len(labels)), heights, color=[colors[i % len(colors)] for i in range(len(labels))])
        for bar, v in zip(bars, values):
            ax.annotate('n/a' if v is None else f'{v:.3g}', (bar.get_x() + bar.get_width() / 2, bar.get_height()),
                        ha='center', va='bottom', fontsize=8)
        ax.set_xticks(range(len(labels)))
        ax.set_xticklabels(labels)
        ax.set_title(title, fontsize=9)
        ax.grid(axis='y', alpha=0.3)
    for ax in list(axes.flat)[len(panels):]:
        ax.set_visible(False)
    counts = ', '.join(f"{d['label']}: {d['touchdowns']} touchdowns" + (f", {d['failed_pairs']} failed"
                                                                        if d['failed_pairs'] else '')
                       for d in designs)
    recorded = summary.get('bearings', summary['recordings'])
    held = f" ({recorded} recorded bearings)" if recorded != summary['recordings'] else ''
    fig.suptitle(f"bearing-fleet: {summary['recordings']} recordings{held} x {len(designs)} designs ({counts})",
                 fontsize=10)
    fig.tight_layout()
    tmp = Path(str(path) + '.tmp.png')
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    os.replace(tmp, path)
