"""`colcon build` then `ros2 run chugo_vehicle <exe>`, proven without ros2cli.

The package's tracked files are copied to a temporary workspace and built with colcon (from
PyPI). Each executable is then resolved the way ``ros2 run`` does it: the ament index gives
the package prefix, the executable is ``<prefix>/lib/chugo_vehicle/<exe>``.
"""
import os
from pathlib import Path
import shutil
import subprocess
import sys

import pytest

REPO = Path(__file__).resolve().parent.parent
EXECUTABLES = ['sensor_bridge', 'body_estimator', 'reference_generator',
               'traction_controller', 'vehicle_sim', 'bag_recorder', 'bag_player', 'chugo']


@pytest.fixture(scope='module')
def colcon_install(tmp_path_factory):
    """Build a copy of the package with colcon; return the install base."""
    ws = tmp_path_factory.mktemp('colcon_ws')
    src = ws / 'src' / 'chugo_vehicle'
    tracked = subprocess.run(['git', 'ls-files', '-z'], cwd=REPO, capture_output=True,
                             check=True).stdout.decode().split('\0')
    for name in filter(None, tracked):
        if name.startswith('bags/') or not (REPO / name).is_file():
            continue
        target = src / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / name, target)
    colcon = Path(sys.prefix) / 'bin' / 'colcon'
    result = subprocess.run(
        [str(colcon), '--log-base', str(ws / 'log'), 'build', '--base-paths', str(ws / 'src'),
         '--build-base', str(ws / 'build'), '--install-base', str(ws / 'install')],
        cwd=ws, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    return ws / 'install'


def _ros2_run_path(install: Path, exe: str) -> Path:
    """Resolve an executable as ``ros2 run`` does (ament index → prefix → lib/<pkg>/exe)."""
    script = ('from ament_index_python.packages import get_package_prefix;'
              "print(get_package_prefix('chugo_vehicle'))")
    env = dict(os.environ, AMENT_PREFIX_PATH=str(install / 'chugo_vehicle'))
    prefix = subprocess.run([sys.executable, '-c', script], env=env, capture_output=True,
                            text=True, check=True).stdout.strip()
    return Path(prefix) / 'lib' / 'chugo_vehicle' / exe


def test_ament_index_and_share(colcon_install):
    """The resource marker, package.xml and config files are installed under share/."""
    pkg = colcon_install / 'chugo_vehicle'
    assert (pkg / 'share/ament_index/resource_index/packages/chugo_vehicle').is_file()
    assert (pkg / 'share/chugo_vehicle/package.xml').is_file()
    for name in ('vehicle.yaml',):
        assert (pkg / 'share/chugo_vehicle/config' / name).is_file()
    for pattern in ('*.yaml', '*.xml'):    # *.xml: the Fast DDS profiles file
        installed = {p.name for p in (pkg / 'share/chugo_vehicle/config').glob(pattern)}
        assert installed == {p.name for p in (REPO / 'config').glob(pattern)}, pattern


@pytest.mark.parametrize('exe', EXECUTABLES)
def test_executable_resolves_like_ros2_run(colcon_install, exe):
    """Every executable is at <prefix>/lib/chugo_vehicle/<exe>, executable, importable."""
    path = _ros2_run_path(colcon_install, exe)
    assert path.is_file() and os.access(path, os.X_OK), path
    assert f"'console_scripts', '{exe}'" in path.read_text()
    site = next((colcon_install / 'chugo_vehicle' / 'lib').glob('python3*/site-packages'))
    env = dict(os.environ, PYTHONPATH=str(site),
               AMENT_PREFIX_PATH=str(colcon_install / 'chugo_vehicle'))
    check = subprocess.run(
        [sys.executable, '-c',
         'import importlib.metadata as md, chugo_vehicle; '
         f"(ep,) = md.entry_points(group='console_scripts', name='{exe}'); "
         'assert callable(ep.load()); print(chugo_vehicle.__file__)'],
        env=env, cwd=colcon_install, capture_output=True, text=True, timeout=60)
    assert check.returncode == 0, check.stderr
    assert str(site) in check.stdout      # the installed copy, not the source tree


def test_installed_cli_runs_from_the_install(colcon_install):
    """The installed ``chugo`` runs (its help) with only the install on the path."""
    path = _ros2_run_path(colcon_install, 'chugo')
    site = next((colcon_install / 'chugo_vehicle' / 'lib').glob('python3*/site-packages'))
    env = dict(os.environ, PYTHONPATH=str(site),
               AMENT_PREFIX_PATH=str(colcon_install / 'chugo_vehicle'))
    result = subprocess.run([sys.executable, str(path), '--help'], env=env,
                            cwd=colcon_install, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert 'usage: chugo' in result.stdout
