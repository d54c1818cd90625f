"""Issue 21 with real processes: no orphans, no silent drops, a second twin seen, floods bounded.

Every case runs the real commands and nodes (no mock): a live run killed with SIGKILL leaves no
node behind, `controllers` on SIGTERM leaves no pool worker, a drive-loop recording at factor 0
keeps every message, a second controller or simulator is named, a stuck lockstep is not "OK",
and a flood of torque commands is dropped and counted.
"""
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _children(pid: int) -> set[int]:
    """Direct children of `pid` (Linux /proc)."""
    out = set()
    for task in Path(f'/proc/{pid}/task').glob('*'):
        try:
            out.update(int(x) for x in (task / 'children').read_text().split())
        except OSError:
            pass
    return out


def _alive(pid: int) -> bool:
    try:
        with open(f'/proc/{pid}/stat') as f:
            return f.read().split(') ')[1][0] != 'Z'
    except OSError:
        return False


def _wait(condition, timeout: float, step: float = 0.1) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(step)
    return condition()


def _cli(*args: str, **kwargs) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-m', 'drill_twin.cli', *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kwargs)


@pytest.mark.skipif(not sys.platform.startswith('linux'), reason='PR_SET_PDEATHSIG is Linux')
def test_sigkill_of_live_leaves_no_node_running(ros_domain, tmp_path):
    """SIGKILL of `drill-twin live` (as an OOM kill would): its nodes end within seconds."""
    proc = _cli('live', '--duration', '600', '--no-record')
    try:
        # the sim, the controller: both started and up (their python has loaded rclpy)
        assert _wait(lambda: len(_children(proc.pid)) >= 2, 60.0), proc.stderr
        kids = _children(proc.pid)
        assert _wait(lambda: all(Path(f'/proc/{k}/maps').read_text().count('rclpy') > 0
                                 for k in kids if _alive(k)), 60.0)
        proc.kill()
        proc.wait(10)
        assert _wait(lambda: not any(_alive(k) for k in kids), 20.0), \
            f'orphans left: {[k for k in kids if _alive(k)]}'
    finally:
        if proc.poll() is None:
            proc.kill()
        for k in _children(proc.pid):
            os.kill(k, signal.SIGKILL)


@pytest.mark.skipif(not sys.platform.startswith('linux'), reason='PR_SET_PDEATHSIG is Linux')
def test_a_node_whose_launcher_is_gone_stops_at_once(ros_domain, tmp_path):
    """A node told to die with a launcher that no longer exists stops itself (exit 0)."""
    from drill_twin.nodes.lifeline import PARENT_ENV
    env = dict(os.environ, **{PARENT_ENV: '999999999'})   # not our pid: re-parented already
    done = subprocess.run([sys.executable, '-m', 'drill_twin.nodes.controller'], env=env,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert 'stopped during start-up; nothing was started' in done.stderr


def test_controllers_on_sigterm_stops_its_pool_workers(tmp_path):
    """`drill-twin controllers --jobs 2` on SIGTERM: exit 130, as Ctrl-C, no worker left."""
    proc = _cli('controllers', '--quick', '--duration', '60', '--jobs', '2', '--no-figures',
                '--out', str(tmp_path / 'out'))
    try:
        assert _wait(lambda: len(_children(proc.pid)) >= 2, 120.0), proc.stderr
        workers = _children(proc.pid)
        time.sleep(1.0)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == 130, err
        assert 'interrupted' in err and 'Traceback' not in err
        assert _wait(lambda: not any(_alive(w) for w in workers), 10.0)
    finally:
        if proc.poll() is None:
            proc.kill()


def test_bench_calibrate_on_sigterm_stops_its_pool_workers():
    """`drill-twin bench-calibrate --workers 2` on SIGTERM: exit 130 within seconds, no worker
    left. Its fits take ~20 s each: it used to finish them first (the main thread asleep on a
    result, the workers taking SIGTERM as the task's KeyboardInterrupt): 21-28 s."""
    proc = _cli('bench-calibrate', '--logs', '4', '--workers', '2', '--window', '4')
    try:
        assert _wait(lambda: len(_children(proc.pid)) >= 2, 120.0), proc.stderr
        workers = _children(proc.pid)
        time.sleep(1.0)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=8)   # 0.3 s here; a busy host's margin
        assert proc.returncode == 130, err
        assert 'Traceback' not in err
        assert _wait(lambda: not any(_alive(w) for w in workers), 10.0)
    finally:
        if proc.poll() is None:
            proc.kill()


def test_a_drive_loop_recording_at_factor_zero_keeps_every_message(ros_domain, tmp_path):
    """Flow control covers the per-period topics: every measurement and command is in the bag."""
    import numpy as np

    from drill_twin.apps.live import run_live
    from drill_twin.bag import BagReader
    summary = run_live(duration=3.0, real_time_factor=0.0, record=tmp_path / 'bag',
                       drive=ROOT / 'config' / 'drive_soft_torque.yaml',
                       log_dir=tmp_path / 'logs', domain_id=int(ros_domain))
    assert all(c == 0 for c in summary.exit_codes.values()), summary.format()
    periods = int(summary.diagnostics['control_periods'])
    period = float(summary.diagnostics['control_period'])
    assert periods == round(3.0 / period)     # the whole run: t = 0 .. 3 s
    assert summary.missing() == {}, summary.format()
    # every stamp t = 0 .. 3 s once at least: a lockstep sim re-sends the measurement it waits on
    # after 0.2 s without its command (a controller slow to its first answer on a busy host), and
    # the bag keeps that message too (a clean CI once held 1510 for 1509 stamps)
    recorded = summary.recorded['top_drive/measurement']
    assert recorded >= periods + 1
    assert summary.recorded['top_drive/torque_command'] >= periods
    assert f'top_drive/measurement {recorded}' in summary.format()
    with BagReader(tmp_path / 'bag') as bag:
        stamps = np.array(sorted(r.log_time_ns for r in bag
                                 if r.topic.endswith('top_drive/measurement'))) * 1e-9
    assert len(stamps) == recorded
    unique = np.unique(stamps)
    assert len(unique) == periods + 1 and 3.0 - period < unique[-1] <= 3.0
    assert np.diff(unique).max() == pytest.approx(period, rel=1e-3)   # no gap anywhere


# -- the simulator node: a second publisher, a stuck lockstep, a flood ---------------------------
SIM, DRIVE = 'drill_twin.nodes.sim', 'drill_twin.nodes.drive_controller'
LOCKSTEP = {'top_drive': 'inertia', 'lockstep': True, 'real_time_factor': 1.0,
            'duration': 0.0, 'profile_rate': 0.0, 'stats_period': 0.2}


def _diag_monitor(ros_context, extra=None):
    from diagnostic_msgs.msg import DiagnosticArray

    from drill_twin.apps.live import Monitor
    from drill_twin.interface.topics import DIAGNOSTICS

    def status(msg):
        s = msg.status[0]
        return s.level[0], s.message, {kv.key: kv.value for kv in s.values}, msg.header.stamp
    return Monitor({DIAGNOSTICS: (DiagnosticArray, 10, status), **(extra or {})},
                   context=ros_context)


def _drive_file(tmp_path):
    import yaml
    path = tmp_path / 'drive.yaml'
    path.write_text(yaml.safe_dump({'law': 'stiff_pi', 'period': 0.002}))
    return str(path)


def test_a_second_drive_controller_is_named_and_on_diagnostics(ros_context, child_process,
                                                               tmp_path):
    from drill_twin.apps.live import node_command
    sim = child_process(node_command(SIM, params=LOCKSTEP))
    for _ in range(2):
        child_process(node_command(DRIVE, params={'drive_file': _drive_file(tmp_path)}))
    mon = _diag_monitor(ros_context)
    diags = mon.records['/diagnostics']
    key = 'publishers top_drive/torque_command'
    try:
        assert mon.spin_until(lambda: any(d[2].get(key) == '2' for _, d in diags), 60.0)
        level, message, values, _ = next(d for _, d in diags if d[2].get(key) == '2')
        code, out = sim.stop(signal.SIGINT)
    finally:
        mon.close()
    assert level >= 1 and 'more than one publisher on top_drive/torque_command' in message
    assert code == 0 and 'more than one node publishes on /top_drive/torque_command' in out
    assert out.count('more than one node publishes on /top_drive/torque_command') == 1  # once


def test_a_second_simulator_in_the_namespace_is_named(ros_context, child_process):
    from drill_twin.apps.live import node_command
    params = {'start_paused': True, 'stats_period': 0.2}
    sims = [child_process(node_command(SIM, params=params)) for _ in range(2)]
    mon = _diag_monitor(ros_context)
    diags = mon.records['/diagnostics']
    try:
        assert mon.spin_until(lambda: any(d[2].get('publishers joint_states') == '2'
                                          for _, d in diags), 60.0)
        mon.spin_for(1.5)   # the other one's check too (once a second)
        results = [sim.stop(signal.SIGINT) for sim in sims]
    finally:
        mon.close()
    assert [code for code, _ in results] == [0, 0]
    assert any('a second simulator publishes on /joint_states (2 publishers)' in out
               for _, out in results)


def test_diagnostics_say_when_lockstep_is_stuck_on_refused_commands(ros_context,
                                                                    child_process):
    """Every command refused: the run stands at t = 0 and /diagnostics says so (WARN)."""
    from geometry_msgs.msg import WrenchStamped

    from drill_twin.apps.live import node_command
    from drill_twin.interface import messages, qos as Q
    from drill_twin.interface.topics import TORQUE_COMMAND
    sim = child_process(node_command(SIM, params=LOCKSTEP))
    mon = _diag_monitor(ros_context)
    pub = mon.node.create_publisher(WrenchStamped, TORQUE_COMMAND, Q.COMMAND_QOS)
    diags = mon.records['/diagnostics']

    def stuck():
        pub.publish(messages.torque_command_msg(float('inf'), 0.0))   # refused: not finite
        return any('lockstep waits at t = 0.000000 s' in d[1]
                   and int(d[2]['commands_rejected']) > 0 for _, d in diags)
    try:
        assert mon.spin_until(stuck, 60.0)
        level, message, values, stamp = next(d for _, d in diags if 'lockstep waits' in d[1]
                                             and int(d[2]['commands_rejected']) > 0)
        code, out = sim.stop(signal.SIGINT)
    finally:
        mon.close()
    assert code == 0, out
    assert level == 1 and float(values['sim_time']) == 0.0
    assert 'commands rejected)' in message
    assert stamp.sec == 0 and stamp.nanosec == 0     # stamped with simulated time: t = 0


def test_a_flood_of_torque_commands_is_dropped_and_counted(ros_context, child_process,
                                                           tmp_path):
    """20 commands per period from a second publisher: at most 4 filed, the rest counted."""
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState

    from drill_twin.apps.live import node_command
    from drill_twin.interface import messages, qos as Q
    from drill_twin.interface.topics import DRIVE_MEASUREMENT, TORQUE_COMMAND
    from drill_twin.nodes._commands import PER_PERIOD
    sim = child_process(node_command(SIM, params=LOCKSTEP))
    child_process(node_command(DRIVE, params={'drive_file': _drive_file(tmp_path)}))
    mon = _diag_monitor(ros_context, {DRIVE_MEASUREMENT: (
        JointState, Q.MONITOR_QOS, lambda m: messages.seconds_of(m.header.stamp))})
    pub = mon.node.create_publisher(WrenchStamped, TORQUE_COMMAND, Q.COMMAND_QOS)
    diags, meas = mon.records['/diagnostics'], mon.records[DRIVE_MEASUREMENT]
    flood = 20

    def flooded():
        if meas:
            for _ in range(flood):
                pub.publish(messages.torque_command_msg(0.0, meas[-1][1]))
        return any(int(d[2].get('commands_dropped', 0)) >= 100 for _, d in diags)
    try:
        assert mon.spin_until(flooded, 60.0)
        _, _, values, _ = next(d for _, d in diags if int(d[2]['commands_dropped']) >= 100)
        code, out = sim.stop(signal.SIGINT)
    finally:
        mon.close()
    assert code == 0 and 'torque commands dropped' in out
    periods, filed = int(values['control_periods']), int(values['torque_commands'])
    assert periods > 0
    assert filed <= PER_PERIOD * (periods + 1) + PER_PERIOD   # the bound per period holds


def test_a_second_live_run_in_the_same_domain_and_namespace_refuses(ros_domain, tmp_path):
    """Two twins would read each other's states: the second refuses before it resumes."""
    first = _cli('live', '--duration', '600', '--no-record')
    try:
        # the first one's nodes up: its simulator publishes (a monitor in this domain sees it)
        assert _wait(lambda: len(_children(first.pid)) >= 2, 60.0)
        first_children = _children(first.pid)
        # its sim up and stepping, as its own /diagnostics say (a fixed 8 s assumed its imports
        # and discovery took no longer on a busy host)
        mon = _diag_monitor(None)
        try:
            assert mon.spin_until(lambda: any(
                v.get('pid') in {str(pid) for pid in first_children} and text == 'running'
                for _, (_, text, v, _) in mon.records['/diagnostics']), 60.0), first.poll()
        finally:
            mon.close()
        assert first.poll() is None
        second = subprocess.run([sys.executable, '-m', 'drill_twin.cli', 'live', '--duration',
                                 '5', '--no-record'], cwd=ROOT, capture_output=True, text=True,
                                timeout=120)
    finally:
        first.send_signal(signal.SIGINT)
        first.communicate(timeout=30)
    assert second.returncode == 2, second.stderr
    # seen before its nodes started (discovery within 1 s), by a second publisher of the
    # states or the commands once its own nodes were up, or by the first's sim's pid on
    # /diagnostics: any way, before it resumed
    named = [f'another simulator (pid {pid}) runs as /drill/sim' for pid in first_children]
    assert ('publisher(s) on /drill/joint_states' in second.stderr
            and 'another twin runs in namespace /drill' in second.stderr
            or re.search(r'2 publishers on /drill/(joint_states|top_drive/command) in ROS_DOMAIN_ID'
                         r' \d+: another twin \(or controller\) runs in namespace /drill',
                         second.stderr)
            or any(text in second.stderr for text in named)), second.stderr
    assert 'live run:' not in second.stdout          # nothing ran, nothing summarised
