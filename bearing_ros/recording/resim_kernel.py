"""Compiled (numba) event loop of :meth:`bearing_ros.recording.resim.Resimulator.run` (``grid=True``), issue 4.

A line-by-line transcription of the Python loop and of the pieces it calls - ``InputGate`` (offer_force /
offer_speed, stamp order with the timeout rule, faults with their hold time), ``WhirlMonitor.update``, the
``Predictor`` cache over ``transient._RowPredictor``, ``diagnostic_level``'s level, the publish slots, the output
timer reset, the diagnostics timer - stepping with :func:`bearing_ros.model.transient_kernel.runner_advance` (the
bit-identical twin of ``ModelRunner.advance_to``). Same operations in the same order, CPython ``min``/``max``/
``bisect`` semantics, no fastmath; int/float comparisons done exactly as CPython does them.
``test/test_resim_kernel.py`` runs both on recordings and compares the outputs with ``==``.

The kernel writes the output rows into arrays and, for each /diagnostics message, a snapshot of everything its
strings are made of (state, gate, whirl status, the state the message was last composed from); the strings are
formatted afterwards in Python with the node's own ``diagnostic_level`` / ``Resimulator._diag_values``.
W = hypot(fx, fy) is computed in Python (``math.hypot``, whose rounding is CPython's own, not libm's).
Fault codes are bit numbers in the sorted order of their names, so a mask is the sorted list.

Any change to the Python classes above must be made here too; the test catches a mismatch.
numba is optional: importing this module without numba raises ImportError.
"""
from __future__ import annotations

import math
import time
from types import SimpleNamespace

import numpy as np
from numba import njit

from bearing_ros.model import transient_kernel as tk
from bearing_ros.model.transient import BearingTransient
from bearing_ros.model.transient_kernel import _bisect_right, _force_weights, _pmax, _pmin, _time_to
from bearing_ros.nodes.monitor import LEVEL_NAMES, Predictor, WhirlStatus, diagnostic_level

FAULT_CODES = ('contact_force:absurd', 'contact_force:nonfinite', 'contact_force:stamp_order',
               'contact_force:timeout', 'rotor_speed:absurd', 'rotor_speed:negative', 'rotor_speed:nonfinite',
               'rotor_speed:timeout')
assert list(FAULT_CODES) == sorted(FAULT_CODES)
F_ABSURD, F_NONFINITE, F_STAMP, F_TIMEOUT, R_ABSURD, R_NEGATIVE, R_NONFINITE, R_TIMEOUT = range(8)

# settings (float64)
(C_MAX_FORCE, C_MAX_ROTOR, C_TIMEOUT, C_HOLD, C_WCF, C_WMCT, C_WTTS, C_WCLEAR, C_SYNC_TOL, C_P_PERIOD, C_P_FTOL,
 C_P_STOL, C_MU, C_BORE, C_IEFF, C_SLOT_NS, C_K_SYNC) = range(17)
N_CFG = 17
# settings (int64)
I_T0, I_ANCHOR, I_STEP_NS, I_TICK_NS, I_DIAG_NS, I_MAX_STEPS, I_PUBLISH_ON_INPUT, I_NF = range(8)
N_ICFG = 8
# gate
G_FORCE, G_ROTOR, G_LAST_F, G_LAST_S, G_OOO_HAS, G_OOO_S, G_RECV, G_REJ = range(8)
# whirl monitor
W_CS_HAS, W_CS, W_LT_HAS, W_LT, W_RISK = range(5)
# predictor cache
P_HAS, P_T, P_F, P_S, P_STALL_HAS, P_STALL, P_TTS_HAS, P_TTS = range(8)
# whirl status (the last evaluate's)
(S_HAVE, S_RISK, S_TOUCHING, S_IN_CONTACT, S_SUSTAINED, S_CT, S_SYNC, S_SP, S_STALL_HAS, S_STALL, S_TTS_HAS,
 S_TTS) = range(12)
N_ST = 12
# message source (status and faults when the level key last changed)
M_SET, M_RISK, M_IN_CONTACT, M_SUSTAINED, M_SP, M_STALL_HAS, M_STALL, M_SYNC, M_FAULTS = range(9)
N_MSG = 9
# evaluate / summary (int64)
(E_LEVEL, E_KEY_HAS, E_KEY, E_FAULTS, E_LAST_EVAL, E_FC_HAS, E_FC, E_RISK_NS, E_CONTACT_NS, E_REACHED, E_TSYNC_NS,
 E_STALL_PRED, E_NROWS, E_NDIAG) = range(14)
N_EV = 14
# diagnostics snapshot columns (float64)
D_LEVEL = 0
D_STATE = 1                                      # tk.N_STATE columns
D_SYNC = D_STATE + tk.N_STATE
D_ROTOR, D_FORCE, D_FAULTS, D_RECV, D_REJ = range(D_SYNC + 1, D_SYNC + 6)
D_ST = D_SYNC + 6                                # N_ST columns
D_MSG = D_ST + N_ST                              # N_MSG columns
N_DIAG = D_MSG + N_MSG
# output rows (float64; the time is a separate int64 column)
R_RACE, R_CAGE, R_RACE_ANGLE, R_CAGE_ANGLE, R_TORQUE, R_HEAT, R_CONTACT_HEAT, R_RISK, R_SYNC = range(9)
N_ROW = 9


@njit(cache=True)
def _bisect_left(arr, x):
    """bisect.bisect_left(arr, x) on a sorted array."""
    return np.searchsorted(arr, x, side='left')


@njit(cache=True)
def _ge_exact(t, x):
    """CPython's ``int >= float`` (exact, no rounding of the int) for an int64 ``t`` and a finite float ``x``."""
    return t >= np.int64(math.ceil(x))


@njit(cache=True)
def _row_predict(speeds, forces, nu, cfg, force_n, speed, sync):
    """``transient._RowPredictor.__call__``: (stall_has, stall, tts_has, tts)."""
    if force_n <= 0.0 or speed >= sync:
        if speed >= sync and force_n > 0:
            return False, 0.0, True, 0.0
        return False, 0.0, False, 0.0
    k, fw = _force_weights(forces, force_n)
    n = speeds.shape[0]
    start = _pmax(speed, speeds[0])
    i0 = _bisect_left(speeds, start)
    for i in range(max(i0, 1), n):
        if speeds[i - 1] >= sync:
            break
        a_ = nu[k, i]
        b = a_ + fw * (nu[k + 1, i] - a_)
        if b <= 0.0:
            a_ = nu[k, i - 1]
            a = a_ + fw * (nu[k + 1, i - 1] - a_)
            s = speeds[i - 1] + (speeds[i] - speeds[i - 1]) * (a / (a - b) if a != b else 0.0)
            if s < start:
                return True, start, False, 0.0
            if s < sync:
                return True, s, False, 0.0
            break
    scale = cfg[C_MU] * force_n * cfg[C_BORE] / cfg[C_IEFF]
    top = _pmax(sync, speeds[n - 1]) + 1.0
    total = 0.0
    omega = speed
    if omega < 0.0:
        i = 0
    else:
        i = max(_bisect_right(speeds, omega), 0)
    while omega < sync and i < n + 1:
        # grid(j) / value(j) of the Python version
        g0 = 0.0 if i == 0 else (speeds[i - 1] if i <= n else top)
        g1 = 0.0 if i + 1 == 0 else (speeds[i] if i + 1 <= n else top)
        j = 0 if i == 0 else (i - 1 if i <= n else n - 1)
        a_ = nu[k, j]
        v0 = a_ + fw * (nu[k + 1, j] - a_)
        j = 0 if i + 1 == 0 else (i if i + 1 <= n else n - 1)
        a_ = nu[k, j]
        v1 = a_ + fw * (nu[k + 1, j] - a_)
        upper = _pmin(g1, sync)
        slope = (v1 - v0) / (g1 - g0)
        a = scale * (v0 - slope * g0)
        b = scale * slope
        dt = _time_to(omega, upper, a, b)
        if not math.isfinite(dt):
            return True, omega, False, 0.0
        total += dt
        omega = upper
        i += 1
    return False, 0.0, True, total


@njit(cache=True)
def _predictor(pc, speeds, forces, nu, cfg, now_s, force_n, speed, sync):
    """``Predictor.__call__`` (cache in ``pc``)."""
    if pc[P_HAS] != 0.0:
        t0 = pc[P_T]
        f0 = pc[P_F]
        s0 = pc[P_S]
        d = now_s - t0
        if (0.0 <= d and d < cfg[C_P_PERIOD] and abs(force_n - f0) <= cfg[C_P_FTOL] * _pmax(f0, 1.0)
                and abs(sync - s0) <= cfg[C_P_STOL] * _pmax(s0, 1.0)):
            return
    stall_has, stall, tts_has, tts = _row_predict(speeds, forces, nu, cfg, force_n, speed, sync)
    if stall_has and not math.isfinite(stall):
        stall_has = False
    if tts_has and not math.isfinite(tts):
        tts_has = False
    pc[P_STALL_HAS] = 1.0 if stall_has else 0.0
    pc[P_STALL] = stall if stall_has else 0.0
    pc[P_TTS_HAS] = 1.0 if tts_has else 0.0
    pc[P_TTS] = tts if tts_has else 0.0
    pc[P_HAS] = 1.0
    pc[P_T] = now_s
    pc[P_F] = force_n
    pc[P_S] = sync


@njit(cache=True)
def _whirl_update(wm, st, pc, speeds, forces, nu, cfg, now_s, force_n, race, sync, locked):
    """``WhirlMonitor.update`` (monitor ``wm``), the status written into ``st``."""
    touching = force_n > cfg[C_WCF]
    if touching:
        wm[W_LT_HAS] = 1.0
        wm[W_LT] = now_s
        if wm[W_CS_HAS] == 0.0:
            wm[W_CS_HAS] = 1.0
            wm[W_CS] = now_s
    elif wm[W_CS_HAS] != 0.0 and now_s - wm[W_LT] >= cfg[C_WCLEAR]:
        wm[W_CS_HAS] = 0.0
    in_contact = wm[W_CS_HAS] != 0.0
    contact_time = _pmax(now_s - wm[W_CS], 0.0) if in_contact else 0.0
    sustained = in_contact and contact_time >= cfg[C_WMCT]
    synchronized = locked or race >= (1.0 - cfg[C_SYNC_TOL]) * sync
    stall_has = False
    tts_has = False
    stall = 0.0
    tts = 0.0
    if touching and synchronized:
        tts_has = True
        tts = 0.0
    elif touching:
        _predictor(pc, speeds, forces, nu, cfg, now_s, force_n, race, sync)
        stall_has = pc[P_STALL_HAS] != 0.0
        stall = pc[P_STALL]
        tts_has = pc[P_TTS_HAS] != 0.0
        tts = pc[P_TTS]
    stall_predicted = touching and not synchronized and stall_has
    slow = touching and not synchronized and tts_has and tts > cfg[C_WTTS]
    if not in_contact or synchronized:
        wm[W_RISK] = 0.0
    elif sustained and (stall_predicted or slow):
        wm[W_RISK] = 1.0
    st[S_HAVE] = 1.0
    st[S_RISK] = wm[W_RISK]
    st[S_TOUCHING] = 1.0 if touching else 0.0
    st[S_IN_CONTACT] = 1.0 if in_contact else 0.0
    st[S_SUSTAINED] = 1.0 if sustained else 0.0
    st[S_CT] = contact_time
    st[S_SYNC] = 1.0 if synchronized else 0.0
    st[S_SP] = 1.0 if stall_predicted else 0.0
    st[S_STALL_HAS] = 1.0 if stall_has else 0.0
    st[S_STALL] = stall
    st[S_TTS_HAS] = 1.0 if tts_has else 0.0
    st[S_TTS] = tts


@njit(cache=True)
def _gate_fault(g, fp, ft, code, now_s):
    fp[code] = 1
    ft[code] = now_s
    g[G_REJ] += 1.0
    return False


@njit(cache=True)
def _offer_force(g, gi, fp, ft, cfg, fx, fy, w, stamp_ns, now_s):
    g[G_RECV] += 1.0
    if not (math.isfinite(fx) and math.isfinite(fy)):
        return _gate_fault(g, fp, ft, F_NONFINITE, now_s)
    if not math.isfinite(w) or w > cfg[C_MAX_FORCE]:
        return _gate_fault(g, fp, ft, F_ABSURD, now_s)
    if stamp_ns > 0:
        if stamp_ns < gi[0]:
            if g[G_OOO_HAS] == 0.0:
                g[G_OOO_HAS] = 1.0
                g[G_OOO_S] = now_s
            if now_s - g[G_OOO_S] <= cfg[C_TIMEOUT]:
                return _gate_fault(g, fp, ft, F_STAMP, now_s)
            fp[F_STAMP] = 1
            ft[F_STAMP] = now_s
        gi[0] = stamp_ns
    g[G_OOO_HAS] = 0.0
    g[G_FORCE] = w
    g[G_LAST_F] = now_s
    return True


@njit(cache=True)
def _offer_speed(g, fp, ft, cfg, speed, now_s):
    g[G_RECV] += 1.0
    if not math.isfinite(speed):
        return _gate_fault(g, fp, ft, R_NONFINITE, now_s)
    if speed < 0.0:
        return _gate_fault(g, fp, ft, R_NEGATIVE, now_s)
    if speed > cfg[C_MAX_ROTOR]:
        return _gate_fault(g, fp, ft, R_ABSURD, now_s)
    g[G_ROTOR] = speed
    g[G_LAST_S] = now_s
    return True


@njit(cache=True)
def _gate_faults(g, fp, ft, cfg, now_s):
    """``InputGate.faults`` as a bit mask."""
    mask = 0
    if now_s - g[G_LAST_F] > cfg[C_TIMEOUT]:
        mask |= 1 << F_TIMEOUT
    if now_s - g[G_LAST_S] > cfg[C_TIMEOUT]:
        mask |= 1 << R_TIMEOUT
    for c in range(8):
        if fp[c] != 0:
            if now_s - ft[c] <= cfg[C_HOLD]:
                mask |= 1 << c
            else:
                fp[c] = 0
    return mask


@njit(cache=True)
def _diag(t, state, g, st, msg, ev, sync, diag_t, diag):
    nd = ev[E_NDIAG]
    diag_t[nd] = t
    d = diag[nd]
    d[D_LEVEL] = ev[E_LEVEL]
    for j in range(tk.N_STATE):
        d[D_STATE + j] = state[j]
    d[D_SYNC] = sync
    d[D_ROTOR] = g[G_ROTOR]
    d[D_FORCE] = g[G_FORCE]
    d[D_FAULTS] = ev[E_FAULTS]
    d[D_RECV] = g[G_RECV]
    d[D_REJ] = g[G_REJ]
    for j in range(N_ST):
        d[D_ST + j] = st[j]
    for j in range(N_MSG):
        d[D_MSG + j] = msg[j]
    ev[E_NDIAG] = nd + 1


@njit(cache=True)
def _row(t, state, angles, st, sync, ev, row_t, rows):
    nr = ev[E_NROWS]
    row_t[nr] = t
    r = rows[nr]
    r[R_RACE] = state[tk.OMEGA]
    r[R_CAGE] = state[tk.CAGE]
    r[R_RACE_ANGLE] = angles[0]
    r[R_CAGE_ANGLE] = angles[1]
    r[R_TORQUE] = state[tk.TORQUE]
    r[R_HEAT] = state[tk.HEAT_RATE]
    r[R_CONTACT_HEAT] = state[tk.CONTACT_HEAT_RATE]
    r[R_RISK] = 1.0 if (st[S_HAVE] != 0.0 and st[S_RISK] != 0.0) else 0.0
    r[R_SYNC] = sync
    ev[E_NROWS] = nr + 1


@njit(cache=True)
def _evaluate(t, faults_due, force_n, sync, state, g, fp, ft, wm, st, pc, msg, ev, fsum, speeds, forces, nu, cfg,
              diag_t, diag):
    """Resimulator.run's ``evaluate``."""
    now_s = t * 1e-9
    if faults_due:
        ev[E_FAULTS] = _gate_faults(g, fp, ft, cfg, now_s)
    prev_have = st[S_HAVE] != 0.0
    prev_risk = st[S_RISK] != 0.0
    prev_in_contact = st[S_IN_CONTACT] != 0.0
    _whirl_update(wm, st, pc, speeds, forces, nu, cfg, now_s, force_n, state[tk.OMEGA], sync,
                  state[tk.LOCKED] != 0.0)
    if prev_have:
        dt = t - ev[E_LAST_EVAL]
        if prev_risk:
            ev[E_RISK_NS] += dt
        if prev_in_contact:
            ev[E_CONTACT_NS] += dt
    ev[E_LAST_EVAL] = t
    risk = st[S_RISK] != 0.0
    in_contact = st[S_IN_CONTACT] != 0.0
    sustained = st[S_SUSTAINED] != 0.0
    sp = st[S_SP] != 0.0
    synchronized = st[S_SYNC] != 0.0
    if in_contact:
        if ev[E_FC_HAS] == 0:
            ev[E_FC_HAS] = 1
            ev[E_FC] = t
        if synchronized and ev[E_REACHED] == 0:
            ev[E_REACHED] = 1
            ev[E_TSYNC_NS] = t - ev[E_FC]
        if sustained and sp:
            ev[E_STALL_PRED] = 1
            fsum[2] = st[S_STALL]
    faults = ev[E_FAULTS]
    key = ((1 if risk else 0) | (2 if (sustained and sp) else 0) | (4 if in_contact else 0)
           | (8 if synchronized else 0) | (faults << 4))
    if ev[E_KEY_HAS] == 0 or key != ev[E_KEY]:
        ev[E_KEY_HAS] = 1
        ev[E_KEY] = key
        # diagnostic_level's level; the message is composed later from this snapshot
        level = 0
        if sustained and sp:
            level = 2
        if risk:
            level = max(level, 1)
        if faults:
            level = max(level, 1)
        msg[M_SET] = 1.0
        msg[M_RISK] = st[S_RISK]
        msg[M_IN_CONTACT] = st[S_IN_CONTACT]
        msg[M_SUSTAINED] = st[S_SUSTAINED]
        msg[M_SP] = st[S_SP]
        msg[M_STALL_HAS] = st[S_STALL_HAS]
        msg[M_STALL] = st[S_STALL]
        msg[M_SYNC] = st[S_SYNC]
        msg[M_FAULTS] = faults
        if level != ev[E_LEVEL]:
            ev[E_LEVEL] = level
            _diag(t, state, g, st, msg, ev, sync, diag_t, diag)


# loop state carried from one slice of events to the next: int64 ...
K_I, K_RUNNER_T, K_NEXT_TICK, K_NEXT_DIAG, K_STARTED = range(5)
N_K = 5
# ... and float64
KF_NEXT_SLOT, KF_FORCE, KF_SYNC, KF_PEAK_HEAT, KF_PEAK_CONTACT = range(5)
N_KF = 5


@njit(cache=True, nogil=True)
def run_events(times, src, fx, fy, w, stamps, speeds_in, tables, params, state, angles, speeds, forces, nu, cfg, icfg,
               row_t, rows, diag_t, diag, ev, fsum, g, k, kf, gi, fp, ft, wm, st, pc, msg, stop):
    """The event loop of ``Resimulator.run`` (grid=True) over events ``k[K_I]`` up to ``stop`` (exclusive): a
    run may be cut into slices (for a progress bar), the loop's variables are carried in ``k``/``kf`` and the
    scratch arrays ``gi, fp, ft, wm, st, pc, msg`` (all zeros before the first slice), so slices give the same
    numbers as one call. The end of the run (the last evaluate, row and diagnostics) is done by the slice that
    reaches the last event. Runs without the GIL (the offline replay writes the recorded inputs out meanwhile).
    Returns the runner's time (ns)."""
    n_events = times.shape[0]
    nf = icfg[I_NF]
    t0 = icfg[I_T0]
    step_ns = icfg[I_STEP_NS]
    step_s = step_ns * 1e-9
    tick_ns = icfg[I_TICK_NS]
    diag_ns = icfg[I_DIAG_NS]
    max_steps = icfg[I_MAX_STEPS]
    publish_on_input = icfg[I_PUBLISH_ON_INPUT] != 0
    slot_ns = cfg[C_SLOT_NS]
    k_sync = cfg[C_K_SYNC]
    input_timeout_s = cfg[C_TIMEOUT]

    if k[K_STARTED] == 0:                         # the first slice (k, kf come zeroed)
        g[G_LAST_F] = t0 * 1e-9                   # gate.reset_time(t0 * 1e-9)
        g[G_LAST_S] = t0 * 1e-9
        ev[E_LAST_EVAL] = t0
        k[K_RUNNER_T] = icfg[I_ANCHOR]
        kf[KF_NEXT_SLOT] = -1e18
        k[K_NEXT_TICK] = t0
        k[K_NEXT_DIAG] = t0
        k[K_STARTED] = 1
    runner_t = k[K_RUNNER_T]
    next_slot = kf[KF_NEXT_SLOT]
    force_n = kf[KF_FORCE]
    sync = kf[KF_SYNC]
    next_tick = k[K_NEXT_TICK]
    next_diag = k[K_NEXT_DIAG]
    peak_heat = kf[KF_PEAK_HEAT]
    peak_contact = kf[KF_PEAK_CONTACT]
    i = k[K_I]
    stop = min(stop, n_events)
    while i < stop:
        t = times[i]
        while next_diag <= t:
            _diag(next_diag, state, g, st, msg, ev, sync, diag_t, diag)
            next_diag += diag_ns
        while next_tick <= t:
            tt = next_tick
            n = (tt - runner_t) // step_ns
            if n > 0:
                tk.runner_advance(state, tables, params, angles, n, max_steps, step_s, force_n, sync)
                runner_t += n * step_ns
            _evaluate(tt, True, force_n, sync, state, g, fp, ft, wm, st, pc, msg, ev, fsum, speeds, forces, nu,
                      cfg, diag_t, diag)
            _row(tt, state, angles, st, sync, ev, row_t, rows)
            next_tick += tick_ns
        n = (t - runner_t) // step_ns
        if n > 0:
            tk.runner_advance(state, tables, params, angles, n, max_steps, step_s, force_n, sync)
            runner_t += n * step_ns
        j = src[i]
        i += 1
        rejected = g[G_REJ]
        now_s = t * 1e-9
        if j < nf:
            accepted = _offer_force(g, gi, fp, ft, cfg, fx[j], fy[j], w[j], stamps[j], now_s)
        else:
            accepted = _offer_speed(g, fp, ft, cfg, speeds_in[j - nf], now_s)
        force_n = g[G_FORCE]
        sync = g[G_ROTOR] * k_sync
        if accepted and runner_t <= t:                # the "ahead" sub-step
            n = (runner_t + step_ns - runner_t) // step_ns
            if n > 0:
                tk.runner_advance(state, tables, params, angles, n, 1, step_s, force_n, sync)
                runner_t += n * step_ns
        publish = publish_on_input and _ge_exact(t, next_slot - 0.5 * slot_ns)
        if publish:
            next_slot = _pmax(next_slot, t - slot_ns) + slot_ns
            due = (g[G_REJ] != rejected or ev[E_FAULTS] != 0
                   or now_s - _pmin(g[G_LAST_F], g[G_LAST_S]) > input_timeout_s)
            _evaluate(t, due, force_n, sync, state, g, fp, ft, wm, st, pc, msg, ev, fsum, speeds, forces, nu,
                      cfg, diag_t, diag)
        if state[tk.HEAT_RATE] > peak_heat:
            peak_heat = state[tk.HEAT_RATE]
        if state[tk.CONTACT_HEAT_RATE] > peak_contact:
            peak_contact = state[tk.CONTACT_HEAT_RATE]
        if publish:
            _row(t, state, angles, st, sync, ev, row_t, rows)
            next_tick = t + tick_ns
    k[K_I] = i
    k[K_RUNNER_T] = runner_t
    k[K_NEXT_TICK] = next_tick
    k[K_NEXT_DIAG] = next_diag
    kf[KF_NEXT_SLOT] = next_slot
    kf[KF_FORCE] = force_n
    kf[KF_SYNC] = sync
    kf[KF_PEAK_HEAT] = peak_heat
    kf[KF_PEAK_CONTACT] = peak_contact
    if i < n_events:
        return runner_t
    end = times[n_events - 1]
    _evaluate(end, True, force_n, sync, state, g, fp, ft, wm, st, pc, msg, ev, fsum, speeds, forces, nu, cfg,
              diag_t, diag)
    if ev[E_NROWS] == 0 or row_t[ev[E_NROWS] - 1] != end:
        _row(end, state, angles, st, sync, ev, row_t, rows)
    _diag(end, state, g, st, msg, ev, sync, diag_t, diag)
    fsum[0] = peak_heat
    fsum[1] = peak_contact
    fsum[3] = sync
    return runner_t


# --- the Python side --------------------------------------------------------------------------------------------
#: the smallest slice of events between two progress reports (~2-5 ms of the kernel)
PROGRESS_SLICE_EVENTS = 10_000


def _map_arrays(resim):
    cached = getattr(resim, '_kernel_arrays', None)
    if cached is None:
        amap = resim.amap
        sim = BearingTransient(amap)
        cached = (tk.kernel_tables(amap), tk.kernel_params(sim),
                  np.ascontiguousarray(amap.speeds, np.float64), np.ascontiguousarray(amap.forces, np.float64),
                  np.ascontiguousarray(amap.nu_filled, np.float64))
        resim._kernel_arrays = cached
    return cached


def run(resim, inputs, start_ns=None, progress=None):
    """``resim.run(inputs, start_ns, progress)`` (grid=True) through the kernel: the same (Outputs, Summary)."""
    from .resim import Outputs, Summary
    wall0 = time.perf_counter()
    s = resim.settings
    nf, nsp = len(inputs.force_t), len(inputs.speed_t)
    n_events = nf + nsp
    if n_events == 0 or not resim.grid:
        raise ValueError('the kernel runs grid=True re-simulations of at least one input')
    times = np.concatenate([inputs.force_t, inputs.speed_t]).astype(np.int64)
    kinds = np.concatenate([np.zeros(nf, np.int8), np.ones(nsp, np.int8)])
    order = np.lexsort((kinds, times))
    times = np.ascontiguousarray(times[order])
    src = order.astype(np.int64)
    fx = np.ascontiguousarray(inputs.fx, np.float64)
    fy = np.ascontiguousarray(inputs.fy, np.float64)
    w = np.fromiter(map(math.hypot, fx.tolist(), fy.tolist()), np.float64, nf)
    stamps = np.ascontiguousarray(inputs.force_stamp, np.int64)
    speed_in = np.ascontiguousarray(inputs.speed, np.float64)

    tables, params_arr, speeds, forces, nu = _map_arrays(resim)
    sim = BearingTransient(resim.amap)
    state = tk.state_to_array(sim.state)
    angles = np.zeros(2, np.float64)
    t0 = int(start_ns) if start_ns is not None else int(times[0])
    step_ns = max(int(round(1e9 / s.step_rate)), 1)
    tick_ns = max(int(round(1e9 / s.publish_rate)), 1)
    diag_ns = int(s.diagnostic_period * 1e9)
    max_steps = max(int(s.step_rate * max(0.1, 2.0 / s.publish_rate)), 1)
    p = resim.params
    cfg = np.zeros(N_CFG)
    cfg[[C_MAX_FORCE, C_MAX_ROTOR, C_TIMEOUT, C_HOLD, C_WCF, C_WMCT, C_WTTS, C_WCLEAR, C_SYNC_TOL]] = [
        s.max_contact_force, s.max_rotor_speed, s.input_timeout, s.fault_hold_time, s.whirl_contact_force,
        s.whirl_min_contact_time, s.whirl_time_to_sync_threshold, s.whirl_clear_time, s.sync_tolerance]
    pred = Predictor(None)                                                     # its default cache tolerances
    cfg[[C_P_PERIOD, C_P_FTOL, C_P_STOL]] = [pred.period_s, pred.force_tolerance, pred.sync_tolerance]
    cfg[[C_MU, C_BORE, C_IEFF]] = [p.rotor_race_friction, p.bore_radius_m, p.effective_inertia_kg_m2]
    cfg[C_SLOT_NS] = 1e9 / s.max_output_rate
    cfg[C_K_SYNC] = resim.sync_per_rotor
    icfg = np.zeros(N_ICFG, np.int64)
    icfg[I_T0], icfg[I_ANCHOR], icfg[I_STEP_NS] = t0, t0 - t0 % step_ns, step_ns
    icfg[I_TICK_NS], icfg[I_DIAG_NS], icfg[I_MAX_STEPS] = tick_ns, diag_ns, max_steps
    icfg[I_PUBLISH_ON_INPUT], icfg[I_NF] = int(bool(s.publish_on_input)), nf
    end = int(times[-1])
    cap_rows = n_events + max(end - t0, 0) // tick_ns + 3
    cap_diag = max(end - t0, 0) // max(diag_ns, 1) + cap_rows + 3
    row_t = np.empty(cap_rows, np.int64)
    rows = np.empty((cap_rows, N_ROW), np.float64)
    diag_t = np.empty(cap_diag, np.int64)
    diag = np.empty((cap_diag, N_DIAG), np.float64)
    ev = np.zeros(N_EV, np.int64)
    fsum = np.zeros(4, np.float64)
    g = np.zeros(8, np.float64)
    k = np.zeros(N_K, np.int64)
    kf = np.zeros(N_KF, np.float64)
    scratch = (np.zeros(1, np.int64), np.zeros(8, np.uint8), np.zeros(8, np.float64), np.zeros(5, np.float64),
               np.zeros(N_ST, np.float64), np.zeros(8, np.float64), np.zeros(N_MSG, np.float64))
    # one call without a progress bar; else slices of about 1 % of the events (>= PROGRESS_SLICE_EVENTS each)
    piece = n_events if progress is None else max(PROGRESS_SLICE_EVENTS, -(-n_events // 100))
    while k[K_I] < n_events or k[K_STARTED] == 0:
        run_events(times, src, fx, fy, w, stamps, speed_in, tables, params_arr, state, angles, speeds, forces, nu,
                   cfg, icfg, row_t, rows, diag_t, diag, ev, fsum, g, k, kf, *scratch, int(k[K_I]) + piece)
        if progress is not None:
            progress(int(k[K_I]), n_events)

    nr, nd = int(ev[E_NROWS]), int(ev[E_NDIAG])
    r = rows[:nr]
    outputs = Outputs(row_t[:nr].copy(), r[:, R_RACE].copy(), r[:, R_CAGE].copy(), r[:, R_RACE_ANGLE].copy(),
                      r[:, R_CAGE_ANGLE].copy(), r[:, R_TORQUE].copy(), r[:, R_HEAT].copy(),
                      r[:, R_CONTACT_HEAT].copy(), r[:, R_RISK] != 0.0, r[:, R_SYNC].copy(),
                      [_diagnostic(resim, int(diag_t[k]), diag[k], t0) for k in range(nd)])
    final = tk.array_to_state(state)
    resim.final_state = final
    summary = Summary(messages_replayed=n_events)
    summary.reached_sync = bool(ev[E_REACHED])
    summary.time_to_sync = int(ev[E_TSYNC_NS]) * 1e-9 if ev[E_REACHED] else None
    summary.stall_predicted = bool(ev[E_STALL_PRED])
    summary.stall_speed = float(fsum[2]) if ev[E_STALL_PRED] else None
    summary.inputs_rejected = int(g[G_REJ])
    summary.duration = (end - t0) * 1e-9
    summary.final_race_speed = final.race_speed_rad_s
    summary.final_sync_speed = float(fsum[3])
    summary.whirl_risk_seconds = int(ev[E_RISK_NS]) * 1e-9
    summary.contact_seconds = int(ev[E_CONTACT_NS]) * 1e-9
    summary.peak_heat_rate = max(float(fsum[0]), 0.0)
    summary.peak_contact_heat_rate = max(float(fsum[1]), 0.0)
    summary.heat_energy = final.heat_energy_j
    summary.contact_heat_energy = final.contact_heat_energy_j
    summary.wall_time_s = time.perf_counter() - wall0
    summary.realtime_factor = summary.duration / summary.wall_time_s if summary.wall_time_s > 0 else 0.0
    return outputs, summary


def _faults(mask) -> list[str]:
    mask = int(mask)
    return [code for c, code in enumerate(FAULT_CODES) if mask >> c & 1]


def _opt(has, value):
    return float(value) if has != 0.0 else None


def _diagnostic(resim, t, d, t0):
    """(time, level, message, values) of one snapshot, as Resimulator.run's ``diagnostics``."""
    level = int(d[D_LEVEL])
    m = d[D_MSG:D_MSG + N_MSG]
    if m[M_SET] != 0.0:
        ws = WhirlStatus(m[M_RISK] != 0.0, False, m[M_IN_CONTACT] != 0.0, m[M_SUSTAINED] != 0.0, 0.0,
                         m[M_SYNC] != 0.0, m[M_SP] != 0.0, _opt(m[M_STALL_HAS], m[M_STALL]), None)
        _, message = diagnostic_level(ws, _faults(m[M_FAULTS]))
    else:
        message = ''
    s = d[D_ST:D_ST + N_ST]
    w = None
    if s[S_HAVE] != 0.0:
        w = WhirlStatus(s[S_RISK] != 0.0, s[S_TOUCHING] != 0.0, s[S_IN_CONTACT] != 0.0, s[S_SUSTAINED] != 0.0,
                        float(s[S_CT]), s[S_SYNC] != 0.0, s[S_SP] != 0.0, _opt(s[S_STALL_HAS], s[S_STALL]),
                        _opt(s[S_TTS_HAS], s[S_TTS]))
    state = tk.array_to_state(d[D_STATE:D_STATE + tk.N_STATE])
    gate = SimpleNamespace(rotor_speed_rad_s=float(d[D_ROTOR]), force_n=float(d[D_FORCE]),
                           received=int(d[D_RECV]), rejected=int(d[D_REJ]))
    values = resim._diag_values(state, w, gate, _faults(d[D_FAULTS]), float(d[D_SYNC]), t - t0)
    return t, level, message or LEVEL_NAMES[level], values
