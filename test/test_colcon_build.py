"""The package builds with colcon and installs what `ros2 run` / `ros2 launch` would need.

colcon (colcon-core + colcon-ros from requirements.txt) runs from the test's own venv, without any
sourced ROS: colcon-ros identifies the repo root as an ``ros.ament_python`` package and builds it
with the venv's setuptools. The build goes to a temporary workspace (never into the repo).

The installed environment is then set up the way ``source install/setup.bash`` would
(AMENT_PREFIX_PATH += <install>/bearing_ros, PYTHONPATH += its site-packages), and every console
script declared in setup.py is checked the way ``ros2 run bearing_ros <exe>`` finds it:
``get_package_prefix('bearing_ros')/lib/bearing_ros/<exe>``, executable, ``<exe> --help`` exits 0.
"""
from __future__ import annotations

import ast
import configparser
import os
import re
import shutil
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from ros_helpers import ros_env

REPO = Path(__file__).resolve().parents[1]
PACKAGE = 'bearing_ros'
ENTRY_POINT_RE = re.compile(r'^\s*([A-Za-z0-9_.-]+)\s*=\s*([A-Za-z0-9_.]+)\s*:\s*([A-Za-z0-9_.]+)\s*$')


def declared_console_scripts() -> dict[str, str]:
    """Every ``name = module:function`` string literal in setup.py (so new scripts are covered)."""
    tree = ast.parse((REPO / 'setup.py').read_text())
    scripts = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            m = ENTRY_POINT_RE.match(node.value)
            if m:
                scripts[m.group(1)] = f'{m.group(2)}:{m.group(3)}'
    return scripts


DECLARED = declared_console_scripts()


def colcon_executable() -> str:
    here = Path(sys.executable).parent / 'colcon'
    found = str(here) if here.exists() else shutil.which('colcon')
    if not found:
        pytest.fail('colcon not found next to the test interpreter nor on PATH '
                    '(colcon-core/colcon-ros are in requirements.txt)')
    return found


class Install:
    def __init__(self, root: Path):
        self.root = root
        self.prefix = root / 'install' / PACKAGE
        matches = sorted(self.prefix.glob('lib/python3*/site-packages'))
        assert matches, f'no site-packages under {self.prefix}'
        self.site_packages = matches[0]

    def env(self, domain_id: int) -> dict[str, str]:
        """os.environ as `source install/setup.bash` would leave it, on an isolated ROS domain."""
        env = ros_env(domain_id)
        env['AMENT_PREFIX_PATH'] = os.pathsep.join(
            p for p in (str(self.prefix), os.environ.get('AMENT_PREFIX_PATH', '')) if p)
        # Only the installed copy: not the source tree that pytest.ini puts on sys.path.
        env['PYTHONPATH'] = str(self.site_packages)
        return env

    def entry_points(self) -> dict[str, str]:
        files = sorted(self.site_packages.glob(f'{PACKAGE}-*.egg-info/entry_points.txt'))
        assert files, f'no {PACKAGE}-*.egg-info/entry_points.txt in {self.site_packages}'
        parser = configparser.ConfigParser()
        parser.optionxform = str
        parser.read(files[0])
        if not parser.has_section('console_scripts'):
            return {}
        return {k: re.sub(r'\s+', '', v) for k, v in parser.items('console_scripts')}


@pytest.fixture(scope='module')
def colcon_install(tmp_path_factory) -> Install:
    ws = tmp_path_factory.mktemp('colcon_ws')
    leftovers = ['build', 'install', 'log', f'{PACKAGE}.egg-info']
    before = {name for name in leftovers if (REPO / name).exists()}
    env = {k: v for k, v in os.environ.items() if not k.startswith('COLCON_')}
    env['COLCON_HOME'] = str(ws / 'colcon_home')  # no user defaults/mixins
    env.pop('PYTHONPATH', None)
    cmd = [colcon_executable(), '--log-base', str(ws / 'log'), 'build',
           '--base-paths', str(REPO), '--packages-select', PACKAGE,
           '--build-base', str(ws / 'build'), '--install-base', str(ws / 'install')]
    t0 = time.monotonic()
    proc = subprocess.run(cmd, cwd=ws, env=env, stdin=subprocess.DEVNULL, capture_output=True,
                          text=True, timeout=600)
    elapsed = time.monotonic() - t0
    output = proc.stdout + proc.stderr
    assert proc.returncode == 0, f'colcon build failed ({proc.returncode}):\n{output}'
    assert f'Finished <<< {PACKAGE}' in output, f'colcon did not build {PACKAGE}:\n{output}'
    print(f'colcon build: {elapsed:.1f} s')
    created = {name for name in leftovers if (REPO / name).exists()} - before
    assert not created, f'colcon build wrote {sorted(created)} into the source tree'
    return Install(ws)


def test_setup_py_declares_console_scripts():
    assert DECLARED, 'setup.py declares no console_scripts entry point'
    assert 'bearing-model' in DECLARED


def test_version_matches_package_xml():
    xml_version = ET.parse(REPO / 'package.xml').getroot().findtext('version')
    setup_src = (REPO / 'setup.py').read_text()
    m = re.search(r"version\s*=\s*['\"]([^'\"]+)['\"]", setup_src)
    assert m, 'no version= in setup.py'
    assert m.group(1) == xml_version, f'setup.py version {m.group(1)} != package.xml {xml_version}'


def test_installed_entry_points_match_setup_py(colcon_install):
    assert colcon_install.entry_points() == DECLARED


def test_ament_index_and_share(colcon_install, monkeypatch):
    prefix = colcon_install.prefix
    marker = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / PACKAGE
    assert marker.is_file(), f'missing ament index marker {marker}'
    share = prefix / 'share' / PACKAGE
    for rel in ('package.xml', 'config/bearing_a.yaml'):
        assert (share / rel).is_file(), f'share/{PACKAGE}/{rel} not installed'
    for src in sorted((REPO / 'config').glob('*.yaml')):
        assert (share / 'config' / src.name).is_file(), f'config/{src.name} not installed'
    for src in sorted((REPO / 'examples').glob('*.mcap')):
        assert (share / 'examples' / src.name).is_file(), f'examples/{src.name} not installed'

    from ament_index_python.packages import get_package_prefix, get_package_share_directory
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(prefix))
    assert Path(get_package_prefix(PACKAGE)) == prefix
    assert Path(get_package_share_directory(PACKAGE)) == share


def test_installed_python_package_is_complete(colcon_install):
    """Every source file of the package is installed (catches a missing __init__.py / package_data)."""
    def files(root: Path) -> set[str]:
        return {p.relative_to(root).as_posix() for p in root.rglob('*')
                if p.is_file() and '__pycache__' not in p.parts and p.suffix != '.pyc'}

    source = files(REPO / PACKAGE)
    installed = files(colcon_install.site_packages / PACKAGE)
    missing = sorted(source - installed)
    assert not missing, (f'not installed by colcon (missing __init__.py in a subpackage, or a data file '
                         f'without package_data?): {missing}')


@pytest.mark.parametrize('exe', sorted(DECLARED))
def test_console_script_runs_like_ros2_run(colcon_install, exe, ros_domain, monkeypatch, tmp_path):
    from ament_index_python.packages import get_package_prefix

    env = colcon_install.env(ros_domain)
    monkeypatch.setenv('AMENT_PREFIX_PATH', env['AMENT_PREFIX_PATH'])
    path = Path(get_package_prefix(PACKAGE)) / 'lib' / PACKAGE / exe  # what `ros2 run` executes
    assert path.is_file(), f'{path} missing (setup.cfg install_scripts?)'
    assert os.access(path, os.X_OK), f'{path} is not executable'
    proc = subprocess.run([str(path), '--help'], cwd=tmp_path, env=env, stdin=subprocess.DEVNULL,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, (f'{exe} --help exited {proc.returncode}\n'
                                  f'stdout:\n{proc.stdout}\nstderr:\n{proc.stderr}')
    assert proc.stdout.strip(), f'{exe} --help printed nothing'
