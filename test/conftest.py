"""Shared fixtures: DDS kept on this host on a domain of its own, rclpy contexts, child nodes."""
import os
import random
import re
import signal
import subprocess
import sys
import time

import pytest

# On pytest-xdist workers (DRILL_TWIN_TEST_WORKERS=2 ./test.sh) each worker draws its domains from a
# share of its own, so tests on two workers never share a domain.
_WORKER = os.environ.get('PYTEST_XDIST_WORKER', 'gw0')
_SLOT = int(_WORKER[2:]) if _WORKER[2:].isdigit() else 0
_SLOTS = max(int(os.environ.get('PYTEST_XDIST_WORKER_COUNT', '1')), _SLOT + 1)


def _domain_in(low: int, high: int) -> int:
    """Return a random domain of this worker's share of [low, high]."""
    size = (high - low + 1) // _SLOTS
    return random.Random().randint(low + _SLOT * size, low + (_SLOT + 1) * size - 1)


# Before anything imports rclpy: discovery stays on localhost, on a domain no other run uses.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(_domain_in(1, 100)))
if 'AMENT_PREFIX_PATH' not in os.environ:
    os.environ['AMENT_PREFIX_PATH'] = sys.prefix

#: a test starts ROS nodes if it takes one of these fixtures or its module builds nodes itself
_ROS_FIXTURES = {'ros_domain', 'ros_context', 'child_process'}
_BUILDS_NODES = re.compile(r'rclpy|node_command|ChildNode|Monitor\(|nodes\.launch')
_builds_nodes: dict = {}


def pytest_collection_modifyitems(config, items):
    """Put every test that starts ROS nodes in one xdist group: one worker runs them in turn.

    They are real-time and timing-judged; the pure computations run beside them on the other
    worker (``--dist loadgroup``). Without xdist the mark does nothing.
    """
    for item in items:
        path = str(item.fspath)
        if path not in _builds_nodes:
            _builds_nodes[path] = bool(_BUILDS_NODES.search(open(path).read()))
        if _ROS_FIXTURES & set(getattr(item, 'fixturenames', ())) or _builds_nodes[path]:
            item.add_marker(pytest.mark.xdist_group('ros'))


@pytest.fixture
def ros_domain(monkeypatch):
    """Pick a fresh ROS_DOMAIN_ID for one test (so concurrent node tests never see each other)."""
    domain = str(_domain_in(101, 232))  # Fast DDS allows 0..232; 1..100 are the sessions'
    monkeypatch.setenv('ROS_DOMAIN_ID', domain)
    return domain


@pytest.fixture
def ros_context(ros_domain):
    """Provide an initialised rclpy context of this test's domain; shut down afterwards."""
    import rclpy
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(ros_domain))
    yield ctx
    rclpy.try_shutdown(context=ctx)


def spin_until(executor, condition, timeout):
    """Spin `executor` until `condition()` is true or `timeout` [s] passes; return condition()."""
    end = time.monotonic() + timeout
    while not condition() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    return condition()


class Child:
    """A node in a child process that is always stopped: SIGINT, then SIGTERM, then SIGKILL."""

    def __init__(self, args, **kwargs):
        self.proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True, **kwargs)

    def stop(self, sig=signal.SIGINT, timeout=10.0):
        """Send `sig`, wait up to `timeout` [s]; return (exit code, output)."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            out, _ = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.terminate()
            try:
                out, _ = self.proc.communicate(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                out, _ = self.proc.communicate()
            return None, out
        return self.proc.returncode, out


@pytest.fixture
def child_process():
    """Start child node processes by calling the fixture with their argv; all stop at the end."""
    children = []

    def start(args, **kwargs):
        child = Child(args, **kwargs)
        children.append(child)
        return child

    yield start
    for child in children:
        child.stop(signal.SIGKILL, timeout=5)


#: [s wall] the sim's /diagnostics period in the tests that wait on what it says (default 1 s)
SIM_STATS_PERIOD = 0.2


def watch_diagnostics(mon) -> list:
    """Record /diagnostics on the Monitor `mon`'s node apart from its records; return the list.

    Records are ``(wall time [s, monotonic], DiagnosticArray)``, as the Monitor's.
    """
    from diagnostic_msgs.msg import DiagnosticArray

    from drill_twin.interface import qos as Q, topics as T
    records = []
    mon.node.create_subscription(DiagnosticArray, T.DIAGNOSTICS,
                                 lambda msg: records.append((time.monotonic(), msg)),
                                 Q.MONITOR_QOS)
    return records


def watch_written(node, topic: str, cls, qos=None) -> list:
    """Record `topic` on `node` with the time its writer wrote each message; return the list.

    Records are ``(source time [s, the system clock], message)``: the DDS source timestamp,
    what a node's pacing controls, apart from when this process's executor got to the message
    (on a busy host that lags by up to hundreds of ms).
    """
    from drill_twin.interface import qos as Q
    records = []
    node.create_subscription(cls, topic, lambda msg, info: records.append(
        (info['source_timestamp'] * 1e-9, msg)), Q.MONITOR_QOS if qos is None else qos)
    return records


def status_values(records, name: str = 'sim: stepping') -> dict:
    """Return the values of the newest status `name` in Monitor /diagnostics records ({}: none)."""
    for _, arr in reversed(records):
        for status in arr.status:
            if status.name == name:
                return {kv.key: kv.value for kv in status.values}
    return {}


def sim_values(records) -> dict:
    """Return the values of the sim's newest /diagnostics in Monitor records ({}: none yet)."""
    return status_values(records)


def sim_ready(records, readers=(), speed=None) -> bool:
    """Tell whether the sim's /diagnostics say it is ready to be resumed.

    Its writers matched `readers` (`readers_matched`) and, if `speed` [rad/s] is given, it filed
    that speed command (it says so also while paused).
    """
    from drill_twin.interface.messages import readers_matched
    values = sim_values(records)
    if not readers_matched(values, readers):
        return False
    if speed is None:
        return True
    last = values.get('speed_command_last', 'none')
    return last != 'none' and abs(float(last) - speed) <= 1e-5 * abs(speed)   # printed to 6 digits


def record_sim_run(ros_context, child_process, duration, params=None, topics=None,
                   before_resume=None, start_timeout=30.0):
    """Run the sim node paused, record `topics`, resume it and stop it at `duration` [s].

    `params`: more sim parameters; `topics`: relative name -> message class (``joint_states``
    is always recorded: it says when the run is done); `before_resume(monitor)` runs once the
    sim's writer of every topic has matched the monitor (the sim's /diagnostics are in
    ``monitor.records['/diagnostics']``). Returns name -> the messages received; asserts the
    node exits 0.
    """
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    from std_srvs.srv import SetBool

    from drill_twin.interface import messages as msgs, qos as Q, topics as T
    from drill_twin.apps.live import Monitor, node_command
    child = child_process(node_command('drill_twin.nodes.sim', params={
        'start_paused': True, 'duration': duration, 'stats_period': SIM_STATS_PERIOD,
        **(params or {})}))
    watched = {T.JOINT_STATES: JointState, **(topics or {})}
    mon = Monitor({**{t: (cls, Q.MONITOR_QOS, None) for t, cls in watched.items()},
                   T.DIAGNOSTICS: (DiagnosticArray, Q.MONITOR_QOS, None)}, context=ros_context)
    try:
        # resumed once the sim's writers have matched the monitor: every sample reaches it
        assert mon.spin_until(lambda: sim_ready(mon.records[T.DIAGNOSTICS], list(watched)),
                              start_timeout), sim_values(mon.records[T.DIAGNOSTICS])
        if before_resume is not None:
            before_resume(mon)
        reply = mon.call(SetBool, '/sim/pause', SetBool.Request(data=False))
        assert reply is not None and reply.success
        joints = mon.records[T.JOINT_STATES]
        assert mon.spin_until(lambda: joints and msgs.seconds_of(joints[-1][1].header.stamp)
                              >= duration - 1e-6, duration + 15.0)
        mon.spin_for(0.3)
        code, out = child.stop(signal.SIGINT)
    finally:
        mon.close()
    assert code == 0, out
    return {t: [m for _, m in mon.records[t]] for t in watched}


def interrupt_calibrate(args, phase: str, pause: float = 0.0):
    """Run ``drill-twin calibrate ARGS``, Ctrl-C it once its first progress line names `phase`.

    `pause` [s] more after that line. Returns (exit code, stderr). The progress line comes
    after 5 s of fitting: the fit must run longer than that.
    """
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    proc = subprocess.Popen([sys.executable, '-m', 'drill_twin.cli', 'calibrate', *args],
                            cwd=root, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        line = proc.stderr.readline()
        assert line.startswith(f'calibrate: {phase}'), line
        time.sleep(pause)
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=60)
    finally:
        proc.kill()
    return proc.returncode, stderr


def first_progress_line(proc, timeout: float = 60.0) -> str:
    """Return the first stderr line of a long `simulate` (after 5 s of stepping), or ''.

    A signal sent after it lands while the run steps: past the imports and the kernel's load,
    which a loaded host can stretch beyond any fixed sleep.
    """
    import select
    ready, _, _ = select.select([proc.stderr], [], [], timeout)
    return proc.stderr.readline() if ready else ''
