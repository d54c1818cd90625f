"""Replay node in a child process: recorded pace at rate 1 and 2, /clock, filter, offset, loop."""
import signal
import sys

import pytest
from conftest import spin_until
from geometry_msgs.msg import WrenchStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from drill_twin.bag import MessageWriter

WRENCH, JOINTS = '/drill/bit/wrench', '/drill/joint_states'
T0 = 50_000_000_000   # [ns] simulation time of the first message
DT = 50_000_000       # [ns] between wrenches (20 Hz)
N = 41                # wrenches: the bag spans 2.0 s
TIMEOUT = 30.0        # [s] upper bound for one replay run, discovery included


@pytest.fixture
def bag(tmp_path):
    path = tmp_path / 'ref'
    with MessageWriter(path) as writer:
        for i in range(N):
            t = T0 + i * DT
            msg = WrenchStamped()
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t, 1_000_000_000)
            msg.wrench.force.z = float(i)
            writer.write_message(WRENCH, msg, t)
            if i % 4 == 0:
                writer.write_message(JOINTS, JointState(name=['bit'], velocity=[float(i)]), t)
    return path


class _Listener:
    """A use_sim_time node that timestamps every arrival on the monotonic clock."""

    def __init__(self, context):
        self.node = Node('listener', context=context,
                         parameter_overrides=[Parameter('use_sim_time', value=True)])
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.wrenches, self.joints, self.clock = [], [], []
        reliable = QoSProfile(depth=100)
        self.node.create_subscription(WrenchStamped, WRENCH, self._wrench, reliable)
        self.node.create_subscription(JointState, JOINTS, self.joints.append, reliable)
        self.node.create_subscription(
            Clock, '/clock', lambda m: self.clock.append(m.clock.sec * 10**9 + m.clock.nanosec),
            QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))

    def _wrench(self, msg, info):
        # when the replay wrote it (DDS source timestamp [s], the system clock): what its pacing
        # controls, apart from when this process's executor got to it (on a busy host that
        # lagged one message by 264 ms once, beside the suite's other worker)
        self.wrenches.append((info['source_timestamp'] * 1e-9, msg.wrench.force.z))

    def spin_until(self, condition, timeout=TIMEOUT):
        return spin_until(self.executor, condition, timeout)


@pytest.fixture
def listener(ros_context):
    node = _Listener(ros_context)
    yield node
    node.node.destroy_node()


def _replay(child_process, *args):
    return child_process([sys.executable, '-m', 'drill_twin.nodes.replay', *args])


@pytest.mark.parametrize('rate', [1.0, 2.0])
def test_recorded_pace_and_clock(bag, child_process, listener, rate):
    rep = _replay(child_process, str(bag), '--ros-args', '-p', f'rate:={rate}',
                  '-p', 'wait_for_subscribers:=1')
    assert listener.spin_until(lambda: len(listener.wrenches) == N and rep.proc.poll() is not None)
    assert rep.proc.returncode == 0  # exits by itself at the end of the bag
    assert [v for _, v in listener.wrenches] == [float(i) for i in range(N)]
    assert [m.velocity[0] for m in listener.joints] == [float(i) for i in range(0, N, 4)]

    # Pace: the offsets at which the replay wrote the messages against the recorded offsets
    # divided by the rate. 5 % of the 2 s / rate span is 100 ms (50 ms at rate 2); deadline
    # pacing is ~1 ms, so both the total span and every single message must land inside it.
    first = listener.wrenches[0][0]
    expected = [i * DT / 1e9 / rate for i in range(N)]
    actual = [t - first for t, _ in listener.wrenches]
    span = expected[-1]
    assert abs(actual[-1] - span) <= 0.05 * span
    assert max(abs(a - e) for a, e in zip(actual, expected)) <= 0.05 * span

    # /clock follows the bag: non-decreasing, inside the bag, ending at its last log time; the
    # use_sim_time node's clock is there too.
    clock = listener.clock
    assert clock and clock == sorted(clock)
    assert T0 <= clock[0] and clock[-1] == T0 + (N - 1) * DT
    assert len(clock) >= N
    listener.spin_until(lambda: listener.node.get_clock().now().nanoseconds == clock[-1], 2.0)
    assert listener.node.get_clock().now().nanoseconds == clock[-1]


def test_filter_offset_loop_and_sigterm(bag, child_process, listener):
    rep = _replay(child_process, '--ros-args', '-p', f'bag:={bag}', '-p', 'rate:=4.0',
                  '-p', 'start_offset:=1.5', '-p', 'loop:=true', '-p', f'topics:=[{WRENCH}]',
                  '-p', 'clock:=false', '-p', 'wait_for_subscribers:=1')
    tail = [float(i) for i in range(30, N)]  # stamps >= T0 + 1.5 s
    assert listener.spin_until(lambda: len(listener.wrenches) >= 2 * len(tail) + 3)
    code, out = rep.stop(signal.SIGTERM)
    assert code == 0, out
    values = [v for _, v in listener.wrenches]
    assert values[:2 * len(tail)] == tail + tail  # looped
    assert listener.joints == [] and listener.clock == []


def _fails(child_process, *args, code=1):
    rep = _replay(child_process, *args)
    assert rep.proc.wait(timeout=TIMEOUT) == code
    out = rep.proc.stdout.read()
    assert 'Traceback' not in out
    errors = [line for line in out.splitlines() if line.startswith('replay: error: ')]
    assert len(errors) == 1, out
    return errors[0]


def test_bad_bags_give_one_line(tmp_path, bag, child_process):
    missing = tmp_path / 'missing'
    assert _fails(child_process, str(missing)) == f'replay: error: {missing}: does not exist'
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'\x00garbage' * 100)
    error = _fails(child_process, '--ros-args', '-p', f'bag:={junk}')
    assert 'junk.mcap: is not an MCAP file' in error
    data = (bag / 'ref_0.mcap').read_bytes()
    (bag / 'ref_0.mcap').write_bytes(data[:len(data) // 2])
    assert 'ref_0.mcap: is truncated or unfinished' in _fails(child_process, str(bag))
    assert 'no bag given' in _fails(child_process, code=2)   # a bad argument (runtime policy)


def test_a_live_bag_holds_clock_and_diagnostics_and_replays_with_its_clock(
        ros_domain, tmp_path, child_process, listener):
    """A live recording keeps /clock and /diagnostics (issue 22); played without the replay's own
    clock (``clock:=false``, as ``ros2 bag play`` without ``--clock``), the recorded /clock drives
    a use_sim_time node to the bag's end."""
    from drill_twin.apps.live import run_live
    from drill_twin.bag import BagReader
    from drill_twin.bag.ros import deserialize

    duration = 3.0   # [s] simulated, at factor 2: 1.5 s of wall time, a /diagnostics or more
    summary = run_live(duration=duration, real_time_factor=2.0, publish_rate=100.0,
                       record=tmp_path / 'live', log_dir=tmp_path / 'logs',
                       domain_id=int(ros_domain), sim_params={'model': 'M1'})
    assert summary.exit_codes['recorder'] == 0, summary.format()
    with BagReader(tmp_path / 'live') as reader:
        assert {'/clock', '/diagnostics', JOINTS} <= set(reader.topics)
        clock = [(r.log_time_ns, deserialize(r.data, r.type_name).clock)
                 for r in reader.records(['/clock'])]
        diagnostics = [r.log_time_ns for r in reader.records(['/diagnostics'])]
        joints = len(list(reader.records([JOINTS])))
        span = (reader.start_ns, reader.end_ns)
    values = [c.sec * 10**9 + c.nanosec for _, c in clock]
    assert [t for t, _ in clock] == values   # a /clock message is logged at its own value
    assert values == sorted(values) and values[-1] == int(duration * 1e9)
    assert len(values) >= int(duration * 100)   # one per publish tick at 100 Hz
    # /diagnostics at simulated receive time, inside the run (its wall stamps would put it
    # 56 years after the rest)
    assert diagnostics and all(span[0] <= t <= int(duration * 1e9) for t in diagnostics)
    assert span[1] <= int(duration * 1e9)

    listener.spin_until(lambda: False, 0.2)   # what it heard of the live run itself
    listener.joints.clear()
    listener.clock.clear()
    rep = _replay(child_process, str(tmp_path / 'live'), '--ros-args', '-p', 'rate:=4.0',
                  '-p', 'clock:=false', '-p', f'topics:=[{JOINTS},/clock]',
                  '-p', 'wait_for_subscribers:=1')
    done = listener.spin_until(lambda: len(listener.joints) == joints
                               and rep.proc.poll() is not None)
    # the replay starts once it sees the listener's subscription; the listener may match the
    # replay's writer a moment later and miss the first few (seen once: 296 of 300)
    assert done or (rep.proc.poll() is not None and len(listener.joints) >= joints - 10), \
        (len(listener.joints), joints, rep.stop())
    assert rep.proc.returncode == 0
    got = listener.clock   # best effort: a few may drop, the order and the end hold
    assert got == sorted(got) and set(got) <= set(values) and len(got) >= 0.9 * len(values)
    assert got[-1] == values[-1]
    listener.spin_until(lambda: listener.node.get_clock().now().nanoseconds == values[-1], 2.0)
    assert listener.node.get_clock().now().nanoseconds == values[-1]
