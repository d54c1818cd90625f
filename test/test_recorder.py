"""Recorder node in a child process: round trip, SIGINT/SIGTERM finish, SIGKILL + recover, a full
disk, bad parameters, and signals during start-up."""
import os
import random
import signal
import sys
import time

import pytest
import yaml
from conftest import spin_until
from test_bag_full_disk import tmpfs
from geometry_msgs.msg import WrenchStamped
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from drill_twin.bag import BagReader, bag_info, deserialize, recover
from drill_twin.bag.cdr import serialize

NS = '/drill'
WRENCH, JOINTS, ROP = f'{NS}/bit/wrench', f'{NS}/joint_states', f'{NS}/rop'
T0 = 100_000_000_000  # [ns] simulation time of the first message
DT = 10_000_000       # [ns] between messages (100 Hz)
MATCH_TIMEOUT = 20.0  # [s] discovery across processes takes 0-3 s here; generous for loaded CI


def _recorder(child_process, bag_dir, name, *params):
    return child_process([sys.executable, '-m', 'drill_twin.nodes.recorder', '--ros-args',
                          '-r', f'__ns:={NS}', '-p', f'bag_dir:={bag_dir}',
                          '-p', f'bag_name:={name}', '-p', 'discovery_period:=0.2', *params])


def _stamp(msg, t):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t, 1_000_000_000)
    return msg


def _wrench(i):
    msg = _stamp(WrenchStamped(), T0 + i * DT)
    msg.header.frame_id = 'bit'
    msg.wrench.force.z, msg.wrench.torque.z = -5000.0 - i, 0.5 * i
    return msg


def _joints(i):
    return _stamp(JointState(name=['top_drive', 'bit'], velocity=[10.0, 0.1 * i]), T0 + i * DT)


class _Talker:
    """The twin's side: publishers under /drill, one outside it, and /clock."""

    def __init__(self, context):
        self.node = Node('talker', namespace=NS, context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.wrench = self.node.create_publisher(WrenchStamped, 'bit/wrench', 10)
        self.joints = self.node.create_publisher(JointState, 'joint_states', 10)
        self.rop = self.node.create_publisher(Float64, 'rop', 10)
        self.other = self.node.create_publisher(Float64, '/other/noise', 10)
        self.clock = self.node.create_publisher(
            Clock, '/clock', QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))

    def tick(self, t):
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(t, 1_000_000_000)
        self.clock.publish(msg)

    def wait_matched(self, publishers, clock_t=None):
        def matched():
            if clock_t is not None:
                self.tick(clock_t)
            return all(p.get_subscription_count() >= 1 for p in publishers)
        assert spin_until(self.executor, matched, MATCH_TIMEOUT), 'recorder never subscribed'

    def acked(self, publishers):
        for p in publishers:
            assert p.wait_for_all_acked(Duration(seconds=5.0))

    def close(self):
        self.node.destroy_node()


@pytest.fixture
def talker(ros_context):
    t = _Talker(ros_context)
    yield t
    t.close()


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_round_trip_and_clean_finish(tmp_path, child_process, talker, sig):
    n = 100
    rec = _recorder(child_process, tmp_path, 'live', '-p', 'use_sim_time:=true')
    talker.wait_matched([talker.wrench, talker.joints, talker.rop, talker.clock], clock_t=T0)
    for _ in range(5):  # the recorder's sim clock is at T0 before data flows
        talker.tick(T0)
        talker.executor.spin_once(timeout_sec=0.02)
    sent = {WRENCH: [], JOINTS: []}
    for i in range(n):
        talker.tick(T0 + i * DT)
        sent[WRENCH].append(_wrench(i))
        talker.wrench.publish(sent[WRENCH][-1])
        if i % 5 == 0:
            sent[JOINTS].append(_joints(i))
            talker.joints.publish(sent[JOINTS][-1])
            talker.rop.publish(Float64(data=float(i)))
            talker.other.publish(Float64(data=-1.0))
        time.sleep(DT / 1e9)
    talker.acked([talker.wrench, talker.joints, talker.rop])
    code, out = rec.stop(sig)
    assert code == 0, out
    assert talker.other.get_subscription_count() == 0  # outside the namespace: not recorded

    bag = tmp_path / 'live'
    assert sorted(p.name for p in bag.iterdir()) == ['live_0.mcap', 'metadata.yaml']
    with BagReader(bag) as reader:   # /clock too, by default (record_clock)
        assert sorted(reader.topics) == sorted(['/clock', JOINTS, ROP, WRENCH])
        assert reader.topics[WRENCH].qos[0]['reliability'] == 'reliable'
        records = list(reader)
    ticks = [r for r in records if r.topic == '/clock']   # logged at its own value
    assert ticks and all(r.log_time_ns == (lambda c: c.sec * 10**9 + c.nanosec)(
        deserialize(r.data, r.type_name).clock) for r in ticks)
    assert {r.log_time_ns for r in ticks} <= {T0 + i * DT for i in range(n)}
    by_topic = {topic: [r for r in records if r.topic == topic] for topic in (WRENCH, JOINTS, ROP)}
    assert [len(v) for v in by_topic.values()] == [n, n // 5, n // 5]
    # Written without re-encoding: the bytes equal the in-process (batch) serialisation.
    for topic in (WRENCH, JOINTS):
        assert [r.data for r in by_topic[topic]] == [serialize(m) for m in sent[topic]]
    # Log time = header stamp (simulation time); header-less rop: the sim clock at receipt.
    assert [r.log_time_ns for r in by_topic[WRENCH]] == [T0 + i * DT for i in range(n)]
    rop_times = [r.log_time_ns for r in by_topic[ROP]]
    assert rop_times == sorted(rop_times) and T0 <= rop_times[0] and rop_times[-1] < T0 + n * DT
    assert [deserialize(r.data, r.type_name).data for r in by_topic[ROP]] == [
        float(i) for i in range(0, n, 5)]

    with AnyReader([bag]) as reader:
        got = [(c.topic, t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages()]
    assert [(topic, t) for topic, t, _ in got] == [(r.topic, r.log_time_ns) for r in records]
    assert [m.wrench.force.z for topic, _, m in got if topic == WRENCH] == [
        -5000.0 - i for i in range(n)]
    assert [m.velocity[1] for topic, _, m in got if topic == JOINTS] == [
        0.1 * i for i in range(0, n, 5)]
    with open(bag / 'live_0.mcap', 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        decoded = [(d.channel.topic, d.decoded_message) for d in reader.iter_decoded_messages()]
        stats = reader.get_summary().statistics
    assert [m.wrench.torque.z for topic, m in decoded if topic == WRENCH] == [
        0.5 * i for i in range(n)]
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['message_count'] == stats.message_count == len(records)
    assert sorted(t['message_count'] for t in meta['topics_with_message_count']) == sorted(
        stats.channel_message_counts.values())


def test_sigkill_then_recover(tmp_path, child_process, talker):
    rate = 100  # [Hz]
    rec = _recorder(child_process, tmp_path, 'killed', '-p', 'topics:=[bit/wrench]',
                    '-p', 'record_clock:=false')
    talker.wait_matched([talker.wrench])
    n = int(2.5 * rate)
    for i in range(n):
        talker.wrench.publish(_wrench(i))
        talker.joints.publish(_joints(i))
        time.sleep(1.0 / rate)
    rec.proc.send_signal(signal.SIGKILL)
    assert rec.proc.wait(timeout=10) == -signal.SIGKILL
    assert talker.joints.get_subscription_count() == 0  # not in the topics list

    bag = tmp_path / 'killed'
    assert not (bag / 'metadata.yaml').exists()
    assert recover(bag) == bag
    with BagReader(bag) as reader:
        values = [deserialize(r.data, r.type_name).wrench.force.z for r in reader]
    # Chunks are flushed at least once a second (checked every 0.2 s): at most ~1.2 s of
    # messages were in memory when the process died; 1.5 s allows for delivery latency.
    assert n - 1.5 * rate <= len(values) <= n
    assert values == [-5000.0 - i for i in range(len(values))]
    with AnyReader([bag]) as reader:
        assert sum(1 for _ in reader.messages()) == len(values)
    with open(bag / 'killed_0.mcap', 'rb') as f:
        assert len(list(make_reader(f, decoder_factories=[DecoderFactory()])
                        .iter_decoded_messages())) == len(values)
    assert bag_info(bag).topics[0].name == WRENCH


def test_existing_bag_is_refused(tmp_path, child_process):
    (tmp_path / 'taken').mkdir()
    (tmp_path / 'taken' / 'metadata.yaml').write_text('mine\n')
    rec = _recorder(child_process, tmp_path, 'unused', '-p', f'output:={tmp_path / "taken"}')
    assert rec.proc.wait(timeout=30) == 1
    out = rec.proc.stdout.read()
    assert f'recorder: error: {tmp_path / "taken"}: already exists' in out
    assert 'Traceback' not in out
    assert (tmp_path / 'taken' / 'metadata.yaml').read_text() == 'mine\n'


# -- a full disk ---------------------------------------------------------------------------------

def test_disk_full_while_recording(tmp_path, child_process, talker):
    """The disk fills mid-recording: one error line, the bag finished with what is on disk."""
    with tmpfs(tmp_path / 'disk', '2m') as disk:
        bag = disk / 'full'
        rec = _recorder(child_process, disk, 'full', '-p', 'topics:=[joint_states]')
        talker.wait_matched([talker.joints])
        rng = random.Random(3)
        sent = []
        deadline = time.monotonic() + 60
        i = 0
        while rec.proc.poll() is None and time.monotonic() < deadline:
            msg = _joints(i)
            msg.position = [rng.random() for _ in range(1000)]   # 8 kB that do not compress
            talker.joints.publish(msg)
            sent.append(list(msg.position))
            i += 1
            time.sleep(0.005)
        code, out = rec.stop()
        assert code == 1, out
        assert 'Traceback' not in out
        errors = [line for line in out.splitlines() if 'error' in line.lower()]
        assert len(errors) == 1, out
        head = (f'recorder: error: {bag}: cannot be written (No space left on device); '
                'finished with the first ')
        assert errors[0].startswith(head), errors[0]
        kept = int(errors[0][len(head):].split()[0])
        assert sorted(p.name for p in bag.iterdir()) == ['full_0.mcap', 'metadata.yaml']
        with BagReader(bag) as reader:
            records = list(reader)
            assert reader.message_count == len(records) == kept
        assert kept >= 100   # 2 MiB of 8 kB messages, less the last chunk or so
        # every message is one that was sent, in order (compared decoded: Fast DDS leaves CDR
        # padding uninitialised on the wire)
        order = [round(deserialize(r.data, r.type_name).velocity[1] / 0.1) for r in records]
        assert order == sorted(set(order)) and len(order) == kept
        assert all(list(deserialize(r.data, r.type_name).position) == sent[i]
                   for r, i in zip(records, order))
        meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
        assert meta['message_count'] == kept
        with AnyReader([bag]) as reader:
            assert sum(1 for _ in reader.messages()) == kept
        with open(bag / 'full_0.mcap', 'rb') as f:
            assert sum(1 for _ in make_reader(f).iter_messages()) == kept


# -- configuration and start-up ------------------------------------------------------------------

@pytest.mark.parametrize('param, shown', [
    ('discovery_period:=0.0', 'discovery_period=0.0 is invalid; allowed: a number of seconds in '
                              '[0.01, 60.0]'),
    ('discovery_period:=-1.0', 'discovery_period=-1.0 is invalid'),
    ('discovery_period:=1e9', 'discovery_period=1000000000.0 is invalid'),
    ('discovery_period:=.nan', 'discovery_period=nan is invalid'),
    ('discovery_period:=fast', "discovery_period='fast' is invalid"),
    ('compression:=bz2', "compression='bz2' is invalid; allowed: one of zstd, lz4, none"),
    ('bag_name:=a/b', "bag_name='a/b' is invalid"),
    ('overwrite:=maybe', 'overwrite'),
])
def test_bad_parameters_are_refused_before_the_bag(tmp_path, child_process, ros_domain, param,
                                                   shown):
    # (not _recorder(): a second -p of one name does not replace a value of another type)
    rec = child_process([sys.executable, '-m', 'drill_twin.nodes.recorder', '--ros-args',
                         '-p', f'bag_dir:={tmp_path}', '-p', 'bag_name:=never', '-p', param])
    rec.proc.wait(timeout=30)
    code, out = rec.stop()
    assert code == 2, out
    assert out.count('\n') == 1 and 'Traceback' not in out, out
    assert out.startswith('recorder: error: ') and shown in out, out
    assert list(tmp_path.iterdir()) == []   # no bag, no directory: nothing blocks a retry


def test_an_integer_discovery_period_is_accepted(tmp_path, child_process, ros_domain):
    rec = _recorder(child_process, tmp_path, 'ok', '-p', 'discovery_period:=1')
    deadline = time.monotonic() + 30
    while not (tmp_path / 'ok').exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    code, out = rec.stop(signal.SIGINT)
    assert code == 0, out
    assert bag_info(tmp_path / 'ok').message_count == 0


def _handles_sigterm(pid):
    """Whether the process has a handler for SIGTERM (the recorder's main() installs it first)."""
    try:
        with open(f'/proc/{pid}/status') as f:
            for line in f:
                if line.startswith('SigCgt:'):
                    return bool(int(line.split()[1], 16) >> (signal.SIGTERM - 1) & 1)
    except OSError:
        pass
    return False


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_signal_while_importing_rclpy(tmp_path, child_process, ros_domain, sig):
    """A signal while the recorder imports rclpy: exit code 0, no traceback, no bag."""
    env = dict(os.environ, PYTHONPROFILEIMPORTTIME='1')   # a stderr line per finished import
    rec = child_process([sys.executable, '-m', 'drill_twin.nodes.recorder', '--ros-args',
                         '-p', f'output:={tmp_path / "early"}'], env=env)
    seen = []
    for line in rec.proc.stdout:
        seen.append(line)
        if line.rstrip().endswith('rclpy.exceptions'):   # rclpy's __init__ is still running
            break
    else:
        pytest.fail('rclpy was never imported:\n' + ''.join(seen))
    code, out = rec.stop(sig)
    out = ''.join(seen) + out
    assert code == 0, out[-3000:]
    assert 'Traceback' not in out and 'KeyboardInterrupt' not in out, out[-3000:]
    assert 'recorder: stopped during start-up; nothing was started' in out
    assert not (tmp_path / 'early').exists()


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
@pytest.mark.parametrize('delay', [0.05, 0.3, 1.5])
def test_signal_during_start_up(tmp_path, child_process, ros_domain, sig, delay):
    """From the moment main() runs -- imports, rclpy.init, the node, the bag -- a signal stops
    the recorder with exit code 0 and no traceback, and never leaves an unfinished bag."""
    if not os.path.exists('/proc/self/status'):
        pytest.skip('needs /proc to see when the recorder has taken over the signals')
    rec = _recorder(child_process, tmp_path, 'early')
    deadline = time.monotonic() + 30
    while not _handles_sigterm(rec.proc.pid) and time.monotonic() < deadline:
        assert rec.proc.poll() is None, rec.proc.stdout.read()
        time.sleep(0.002)
    time.sleep(delay)
    code, out = rec.stop(sig)
    assert code == 0, out
    assert 'Traceback' not in out and 'error' not in out.lower(), out
    bag = tmp_path / 'early'
    if bag.exists():   # recording had started: the bag is finished
        assert sorted(p.name for p in bag.iterdir()) == ['early_0.mcap', 'metadata.yaml']
        assert bag_info(bag).message_count == 0
    else:
        assert 'stopped during start-up; nothing was started' in out
