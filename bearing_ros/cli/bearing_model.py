"""``bearing-model``: the bearing model from the command line (no ROS needed).

    bearing-model accel   --bearing A --force 2000 --speed 100 --speed 3000 [--json]
    bearing-model spinup  --bearing A --force 4000 --sync-speed 3000 --duration 0.5 [--json]
    bearing-model loads   --bearing A --force 2000 [--json]
    bearing-model map     --bearing A [--ring-closure rigid] [--json] [--plot map_a.png]
    bearing-model branch  --bearing A --force 2000 --speed 940 [--direction down] [--min-speed 880] [--json]
    bearing-model figures --out DIR
    bearing-model compare --bearing B --force 2000 --speed 500 [--json]
    bearing-model compare --spinup --bearing B --force 4000 --sync-speed 3000 --duration 0.2 [--json]
    bearing-model drop    --rotor config/rotor_example.yaml --bearing A [--nde-bearing B] --speed 3065.7
                          [--fail-time 0.02] [--duration 1] [--friction 0.3] [--out runs/drop] [--rate 2000] [--json]

``--bearing`` takes A, B, C, D or the path of a ROS 2 params file; ``--ring-closure clearance|rigid`` replaces its
ring closure. Every ``--json`` document names ``"ring_closure"`` (the bearing's parameter) and ``"closure"`` (the
one used: ``"separator"`` for C and D) at its top level. SI units throughout (N, rad/s, rad/s^2, W, J,
Pa). Bad arguments exit with status 2 and one line saying what was wrong.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time

from bearing_ros.model.parameters import ParameterError, resolve_bearing


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, status 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def _number(name, strictly_positive=True):
    """An argparse type: a finite number > 0 (or >= 0), with a one-line message naming the option."""
    bound = "> 0" if strictly_positive else ">= 0"

    def parse(text):
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not math.isfinite(value) or value < 0 or (strictly_positive and value == 0):
            raise argparse.ArgumentTypeError(f"{name} must be a finite number {bound}, got {text!r}")
        return value
    return parse


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="bearing-model", description="Quasi-static auxiliary-bearing model (Cole, Keogh & Burrows).")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def bearing_arg(p):
        p.add_argument("--bearing", default="A", help="A, B, C, D or a params file (default A)")
        p.add_argument("--json", action="store_true", help="print one JSON document")
        p.add_argument("--ring-closure", choices=("clearance", "rigid"), default=None,
                       help="full-complement ring closure (default: the bearing's ring_closure parameter, clearance "
                            "for the presets; rigid = the paper's closure); separator bearings ignore it")

    p = sub.add_parser("accel", help="race acceleration at given speeds and force")
    bearing_arg(p)
    p.add_argument("--force", type=_number("--force"), required=True, help="rotor contact force W, N")
    p.add_argument("--speed", type=_number("--speed"), action="append", required=True,
                   help="race speed Omega, rad/s (repeat for several)")
    p = sub.add_parser("spinup", help="spin-up under constant force towards a sync speed")
    bearing_arg(p)
    p.add_argument("--force", type=_number("--force"), required=True, help="rotor contact force W, N")
    p.add_argument("--sync-speed", type=_number("--sync-speed"), required=True, help="Omega_sync, rad/s")
    p.add_argument("--duration", type=_number("--duration"), default=0.5, help="simulated time, s")
    p.add_argument("--initial-speed", type=_number("--initial-speed", strictly_positive=False), default=0.0,
                   help="rad/s")
    p = sub.add_parser("loads", help="ball load distribution, flexible against rigid race")
    bearing_arg(p)
    p.add_argument("--force", type=_number("--force"), required=True, help="rotor contact force W, N")
    p = sub.add_parser("compare", help="quasi-static model against direct integration of every ball (timed)")
    bearing_arg(p)
    p.add_argument("--force", type=_number("--force"), required=True, help="rotor contact force W, N")
    p.add_argument("--speed", type=_number("--speed"), help="race speed Omega of the operating point, rad/s")
    p.add_argument("--spinup", action="store_true", help="compare spin-ups from rest instead of one operating point")
    p.add_argument("--sync-speed", type=_number("--sync-speed"), help="Omega_sync for --spinup, rad/s")
    p.add_argument("--duration", type=_number("--duration"), default=0.2, help="simulated time for --spinup, s")
    p.add_argument("--passes", type=int, default=None, help="whole ball passes averaged at the operating point")
    p = sub.add_parser("map", help="the acceleration map: per force row, the speed ranges with and without a "
                                   "quasi-static solution, and the validity of its cells")
    bearing_arg(p)
    p.add_argument("--plot", default=None, help="also write the map with its non-valid cells shaded (PNG)")
    p = sub.add_parser("branch", help="follow the quasi-static branch through a point in race speed, through its "
                                      "folds (pseudo-arclength continuation; clearance closure)")
    bearing_arg(p)
    p.add_argument("--force", type=_number("--force"), required=True, help="rotor contact force W, N")
    p.add_argument("--speed", type=_number("--speed"), required=True, help="race speed Omega of the start, rad/s")
    p.add_argument("--direction", choices=("up", "down"), default="up", help="start towards higher or lower speeds")
    p.add_argument("--min-speed", type=_number("--min-speed"), default=100.0,
                   help="stop at the first point below this speed (it is printed), rad/s (default 100)")
    p.add_argument("--max-speed", type=_number("--max-speed"), default=4000.0,
                   help="stop at the first point above this speed (it is printed), rad/s (default 4000)")
    p.add_argument("--max-points", type=int, default=400, help="points on the branch at most (default 400)")
    p = sub.add_parser("drop", help="a rotor drop onto its two auxiliary bearings: recording, figure, summary")
    p.add_argument("--rotor", default=None, help="a rotor file (YAML, e.g. config/rotor_example.yaml; default: the "
                   "example rotor)")
    p.add_argument("--bearing", default="A", help="the drive-end bearing: A, B, C, D or a params file (default A)")
    p.add_argument("--nde-bearing", default=None, help="the non-drive-end bearing (default: as --bearing)")
    p.add_argument("--speed", type=_number("--speed", strictly_positive=False), required=True,
                   help="rotor spin speed when the AMBs fail, rad/s (3065.7 asks 3000 rad/s of these races)")
    p.add_argument("--fail-time", type=_number("--fail-time", strictly_positive=False), default=None,
                   help="the AMBs fail at this time, s (default: the rotor file's amb_fail_time_s)")
    p.add_argument("--duration", type=_number("--duration"), default=1.0, help="simulated time, s (default 1)")
    p.add_argument("--friction", type=_number("--friction"), default=None,
                   help="rotor-race friction coefficient of both bearings (default: each bearing's own)")
    p.add_argument("--out", default="runs/drop", help="output directory: drop.png, summary.json and the "
                   "recording drop/ (default runs/drop)")
    p.add_argument("--rate", type=_number("--rate"), default=2000.0,
                   help="publish rate of the recorded inputs, Hz (default 2000)")
    p.add_argument("--seed", type=int, default=None, help="draw the unbalance phase from this seed (default: the "
                   "rotor file's unbalance_phase_rad)")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON document")
    p = sub.add_parser("figures", help="write the paper's figures as PNG files")
    p.add_argument("--out", required=True, help="output directory")
    return parser


def cmd_accel(params, args):
    from bearing_ros.model.accel_map import build_map
    from bearing_ros.model.quasi_static import QuasiStaticSolver
    from bearing_ros.model.transient import validity_at
    solver = QuasiStaticSolver(params)
    amap = build_map(params)
    rows = []
    previous = None
    for speed in sorted(args.speed):
        sol = solver.solve(speed, args.force, guess=previous)
        previous = sol if sol.converged else None
        rows.append({
            "speed": speed, "force": args.force, "converged": sol.converged,
            "acceleration": sol.race_acceleration_rad_s2 if sol.converged else None,
            "normalized_acceleration": sol.normalized_acceleration if sol.converged else None,
            "balls_sliding": sol.balls_sliding if sol.converged else None,
            "heat_rate": sol.heat_rate_w if sol.converged else None,
            "separator_force": sol.separator_force_n if sol.converged else None,
            "reason": sol.reason,
            # where the map can be trusted at this point (the race sliding)
            **dict(zip(("validity", "validity_reason"), validity_at(amap, speed, args.force))),
        })
    order = {s: i for i, s in enumerate(args.speed)}
    rows.sort(key=lambda r: order.get(r["speed"], 0))
    if args.json:
        return {"bearing": params.name, "accel": rows}
    lines = [f"bearing {params.name}, W = {args.force:g} N, "
             f"Omega_dot_max = {params.max_acceleration(args.force):.4g} rad/s^2",
             f"{'speed rad/s':>12} {'accel rad/s^2':>14} {'normalised':>10} {'sliding':>7} {'heat W':>10}  validity"]
    for r in rows:
        if r["converged"]:
            lines.append(f"{r['speed']:12.1f} {r['acceleration']:14.4g} {r['normalized_acceleration']:10.3f} "
                         f"{r['balls_sliding']:7d} {r['heat_rate']:10.1f}  {r['validity']}")
        else:
            lines.append(f"{r['speed']:12.1f} {'no quasi-static solution':>43}  {r['validity']}")
    return "\n".join(lines)


def cmd_spinup(params, args):
    from bearing_ros.model.accel_map import build_map
    from bearing_ros.model.transient import spinup, spinup_temperatures, spinup_validity
    amap = build_map(params)
    result = spinup(amap, args.force, args.sync_speed, args.duration, initial_speed_rad_s=args.initial_speed)
    thermal = spinup_temperatures(amap, args.force, args.sync_speed, args.duration,
                                  initial_speed_rad_s=args.initial_speed)
    doc = {"bearing": params.name, "force": args.force, "sync_speed": args.sync_speed, "duration": args.duration,
           "reached_sync": result.reached_sync, "final_speed": result.final_speed_rad_s,
           "time_to_sync": result.time_to_sync_s, "stall_speed": result.stall_speed_rad_s,
           "peak_heat_rate": result.peak_heat_rate_w, "energy_dissipated": result.energy_dissipated_j,
           **{f"peak_temperature_{k}": v for k, v in thermal.peak_k.items()},
           **{f"final_temperature_{k}": v for k, v in thermal.final_k.items()},
           "min_internal_clearance": thermal.min_internal_clearance_m,
           **spinup_validity(amap, args.force, result)}
    if args.json:
        return doc
    stall = "none" if result.stall_speed_rad_s is None else f"{result.stall_speed_rad_s:.0f} rad/s"
    tts = "not reached" if result.time_to_sync_s is None else f"{result.time_to_sync_s * 1e3:.1f} ms"
    return (f"bearing {params.name}, W = {args.force:g} N, Omega_sync = {args.sync_speed:g} rad/s, "
            f"{args.duration:g} s\n"
            f"  reached sync: {'yes' if result.reached_sync else 'no'} (time to sync {tts})\n"
            f"  final speed: {result.final_speed_rad_s:.1f} rad/s; stall speed: {stall}\n"
            f"  peak heat rate inside the bearing: {result.peak_heat_rate_w:.0f} W; "
            f"energy dissipated inside: {result.energy_dissipated_j:.0f} J\n"
            f"  peak temperatures: " + ", ".join(f"{k.replace('_', ' ')} {v - 273.15:.0f} C"
                                                 for k, v in thermal.peak_k.items())
            + f"; internal clearance down to {thermal.min_internal_clearance_m * 1e6:.1f} um\n"
            f"  outside the map's validity: {doc['outside_validity_time']:.3f} s"
            + "".join(f"\n    {s['start_time']:.4f}-{s['end_time']:.4f} s, {s['start_speed']:.0f}-{s['end_speed']:.0f} "
                      f"rad/s: {s['validity']} ({s['reason']})" for s in doc["validity"] if s["validity"] != "valid"))


def cmd_loads(params, args):
    from bearing_ros.model.load_distribution import solve_load_distribution
    flexible = solve_load_distribution(params, args.force, mounting="flexible")
    rigid = solve_load_distribution(params, args.force, mounting="rigid")
    doc = {"bearing": params.name, "force": args.force, "theta": flexible.theta_rad.tolist(),
           "ball_load": flexible.ball_load_n.tolist(), "rigid_ball_load": rigid.ball_load_n.tolist(),
           "max_contact_pressure": flexible.max_contact_pressure_pa,
           "rigid_max_contact_pressure": rigid.max_contact_pressure_pa}
    if args.json:
        return doc
    lines = [f"bearing {params.name}, W = {args.force:g} N (ball 0 under the rotor contact)",
             f"{'ball':>4} {'theta deg':>9} {'flexible N':>11} {'rigid N':>9}"]
    for j, (t, q, qr) in enumerate(zip(flexible.theta_rad, flexible.ball_load_n, rigid.ball_load_n)):
        if q > 0 or qr > 0:
            lines.append(f"{j:4d} {math.degrees(t):9.1f} {q:11.1f} {qr:9.1f}")
    lines.append(f"peak contact pressure: flexible {flexible.max_contact_pressure_pa / 1e9:.2f} GPa, "
                 f"rigid {rigid.max_contact_pressure_pa / 1e9:.2f} GPa "
                 f"(ratio {flexible.max_contact_pressure_pa / rigid.max_contact_pressure_pa:.2f})")
    return "\n".join(lines)


def cmd_map(params, args):
    from bearing_ros.model.accel_map import NEAR_FOLD, build_map
    amap = build_map(params)
    rows = amap.row_ranges()
    doc = {"bearing": params.name, "valid_cells": int(amap.valid.sum()), "cells": int(amap.valid.size),
           "rows": rows, "validity": amap.validity_counts()}
    for row, codes in zip(rows, amap.validity[0]):
        row["near_fold"] = _runs(amap.speeds, codes == NEAR_FOLD)
    if args.plot:
        from bearing_ros.figures import fig_map_validity
        doc["plot"] = str(fig_map_validity(args.plot, amap))
    if args.json:
        return doc
    lines = [f"bearing {params.name} ({closure_used(params)} closure): "
             f"{doc['valid_cells']} of {doc['cells']} cells with a quasi-static solution",
             f"{'force N':>10} {'valid':>5}  speed ranges with a solution, rad/s | without"]
    for r in rows:
        fmt = lambda ranges: ", ".join(f"{a:.0f}-{b:.0f}" for a, b in ranges) or "none"   # noqa: E731
        lines.append(f"{r['force']:10.1f} {r['valid_cells']:5d}  {fmt(r['solution'])} | {fmt(r['no_solution'])}"
                     + (f" | near a fold {fmt(r['near_fold'])}" if r["near_fold"] else ""))
    lines.append("validity of the cells: " + "; ".join(
        f"{regime} " + ", ".join(f"{n} {c}" for n, c in counts.items()) for regime, counts in doc["validity"].items()))
    if args.plot:
        lines.append(f"wrote {doc['plot']}")
    return "\n".join(lines)


def _runs(speeds, mask) -> list[tuple[float, float]]:
    """The runs of ``mask`` in a map row as speed ranges (rad/s, grid speeds [first, last])."""
    out, start = [], None
    for i, on in enumerate(list(mask) + [False]):
        if on and start is None:
            start = i
        elif not on and start is not None:
            out.append((float(speeds[start]), float(speeds[i - 1])))
            start = None
    return out


def cmd_branch(params, args, parser):
    from bearing_ros.model.arclength import arclength_branch
    from bearing_ros.model.continuation import branch_solution
    from bearing_ros.model.quasi_static import QuasiStaticSolver
    # checked here, before the start's solve (seconds), with the options' names; arclength_branch checks them too
    if not args.min_speed < args.speed < args.max_speed:
        parser.error(f"--speed {args.speed:g} rad/s must lie between --min-speed {args.min_speed:g} and "
                     f"--max-speed {args.max_speed:g}")
    if args.max_points < 2:
        parser.error(f"--max-points {args.max_points}: allowed >= 2")
    if closure_used(params) != "clearance":
        parser.error(f"bearing {params.name} has the {closure_used(params)} closure: branch follows the clearance "
                     "closure only")
    solver = QuasiStaticSolver(params)
    start = branch_solution(solver, args.speed, args.force)
    doc = {"bearing": params.name, "force": args.force, "speed": args.speed, "direction": args.direction,
           "converged": start.converged}
    if not start.converged:
        doc["reason"] = start.reason
        return doc if args.json else f"no quasi-static solution at {args.speed:g} rad/s, {args.force:g} N"
    try:
        branch = arclength_branch(solver, start, 1 if args.direction == "up" else -1,
                                  (args.min_speed, args.max_speed), max_points=args.max_points)
    except ValueError as error:
        parser.error(str(error))
    doc.update(
        folds=[{"speed": f.speed_rad_s, "acceleration": f.race_acceleration_rad_s2, "kind": f.kind,
                "contact": list(f.contact) if f.contact else None} for f in branch.folds],
        kinks_crossed=[{"speed": v, "contact": list(c)} for v, c in branch.kinks_crossed], end=branch.end,
        points=[{"speed": s.race_speed_rad_s, "acceleration": s.race_acceleration_rad_s2,
                 "normalized_acceleration": s.normalized_acceleration, "balls_sliding": s.balls_sliding,
                 "heat_rate": s.heat_rate_w} for s in branch.solutions])
    if args.json:
        return doc
    lines = [f"bearing {params.name}, W = {args.force:g} N, from {args.speed:g} rad/s {args.direction}: "
             f"{len(branch.solutions)} points; {branch.end}"]
    lines += [f"fold ({f.kind}{', race contact ' + str(f.contact) if f.contact else ''}) at {f.speed_rad_s:.2f} "
              f"rad/s, {f.race_acceleration_rad_s2:.4g} rad/s^2" for f in branch.folds] or ["no fold"]
    lines.append(f"{'speed rad/s':>12} {'accel rad/s^2':>14} {'normalised':>10} {'sliding':>7} {'heat W':>10}")
    every = max(1, len(branch.solutions) // 20)
    for s in branch.solutions[::every] + ([branch.solutions[-1]] if (len(branch.solutions) - 1) % every else []):
        lines.append(f"{s.race_speed_rad_s:12.2f} {s.race_acceleration_rad_s2:14.4g} {s.normalized_acceleration:10.3f} "
                     f"{s.balls_sliding:7d} {s.heat_rate_w:10.1f}")
    return "\n".join(lines)


def _with_timings(doc: dict, timings: dict, before: str) -> dict:
    """``doc`` with the entries of ``timings`` inserted before key ``before``."""
    out = {}
    for key, value in doc.items():
        if key == before:
            out.update(timings)
        out[key] = value
    return out


def timed_compare_point(params, speed_rad_s: float, force_n: float, window_passes: int | None = None) -> dict:
    """:func:`bearing_ros.validation.compare_point` as a JSON document, with the wall time of each model measured
    here: ``quasi_static_seconds`` (the quasi-static solve), ``direct_seconds`` (the direct measurement) and
    ``speedup`` (their ratio). The shared load table is built or loaded before the timings."""
    from bearing_ros.model.load_distribution import load_table
    from bearing_ros import validation
    window_passes = window_passes if window_passes is not None else validation.WINDOW_PASSES
    load_table(params)
    t0 = time.perf_counter()
    sol = validation.quasi_static_point(params, speed_rad_s, force_n)
    qs_seconds = time.perf_counter() - t0
    t0 = time.perf_counter()
    direct = validation.direct_acceleration(params, speed_rad_s, force_n, window_passes=window_passes)
    direct_seconds = time.perf_counter() - t0
    comparison = validation.compare_point(params, speed_rad_s, force_n, window_passes=window_passes,
                                          quasi_static=sol, direct=direct)
    return _with_timings(comparison.as_dict(), {"quasi_static_seconds": qs_seconds, "direct_seconds": direct_seconds,
                                                "speedup": direct_seconds / qs_seconds}, before="energy_residual")


def timed_compare_spinup(params, force_n: float, sync_speed_rad_s: float, duration_s: float,
                         samples: int = 1000) -> dict:
    """:func:`bearing_ros.validation.compare_spinup` as a JSON document, with wall times measured here:
    ``quasi_static_seconds`` (acceleration map from :func:`build_map`, ``quasi_static_map_seconds``, plus the
    spin-up, ``quasi_static_spinup_seconds``), ``direct_seconds`` and ``speedup`` (their ratio)."""
    from bearing_ros.model.accel_map import build_map
    from bearing_ros.model.direct import direct_spinup
    from bearing_ros.model.load_distribution import load_table
    from bearing_ros.model.transient import spinup
    from bearing_ros import validation
    load_table(params)
    t0 = time.perf_counter()
    amap = build_map(params)
    t1 = time.perf_counter()
    qs = spinup(amap, force_n, sync_speed_rad_s, duration_s, samples=samples)
    t2 = time.perf_counter()
    direct = direct_spinup(params, force_n, sync_speed_rad_s, duration_s, t_eval=qs.time_s)
    direct_seconds = time.perf_counter() - t2
    comparison = validation.compare_spinup(params, force_n, sync_speed_rad_s, duration_s, samples=samples,
                                           quasi_static=qs, direct=direct)
    timings = {"quasi_static_seconds": t2 - t0, "quasi_static_map_seconds": t1 - t0,
               "quasi_static_spinup_seconds": t2 - t1, "direct_seconds": direct_seconds,
               "speedup": direct_seconds / (t2 - t0)}
    return _with_timings(comparison.as_dict(), timings, before="direct_passes")


def _value(value, unit: str) -> str:
    """``value`` (None: not reached) with its unit, for the text output."""
    return "not reached" if value is None else f"{value:.4g} {unit}"


def cmd_compare(params, args, parser):
    if args.spinup:
        if args.sync_speed is None:
            parser.error("compare --spinup needs --sync-speed")
        if args.speed is not None:
            parser.error("compare --spinup takes --sync-speed and --duration, not --speed")
        doc = timed_compare_spinup(params, args.force, args.sync_speed, args.duration)
        if args.json:
            return doc
        tts = {k: ("not reached" if doc[k] is None else f"{doc[k] * 1e3:.1f} ms")
               for k in ("quasi_static_time_to_sync", "direct_time_to_sync")}
        return (f"bearing {params.name}, W = {args.force:g} N, spin-up from rest to Omega_sync = "
                f"{args.sync_speed:g} rad/s, {args.duration:g} s\n"
                f"  final speed: quasi-static {doc['quasi_static_final_speed']:.1f} rad/s, "
                f"direct {doc['direct_final_speed']:.1f} rad/s\n"
                f"  time to sync: quasi-static {tts['quasi_static_time_to_sync']}, "
                f"direct {tts['direct_time_to_sync']}\n"
                f"  max |Omega_qs - Omega_direct| / max Omega_direct: {doc['max_relative_difference']:.2%} "
                f"(at {doc['max_relative_difference_at'] * 1e3:.1f} ms)\n"
                f"  heat inside over the spin-up + {doc['after_sync']:g} s after sync: quasi-static "
                f"{_value(doc['quasi_static_energy_after_sync'], 'J')}, direct "
                f"{_value(doc['direct_energy_after_sync'], 'J')}\n"
                f"  heat rate after sync: quasi-static {_value(doc['quasi_static_heat_rate_after_sync'], 'W')}, "
                f"direct {_value(doc['direct_heat_rate_after_sync'], 'W')}\n"
                f"  wall time: quasi-static {doc['quasi_static_seconds'] * 1e3:.1f} ms, "
                f"direct {doc['direct_seconds']:.1f} s "
                f"({doc['direct_passes']} ball passes); speedup {doc['speedup']:.0f}x")
    if args.speed is None:
        parser.error("compare needs --speed (or --spinup with --sync-speed)")
    if args.sync_speed is not None:
        parser.error("--sync-speed is for compare --spinup")
    if args.passes is not None and not 1 <= args.passes <= 100:
        parser.error(f"--passes must be a whole number in [1, 100], got {args.passes}")
    doc = timed_compare_point(params, args.speed, args.force, window_passes=args.passes)
    if args.json:
        return doc
    qs = doc["quasi_static_acceleration"]
    lo, hi = doc["window_speeds"]
    lines = [f"bearing {params.name}, W = {args.force:g} N, Omega = {args.speed:g} rad/s",
             "  quasi-static acceleration: " + ("no quasi-static solution" if qs is None else f"{qs:.5g} rad/s^2"),
             f"  direct acceleration: {doc['direct_acceleration']:.5g} rad/s^2 (mean over {doc['window_passes']} ball "
             f"passes, {lo:.0f}-{hi:.0f} rad/s; start from {doc['direct_start']})",
             f"  per-pass spread: {doc['pass_spread_normalized']:.3f} Omega_dot_max"]
    if doc["relative_difference"] is not None:
        lines.append(f"  relative difference: {doc['relative_difference']:+.2%}")
    lines.append(f"  wall time: quasi-static {doc['quasi_static_seconds'] * 1e3:.1f} ms, "
                 f"direct {doc['direct_seconds']:.2f} s; speedup {doc['speedup']:.0f}x")
    return "\n".join(lines)


def seeded_phase_rad(seed: int) -> float:
    """An unbalance phase in [0, 2 pi) drawn from ``seed`` (numpy's PCG64: the same seed, the same phase)."""
    import numpy as np
    return float(np.random.default_rng(seed).uniform(0.0, 2.0 * math.pi))


def cmd_drop(args, parser):
    from pathlib import Path

    from bearing_ros.figures.drop import fig_drop
    from bearing_ros.rotor import RotorParameters, load_rotor_file, simulate_drop
    from bearing_ros.rotor.recording import write_drop_bag
    rotor = load_rotor_file(args.rotor) if args.rotor else RotorParameters()
    if args.fail_time is not None:
        rotor = rotor.replace(amb_fail_time_s=args.fail_time)
    if args.seed is not None:
        rotor = rotor.replace(unbalance_phase_rad=seeded_phase_rad(args.seed))
    bearings = [resolve_bearing(args.bearing), resolve_bearing(args.nde_bearing or args.bearing)]
    if args.friction is not None:
        if args.friction > 1.0:
            parser.error(f"--friction {args.friction:g}: allowed (0, 1]")
        bearings = [b.replace(rotor_race_friction=args.friction) for b in bearings]
    result = simulate_drop(rotor, bearings, args.speed, args.duration)
    out = Path(args.out)
    try:
        bag = write_drop_bag(result, out / "drop", args.rate)
    except ValueError as error:
        parser.error(str(error))
    summary = result.summary()
    summary["recording"] = str(bag)
    if not args.no_plot:
        summary["figure"] = str(fig_drop(result, out / "drop.png"))
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if args.json:
        return summary
    lines = [f"rotor {rotor.name} from {args.speed:g} rad/s, AMBs off at {rotor.amb_fail_time_s * 1e3:.0f} ms, "
             f"{args.duration:g} s simulated in {result.wall_time_s:.2f} s"]
    for name, plane in summary["planes"].items():
        whirl = (f"backward whirl from {plane['backward_whirl_onset_s'] * 1e3:.1f} ms at "
                 f"{plane['backward_whirl_speed_rad_s']:.0f} rad/s" if plane["backward_whirl"] else
                 "no sustained backward whirl")
        sync = (f"reached sync at {plane['first_sync_s'] * 1e3:.1f} ms" if plane["reached_sync"] else
                f"no sync (race {plane['final_race_speed_rad_s']:.0f} rad/s at the end)")
        first = plane["first_contact_s"]
        lines.append(f"  {name} (bearing {plane['bearing']}): first contact "
                     f"{'none' if first is None else f'{first * 1e3:.2f} ms'}, {plane['bounces']} bounces, peak "
                     f"{plane['peak_contact_force_n']:.0f} N; {sync}; {whirl}; inner race up to "
                     f"{plane['peak_temperature_k']['inner_race'] - 273.15:.0f} C")
    e = summary["energy"]
    lines.append(f"  energy: rotor lost {e['rotor_loss_j']:.0f} J; bearing heat {e['bearing_heat_j']:.0f} J, contact "
                 f"heat {e['contact_heat_j']:.0f} J, races {e['race_kinetic_j']:.0f} J, dampers {e['damping_j']:.1f} J;"
                 f" balance {100 * e['relative_residual']:+.3f} %")
    lines.append(f"  wrote {bag}/, {out / 'summary.json'}" + ("" if args.no_plot else f", {summary['figure']}"))
    return "\n".join(lines)


def cmd_figures(args):
    from bearing_ros.figures import write_all
    paths = write_all(args.out)
    return "\n".join(str(p) for p in paths)


def closure_used(params) -> str:
    """The closure the quasi-static model uses for ``params``: ``"separator"`` for a bearing with a separator, else
    its ``ring_closure``."""
    return "separator" if params.has_separator else params.ring_closure


def bearing_params(args):
    """The bearing of ``--bearing`` with ``--ring-closure``, when given, in place of its ring closure."""
    params = resolve_bearing(args.bearing)
    if getattr(args, "ring_closure", None) is not None:
        params = params.replace(ring_closure=args.ring_closure)
    return params


def with_ring_closure(doc: dict, params) -> dict:
    """``doc`` with ``"ring_closure"`` (the bearing's parameter) after ``"bearing"`` at the top level, and
    ``"closure"``: the closure actually used (``"separator"`` for a bearing with a separator)."""
    out = {}
    for key, value in doc.items():
        out[key] = value
        if key == "bearing":
            out["ring_closure"] = params.ring_closure
            out["closure"] = closure_used(params)
    if "ring_closure" not in out:
        out = {"ring_closure": params.ring_closure, "closure": closure_used(params), **out}
    return out


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    params = None
    try:
        if args.command == "figures":
            output = cmd_figures(args)
        elif args.command == "drop":
            output = cmd_drop(args, parser)
        elif args.command in ("compare", "branch"):
            params = bearing_params(args)
            output = {"compare": cmd_compare, "branch": cmd_branch}[args.command](params, args, parser)
        else:
            params = bearing_params(args)
            output = {"accel": cmd_accel, "spinup": cmd_spinup, "loads": cmd_loads,
                      "map": cmd_map}[args.command](params, args)
    except ParameterError as error:
        print(f"bearing-model: error: {error}", file=sys.stderr)
        return 2
    if isinstance(output, dict) and params is not None:
        output = with_ring_closure(output, params)
    if isinstance(output, dict):
        print(json.dumps(output, indent=2))
    else:
        print(output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
