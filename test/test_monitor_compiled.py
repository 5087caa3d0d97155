"""The monitor loop compiled by numba against the same source interpreted (``BEARING_ROS_JIT=0``): the same output
rows, diagnostics, final records and progress reports, compared with ``==``, on recordings with every kind of bad
input and several node settings (test/monitor_cases.py). Each path runs in a process of its own."""
from __future__ import annotations

import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip('numba', reason='numba is not installed: there is no compiled path to compare')

CASES = Path(__file__).with_name('monitor_cases.py')


def _run(tmp_path: Path, jit: str) -> dict:
    out = tmp_path / f'cases_jit{jit}.pkl'
    env = dict(os.environ, BEARING_ROS_JIT=jit)
    env['PYTHONPATH'] = os.pathsep.join([str(CASES.parent.parent), env.get('PYTHONPATH', '')])
    subprocess.run([sys.executable, str(CASES), str(tmp_path), str(out)], env=env, check=True, timeout=600)
    return pickle.loads(out.read_bytes())


@pytest.mark.slow
def test_compiled_and_interpreted_loops_agree_exactly(tmp_path, model_maps):
    compiled = _run(tmp_path, '1')
    interpreted = _run(tmp_path, '0')
    assert compiled.pop('compiled') is True and interpreted.pop('compiled') is False
    assert compiled.keys() == interpreted.keys() and len(compiled) == 10
    for key in compiled:
        rows_c, diag_c, model_c, state_c, reports_c = compiled[key]
        rows_i, diag_i, model_i, state_i, reports_i = interpreted[key]
        assert len(rows_c['time_ns']) > 300, key
        for name, column in rows_c.items():
            other = rows_i[name]
            assert column.dtype == other.dtype and column.shape == other.shape, (key, name)
            bad = np.flatnonzero(column != other)
            assert len(bad) == 0, f'{key} {name}: row {bad[0]}: {column[bad[0]]!r} vs {other[bad[0]]!r}'
        assert diag_c == diag_i, key
        assert model_c == model_i, key
        assert state_c == state_i, key
        assert reports_c == reports_i, key
    # the bad inputs were seen, and the slices carried the loop's state over (997 events each)
    rows, diag, model, state, reports = compiled['bad inputs A']
    assert state['inputs_rejected'] > 100 and len(reports) > 5
    assert all(b[0] - a[0] == 997 for a, b in zip(reports, reports[1:-1]))
    messages = ' '.join(d[2] + d[3]['input_fault'] for d in diag)
    for code in ('contact_force:nonfinite', 'contact_force:absurd', 'contact_force:stamp_order',
                 'contact_force:timeout', 'rotor_speed:timeout', 'rotor_speed:negative'):
        assert code in messages, code
    rows = compiled['example B'][0]                              # B locked at sync, with the locked race's heat
    locked = np.abs(rows['race_speed_rad_s'] - rows['sync_speed_rad_s']) < 1e-6
    assert np.count_nonzero(locked & (rows['heat_rate_w'] > 20e3)) > 100
    rows = compiled['settings 1'][0]                             # no publish on input: only the 100 Hz ticks
    assert set(np.diff(rows['time_ns'][:-1]).tolist()) == {10_000_000}


def test_the_compiled_cache_is_kept_per_version_of_the_sources(tmp_path):
    """The disk cache of numba goes to one directory per digest of the modules with compiled functions (a compiled
    function carries the code it calls from other modules, which numba's own per-file cache key misses); the
    NUMBA_CACHES_KEPT newest are kept, and nothing else in the cache root is touched."""
    from bearing_ros.model.jit import NUMBA_CACHES_KEPT, jitted_sources_digest, numba_cache_dir

    digest = jitted_sources_digest()
    assert len(digest) == 16 and digest == jitted_sources_digest()
    old = []
    for k in range(NUMBA_CACHES_KEPT + 2):
        d = tmp_path / f'{k:016x}'
        d.mkdir()
        os.utime(d, (1_000_000 + k, 1_000_000 + k))
        old.append(d)
    other = tmp_path / 'model_16dce180c66338b9'          # not a digest directory: left alone
    other.mkdir()
    here = numba_cache_dir(tmp_path)
    assert here == tmp_path / digest and here.is_dir()
    kept = sorted(p.name for p in tmp_path.iterdir())
    assert kept == sorted([digest, other.name] + [d.name for d in old[-(NUMBA_CACHES_KEPT - 1):]])
