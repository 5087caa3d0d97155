"""The compiled event loop (bearing_ros/recording/resim_kernel.py) against the Python ``Resimulator.run``
(grid=True): the same output rows, summary and diagnostics, compared with ``==``, not closeness."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("numba", reason="numba is not installed: the compiled event loop (issue 4) is optional")

from bearing_ros.model.parameters import preset                        # noqa: E402
from bearing_ros.nodes.monitor import NodeSettings                     # noqa: E402
from bearing_ros.recording.mcap_reader import open_recording           # noqa: E402
from bearing_ros.recording.offline import recorded_inputs              # noqa: E402
from bearing_ros.recording.resim import Inputs, Resimulator            # noqa: E402
from bearing_ros.recording.scenario import BENCH, EXAMPLE              # noqa: E402
from bearing_ros.recording.synthetic import make_recording             # noqa: E402

OUT_FIELDS = ('t', 'race_speed', 'cage_speed', 'race_angle', 'cage_angle', 'net_torque', 'heat_rate',
              'contact_heat_rate', 'whirl_risk', 'sync_speed')


def _inputs(tmp_path, bearing, scenario):
    path = make_recording(tmp_path / f'{bearing}.mcap', bearing, scenario, rate_hz=1000.0, inputs_only=True)
    inputs, _ = recorded_inputs(open_recording(path))
    return inputs


def _bad(inputs: Inputs, seed: int = 4) -> Inputs:
    """NaN / infinite / absurd forces and speeds, negative speeds, out-of-order stamps (single ones and a restarted
    publisher's earlier clock for longer than input_timeout), zero stamps, gaps longer than input_timeout."""
    rng = np.random.default_rng(seed)
    fx, fy, stamp = inputs.fx.copy(), inputs.fy.copy(), inputs.force_stamp.copy()
    speed = inputs.speed.copy()
    nf, ns = len(fx), len(speed)
    for k in rng.choice(nf, 40, replace=False):
        fx[k] = rng.choice([np.nan, np.inf, -np.inf, 1e6, 60000.0])
    for k in rng.choice(nf, 30, replace=False):
        stamp[k] -= int(rng.integers(1, 50)) * 1_000_000          # single late samples
    stamp[rng.choice(nf, 20, replace=False)] = 0                   # unstamped
    a = nf // 2
    stamp[a:a + 800] -= 10_000_000_000                             # a restarted publisher (0.8 s of old stamps)
    for k in rng.choice(ns, 40, replace=False):
        speed[k] = rng.choice([np.nan, np.inf, -1.0, -1e-9, 2e4])
    ft, st = inputs.force_t.copy(), inputs.speed_t.copy()
    keep_f = np.ones(nf, bool)
    keep_s = np.ones(ns, bool)
    keep_f[int(nf * 0.35):int(nf * 0.35) + 1200] = False          # force gap 1.2 s > input_timeout
    keep_s[int(ns * 0.7):int(ns * 0.7) + 1200] = False            # speed gap 1.2 s
    keep_f[int(nf * 0.85):int(nf * 0.85) + 600] = False           # both gone 0.6 s
    keep_s[int(ns * 0.85):int(ns * 0.85) + 600] = False
    return Inputs(ft[keep_f], stamp[keep_f], fx[keep_f], fy[keep_f], st[keep_s], speed[keep_s])


def _compare(amap, settings, inputs, start_ns=None, progress=None):
    py = Resimulator(amap, settings, kernel=False)
    kr = Resimulator(amap, settings, kernel=True)
    out_p, sum_p = py.run(inputs, start_ns)
    out_k, sum_k = kr.run(inputs, start_ns, progress=progress)
    for name in OUT_FIELDS:
        a, b = getattr(out_p, name), getattr(out_k, name)
        assert a.dtype == b.dtype and a.shape == b.shape, name
        bad = np.flatnonzero(a != b)
        assert len(bad) == 0, f'{name}: first mismatch at row {bad[0]} (t {out_p.t[bad[0]]}): {a[bad[0]]!r} vs {b[bad[0]]!r}'
    assert len(out_p.diagnostics) == len(out_k.diagnostics)
    for k, (dp, dk) in enumerate(zip(out_p.diagnostics, out_k.diagnostics)):
        assert dp == dk, f'diagnostic {k}: {dp} vs {dk}'
    sp, sk = dataclasses.asdict(sum_p), dataclasses.asdict(sum_k)
    for key in ('wall_time_s', 'realtime_factor'):
        sp.pop(key), sk.pop(key)
    assert sp == sk
    assert dataclasses.asdict(py.final_state) == dataclasses.asdict(kr.final_state)
    return out_p, sum_p


@pytest.mark.parametrize('bearing', ['A', 'C'])
@pytest.mark.parametrize('scenario', ['EXAMPLE', 'BENCH'])
def test_kernel_equals_python(tmp_path, model_maps, bearing, scenario):
    inputs = _inputs(tmp_path, bearing, {'EXAMPLE': EXAMPLE, 'BENCH': BENCH}[scenario])
    settings = NodeSettings().replace(rotor_radius=preset(bearing).rotor_radius_m)
    out, summary = _compare(model_maps[bearing], settings, inputs)
    assert len(out.t) > 1000 and len(out.diagnostics) >= 4


@pytest.mark.parametrize('bearing', ['A', 'C'])
def test_kernel_equals_python_bad_inputs(tmp_path, model_maps, bearing, monkeypatch):
    """Also cut into slices of 997 events (the progress bar's): the loop's state carries over exactly."""
    from bearing_ros.recording import resim_kernel
    monkeypatch.setattr(resim_kernel, 'PROGRESS_SLICE_EVENTS', 997)
    inputs = _bad(_inputs(tmp_path, bearing, EXAMPLE))
    settings = NodeSettings().replace(rotor_radius=preset(bearing).rotor_radius_m)
    reports = []
    out, summary = _compare(model_maps[bearing], settings, inputs, progress=lambda done, total: reports.append(
        (done, total)))
    n = inputs.count
    assert len(reports) == -(-n // 997) and reports[-1] == (n, n)
    assert all(b[0] - a[0] == 997 for a, b in zip(reports, reports[1:-1]))
    assert summary.inputs_rejected > 100
    messages = ' '.join(d[2] + d[3]['input_fault'] for d in out.diagnostics)
    for code in ('contact_force:nonfinite', 'contact_force:absurd', 'contact_force:stamp_order',
                 'contact_force:timeout', 'rotor_speed:timeout', 'rotor_speed:negative'):
        assert code in messages, code


def test_kernel_equals_python_other_settings(tmp_path, model_maps, monkeypatch):
    """Start before the first input, slow ticks (catch-up steps), fast diagnostics, no publish on input; in
    slices of 1 % of the events (PROGRESS_SLICE_EVENTS 1), 100 boundaries."""
    from bearing_ros.recording import resim_kernel
    monkeypatch.setattr(resim_kernel, 'PROGRESS_SLICE_EVENTS', 1)
    inputs = _bad(_inputs(tmp_path, 'A', EXAMPLE), seed=7)
    base = NodeSettings().replace(rotor_radius=preset('A').rotor_radius_m)
    for changes in ({'publish_rate': 3.0, 'diagnostic_period': 0.05, 'step_rate': 2000.0},
                    {'publish_on_input': False, 'fault_hold_time': 0.0},
                    {'max_output_rate': 300.0, 'input_timeout': 0.05, 'whirl_time_to_sync_threshold': 0.01}):
        _compare(model_maps['A'], base.replace(**changes), inputs, start_ns=int(inputs.force_t[0]) - 123_456_789,
                 progress=lambda done, total: None)
