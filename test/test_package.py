"""The package as ROS 2 sees it: colcon builds it, and `ros2 run drill_twin <name>` finds every
console entry point exactly the way ros2cli resolves it (ros2-mcap.md section 3)."""
import configparser
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXPECTED = {'drill-twin', 'sim', 'controller', 'drive_controller', 'recorder', 'replay', 'view',
            'estimator'}


def ros2_run_resolve(package, executable):
    """ros2cli jazzy get_executable_path: the package prefix from the ament index, then the
    executable files under <prefix>/lib/<package>/ with that exact basename."""
    from ament_index_python.packages import get_package_prefix
    base = Path(get_package_prefix(package)) / 'lib' / package
    found = [Path(d) / f for d, dirs, files in os.walk(base)
             for f in files if f == executable and os.access(Path(d) / f, os.X_OK)]
    found = [p for p in found
             if not any(part.startswith('.') for part in p.relative_to(base).parts)]
    if len(found) != 1:
        raise LookupError(f'{executable}: {len(found)} executables found in {base}')
    return found[0]


@pytest.fixture(scope='module')
def colcon_install(tmp_path_factory):
    work = tmp_path_factory.mktemp('colcon')
    colcon = Path(sys.executable).parent / 'colcon'
    result = subprocess.run(
        [str(colcon), '--log-base', str(work / 'log'), 'build', '--base-paths', str(ROOT),
         '--build-base', str(work / 'build'), '--install-base', str(work / 'install')],
        cwd=work, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    return work / 'install'


def console_scripts(install):
    (info,) = (install / 'drill_twin' / 'lib').glob('python3*/site-packages/drill_twin*-info')
    entry_points = configparser.ConfigParser()
    entry_points.read(info / 'entry_points.txt')
    return set(entry_points['console_scripts'])


def test_every_entry_point_is_where_ros2_run_looks(colcon_install, monkeypatch):
    prefix = colcon_install / 'drill_twin'
    monkeypatch.setenv('AMENT_PREFIX_PATH', f'{prefix}{os.pathsep}{sys.prefix}')
    names = console_scripts(colcon_install)
    assert names == EXPECTED
    for name in names:
        path = ros2_run_resolve('drill_twin', name)
        assert path == prefix / 'lib' / 'drill_twin' / name
        assert os.access(path, os.X_OK)
    assert (prefix / 'share' / 'drill_twin' / 'config' / 'paper.yaml').is_file()
    assert (prefix / 'share' / 'drill_twin' / 'package.xml').is_file()


def test_the_installed_command_runs(colcon_install, monkeypatch):
    prefix = colcon_install / 'drill_twin'
    monkeypatch.setenv('AMENT_PREFIX_PATH', f'{prefix}{os.pathsep}{sys.prefix}')
    site = next((prefix / 'lib').glob('python3*/site-packages'))
    env = {**os.environ, 'PYTHONPATH': f'{site}{os.pathsep}{os.environ.get("PYTHONPATH", "")}'}
    out = subprocess.run([str(ros2_run_resolve('drill_twin', 'drill-twin')), 'modes', '--json'],
                         capture_output=True, text=True, env=env, timeout=120, check=True)
    assert json.loads(out.stdout)['frequencies_hz'][0] == pytest.approx(0.4534, abs=1e-4)


def test_the_installed_sim_runs_and_publishes(colcon_install, monkeypatch, ros_context,
                                              child_process):
    """`ros2 run drill_twin sim`, as ros2cli would start it from a colcon install, drills."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from std_msgs.msg import Float64

    from conftest import spin_until

    prefix = colcon_install / 'drill_twin'
    monkeypatch.setenv('AMENT_PREFIX_PATH', f'{prefix}{os.pathsep}{sys.prefix}')
    site = next((prefix / 'lib').glob('python3*/site-packages'))
    env = {**os.environ, 'PYTHONPATH': f'{site}{os.pathsep}{os.environ.get("PYTHONPATH", "")}'}
    sim = child_process([str(ros2_run_resolve('drill_twin', 'sim')), '--ros-args', '-p',
                         'model:=M1'], env=env)
    node = Node('listener', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    speeds = []
    node.create_subscription(Float64, 'bit/angular_speed', lambda m: speeds.append(m.data), 10)
    try:
        assert spin_until(executor, lambda: len(speeds) >= 20, 30.0), sim.stop()[1]
    finally:
        executor.shutdown()
        node.destroy_node()
    code, out = sim.stop()
    assert code == 0, out
    assert all(abs(w) < 100.0 for w in speeds)   # finite bit speeds [rad/s] of a drilling M1
