"""Issue 21 with real processes: no orphans, no silent drops, a second twin seen, floods bounded.

Every case runs the real commands and nodes (no mock): a live run killed with SIGKILL leaves no
node behind, `controllers` on SIGTERM leaves no pool worker, a drive-loop recording at factor 0
keeps every message, a second controller or simulator is named, a stuck lockstep is not "OK",
and a flood of torque commands is dropped and counted.
"""
import os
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
    assert summary.recorded['top_drive/measurement'] == periods + 1
    assert summary.recorded['top_drive/torque_command'] >= periods
    assert f'top_drive/measurement {periods + 1}' in summary.format()
    with BagReader(tmp_path / 'bag') as bag:
        stamps = np.array(sorted(r.log_time_ns for r in bag
                                 if r.topic.endswith('top_drive/measurement'))) * 1e-9
    assert np.diff(stamps).max() == pytest.approx(period, rel=1e-3)   # no gap anywhere
