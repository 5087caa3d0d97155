"""One model cache (issue 24, item 4): ``make``, ``make test``, ``make run`` and the console scripts use the same
directory, ``$BEARING_ROS_CACHE_DIR`` or ``$XDG_CACHE_HOME/bearing_ros`` (``~/.cache/bearing_ros``), so after
``make run`` the first ``bearing_replay --offline`` of the example recording neither builds a map nor compiles the
loop (what its summary says: ``map_source``, ``compiled_loop``; no wall-clock time is asserted).

The environment of the commands is a user's shell: no BEARING_ROS_CACHE_DIR (the tests themselves use whatever
cache the developer or CI has, the user's by default).
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
#: make must not rebuild the venv for these runs (the tests run in it)
NO_REBUILD = ['-o', '.venv/.requirements.stamp', '-o', '.venv/.editable.stamp']
PROBE = 'from bearing_ros.model.load_distribution import default_cache_dir; print(default_cache_dir())'


def _shell_env(**extra) -> dict[str, str]:
    """os.environ as a user's shell has it: without BEARING_ROS_CACHE_DIR and make's own variables."""
    dropped = ('BEARING_ROS_CACHE_DIR', 'MAKEFLAGS', 'MAKELEVEL', 'MFLAGS')
    env = {k: v for k, v in os.environ.items() if k not in dropped}
    env['PYTHONPATH'] = str(REPO)
    env.update(extra)
    return env


def _make(*args, env, timeout=600) -> subprocess.CompletedProcess:
    return subprocess.run(['make', '-s', '--no-print-directory', *NO_REBUILD, *args], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL)


def _script(name: str) -> str:
    """The console script ``name`` of this venv (``make`` installs them into .venv/bin)."""
    path = Path(sys.executable).parent / name
    if not path.is_file():
        pytest.skip(f'{name} is not installed in {path.parent} (run make)')
    return str(path)


@pytest.mark.skipif(shutil.which('make') is None, reason='needs make')
@pytest.mark.parametrize('xdg', [None, 'xdg'])
def test_make_run_and_the_console_scripts_resolve_one_cache(tmp_path, xdg):
    """The cache directory `make run` hands its command is the one a console script started from the same shell
    uses (the recipe's python replaced by one that prints it)."""
    env = _shell_env(**({'XDG_CACHE_HOME': str(tmp_path / xdg)} if xdg else {}))
    if not xdg:
        env.pop('XDG_CACHE_HOME', None)          # the default: a shell that sets none
    made = _make('run', f'PY={sys.executable} -c "{PROBE}"', env=env)
    assert made.returncode == 0, made.stderr
    script = subprocess.run([sys.executable, '-c', PROBE], env=env, capture_output=True, text=True, timeout=60)
    expected = (tmp_path / xdg if xdg else Path.home() / '.cache') / 'bearing_ros'
    assert made.stdout.strip().splitlines()[-1] == script.stdout.strip() == str(expected)


@pytest.mark.slow
@pytest.mark.ros
@pytest.mark.skipif(shutil.which('make') is None, reason='needs make')
def test_after_make_run_the_first_offline_replay_builds_and_compiles_nothing(tmp_path, ros_domain):
    """`make run` (its node on a domain of its own), then `bearing_replay --offline examples/touchdown_a.mcap` in a
    fresh process: the map came from the disk cache and the compiled loop too."""
    env = _shell_env(BEARING_ROS_LOG_DIR=str(tmp_path / 'runs'))
    made = _make('run', f'RUN_OUT={tmp_path / "touchdown.png"}', env=env, timeout=900)
    assert made.returncode == 0, made.stdout[-2000:] + made.stderr[-2000:]
    assert (tmp_path / 'touchdown.png').is_file()
    proc = subprocess.run([_script('bearing_replay'), '--offline', str(REPO / 'examples' / 'touchdown_a.mcap'),
                           '--out', str(tmp_path / 'replay'), '--no-plot'], env=env, capture_output=True, text=True,
                          timeout=300, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((tmp_path / 'replay' / 'summary.json').read_text())
    assert summary['map_source'] == 'cache'
    assert summary['compiled_loop'] in ('cache', 'interpreted')        # interpreted: numba not installed
