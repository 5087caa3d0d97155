"""``bearing-events``: the touchdown life log from the command line (no ROS needed).

    bearing-events list [--db PATH] [--bearing NAME] [--life N] [--json | --csv]
    bearing-events show EVENT_ID [--db PATH] [--bearing NAME] [--json]
    bearing-events plot --out FILE.png [--db PATH] [--bearing NAME]

``--db`` defaults to ``$BEARING_ROS_LOG_DIR/bearing_events.sqlite``, else ``runs/bearing_events.sqlite``. The
database is only read (never created), so this runs while a node writes to it. SI units throughout (s, N, J, K,
Pa); times of the table are the event start (UTC when the node ran on wall-clock time, else seconds). Bad
arguments, a missing database or an unknown event exit with status 2 and one line on stderr.
"""
from __future__ import annotations

import argparse
import csv
import datetime
import json
import math
import os
import sys
from pathlib import Path

from bearing_ros.events import FIELD_NAMES, LifeLog, LifeLogError, TouchdownEvent, default_path
from bearing_ros.monitor.damage import LIFE_PARAMETERS

PROG = 'bearing-events'
#: Start times at or above this (ns) are taken as UNIX time (after 1973) and shown as UTC.
_EPOCH_NS = 10 ** 17


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, status 2
        self.exit(2, f'{PROG}: error: {message}\n')


class _Fail(Exception):
    """A one-line error of a command (exit 2)."""


def default_db() -> Path:
    """``$BEARING_ROS_LOG_DIR/bearing_events.sqlite`` or ``runs/bearing_events.sqlite``."""
    return default_path(os.environ.get('BEARING_ROS_LOG_DIR') or 'runs')


def _event_id(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'EVENT_ID must be a whole number >= 1, got {text!r}') from None
    if value < 1:
        raise argparse.ArgumentTypeError(f'EVENT_ID must be a whole number >= 1, got {text!r}')
    return value


def _life(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'--life must be a whole number >= 1, got {text!r}') from None
    if value < 1:
        raise argparse.ArgumentTypeError(f'--life must be a whole number >= 1, got {text!r}')
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, description='The touchdown life log of the auxiliary bearings (SQLite).')
    sub = parser.add_subparsers(dest='command', required=True, parser_class=_Parser)
    common = _Parser(add_help=False)
    common.add_argument('--db', type=Path, default=None,
                        help='events database (default $BEARING_ROS_LOG_DIR/bearing_events.sqlite, else '
                        'runs/bearing_events.sqlite)')
    common.add_argument('--bearing', default=None, help='only this bearing (hardware_id)')

    p = sub.add_parser('list', parents=[common], help='the events, one line each')
    p.add_argument('--life', type=_life, default=None, help='only this life of the bearing (1, 2, ...)')
    fmt = p.add_mutually_exclusive_group()
    fmt.add_argument('--json', action='store_true', help='one JSON array of events (every field, SI units)')
    fmt.add_argument('--csv', action='store_true', help='CSV with a header line of field names (every field)')

    p = sub.add_parser('show', parents=[common], help='every field of one event')
    p.add_argument('event_id', metavar='EVENT_ID', type=_event_id, help='event number (per bearing)')
    p.add_argument('--json', action='store_true', help='one JSON object')

    p = sub.add_parser('plot', parents=[common],
                       help='per-event energy, peak temperature, damage and the cumulative damage against time')
    p.add_argument('--out', type=Path, required=True, help='PNG file to write')
    return parser


# --- formatting -------------------------------------------------------------------------------------------------
def _json_value(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _event_json(event: TouchdownEvent) -> dict:
    return {name: _json_value(value) for name, value in event.as_dict().items()}


def _csv_value(value) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ''
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _start_text(ns: int) -> str:
    if ns >= _EPOCH_NS:
        t = datetime.datetime.fromtimestamp(ns / 1e9, tz=datetime.timezone.utc)
        return t.strftime('%Y-%m-%d %H:%M:%S.%f')[:-3]
    return f'{ns / 1e9:.3f} s'


def peak_temperature_k(event: TouchdownEvent) -> float | None:
    """The highest of the event's four peak temperatures, None if the thermal model gave none."""
    values = [v for v in (event.peak_temperature_journal_k, event.peak_temperature_inner_race_k,
                          event.peak_temperature_balls_k, event.peak_temperature_outer_race_k)
              if v is not None and math.isfinite(v)]
    return max(values) if values else None


def _g(value, digits=4) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return '-'
    return f'{value:.{digits}g}'


TABLE_COLUMNS = ('bearing', 'life', 'event', 'start', 'duration_s', 'peak_W_n', 'max_race_rad_s', 'sync',
                 'energy_j', 'peak_T_k', 'p_max_pa', 'damage', 'drops', 'cum_damage')


def _table_row(e: TouchdownEvent) -> list[str]:
    flag = '!' if e.pressure_limit_exceeded else ''
    return [e.bearing, str(e.life), str(e.event_id), _start_text(e.start_time_ns), _g(e.duration_s),
            _g(e.peak_contact_force_n), _g(e.max_race_speed_rad_s), 'yes' if e.reached_sync else 'no',
            _g(e.heat_energy_j + e.contact_heat_energy_j), _g(peak_temperature_k(e)),
            _g(e.peak_contact_pressure_pa) + flag, _g(e.damage), str(e.cumulative_drops), _g(e.cumulative_damage)]


def _print_table(events, out) -> None:
    rows = [list(TABLE_COLUMNS)] + [_table_row(e) for e in events]
    widths = [max(len(r[i]) for r in rows) for i in range(len(TABLE_COLUMNS))]
    for r in rows:
        out.write('  '.join(c.ljust(w) if i < 4 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths))).rstrip()
                  + '\n')
    if not events:
        out.write('(no events)\n')
    elif any(e.pressure_limit_exceeded for e in events):
        out.write('! peak contact pressure above pressure_limit_pa\n')


# --- commands ---------------------------------------------------------------------------------------------------
def cmd_list(log: LifeLog, args, out) -> int:
    events = log.events(bearing=args.bearing, life=args.life)
    if args.json:
        json.dump([_event_json(e) for e in events], out, indent=1)
        out.write('\n')
    elif args.csv:
        writer = csv.writer(out, lineterminator='\n')
        writer.writerow(FIELD_NAMES)
        for e in events:
            writer.writerow([_csv_value(getattr(e, n)) for n in FIELD_NAMES])
    else:
        _print_table(events, out)
    return 0


def cmd_show(log: LifeLog, args, out) -> int:
    event = log.event(args.event_id, bearing=args.bearing)
    if event is None:
        where = f' of bearing {args.bearing!r}' if args.bearing is not None else ''
        raise _Fail(f'no event {args.event_id}{where} in {log.path}')
    if args.json:
        json.dump(_event_json(event), out, indent=1)
        out.write('\n')
        return 0
    pairs = event.as_key_values()
    width = max(len(k) for k, _ in pairs)
    for key, value in pairs:
        out.write(f'{key.ljust(width)}  {value}\n')
    return 0


def _times(events):
    """The x values of the events: UTC datetimes when the clock was UNIX time, else seconds; and the axis label."""
    if all(e.start_time_ns >= _EPOCH_NS for e in events):
        return ([datetime.datetime.fromtimestamp(e.start_time_ns / 1e9, tz=datetime.timezone.utc) for e in events],
                'event start (UTC)')
    return [e.start_time_ns / 1e9 for e in events], 'event start, s'


def plot_events(events: list[TouchdownEvent], path: Path, damage_warn: float = LIFE_PARAMETERS['damage_warn'][0]):
    """Four panels against the event start: energy per event (inside the bearing, at the rotor-race contact),
    peak temperature, damage per event, cumulative damage (one line per bearing and life)."""
    from bearing_ros.figures.common import plt, save_figure

    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    ax_e, ax_t, ax_d, ax_c = axes
    if not events:
        for ax in axes:
            ax.text(0.5, 0.5, 'no events', ha='center', va='center', transform=ax.transAxes)
    groups: dict[tuple[str, int], list[TouchdownEvent]] = {}
    for e in events:
        groups.setdefault((e.bearing, e.life), []).append(e)
    bearings = sorted({e.bearing for e in events})
    colours = {b: f'C{i % 10}' for i, b in enumerate(bearings)}
    many = len(bearings) > 1
    x_all, xlabel = _times(events) if events else ([], 'event start, s')
    x_of = dict(zip([(e.bearing, e.event_id) for e in events], x_all))
    for b in bearings:
        evs = [e for e in events if e.bearing == b]
        x = [x_of[(e.bearing, e.event_id)] for e in evs]
        label = f'{b}: ' if many else ''
        ax_e.plot(x, [e.heat_energy_j for e in evs], 'o', color=colours[b], label=label + 'inside the bearing')
        ax_e.plot(x, [e.contact_heat_energy_j for e in evs], 's', mfc='none', color=colours[b],
                  label=label + 'rotor-race contact')
        temps = [(xi, peak_temperature_k(e)) for xi, e in zip(x, evs) if peak_temperature_k(e) is not None]
        if temps:
            ax_t.plot([t[0] for t in temps], [t[1] for t in temps], 'o', color=colours[b], label=b)
        ax_d.plot(x, [e.damage for e in evs], 'o', color=colours[b], label=b)
    for (b, life), evs in sorted(groups.items()):
        x = [x_of[(e.bearing, e.event_id)] for e in evs]
        ax_c.step(x, [e.cumulative_damage for e in evs], where='post', marker='.', color=colours[b],
                  label=f'{b}, life {life}')
    if events and not any(peak_temperature_k(e) is not None for e in events):
        ax_t.text(0.5, 0.5, 'no temperatures recorded (no thermal model)', ha='center', va='center',
                  transform=ax_t.transAxes)
    ax_e.set_ylabel('energy per event, J')
    ax_t.set_ylabel('peak temperature, K')
    ax_d.set_ylabel('damage per event')
    ax_c.set_ylabel('cumulative damage')
    ax_c.axhline(damage_warn, color='orange', lw=0.8, ls='--', label=f'warn {damage_warn:g}')
    ax_c.axhline(1.0, color='red', lw=0.8, ls='--', label='life used up')
    ax_c.set_xlabel(xlabel)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc='best')
    ax_e.set_title(f'touchdown events: {len(events)}' + (f' of {", ".join(bearings)}' if bearings else ''))
    fig.autofmt_xdate()
    return save_figure(fig, path)


def cmd_plot(log: LifeLog, args, out) -> int:
    events = log.events(bearing=args.bearing)
    if not args.out.parent.is_dir():
        raise _Fail(f'--out: directory {args.out.parent} does not exist')
    plot_events(events, args.out)
    out.write(f'{args.out}: {len(events)} events\n')
    return 0


COMMANDS = {'list': cmd_list, 'show': cmd_show, 'plot': cmd_plot}


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:          # --help (0) or a bad argument (2, one line already written)
        return int(exc.code or 0)
    db = args.db if args.db is not None else default_db()
    try:
        with LifeLog(db, readonly=True) as log:
            return COMMANDS[args.command](log, args, sys.stdout)
    except BrokenPipeError:            # `bearing-events list | head`: the reader left, nothing to report
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError, AttributeError):
            pass
        return 1
    except (LifeLogError, _Fail, OSError) as exc:
        message = ' '.join(str(exc).split())
        sys.stderr.write(f'{PROG}: error: {message}\n')
        return 2


if __name__ == '__main__':
    sys.exit(main())
