"""Batch runs written in-process: the live topics, QoS and messages, every sample, readable.

The simulator node and the batch writer build their messages with the same pure functions
(drill_twin.interface.messages); one test publishes through the node's publishers and compares
the bytes a subscriber receives with the bytes in a batch bag.
"""
from dataclasses import replace

import numpy as np
import pytest
import yaml
from conftest import spin_until
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader

from drill_twin.analysis.metrics import sliding_severity
from drill_twin.bag import BagReader, deserialize
from drill_twin.analysis.regimes import regime_flags
from drill_twin.bag.qos import qos_to_dict
from drill_twin.errors import BagError
from drill_twin.interface import messages as msgs, topics as T
from drill_twin.model.params import Params
from drill_twin.model.signals import COLUMNS, BitState
from drill_twin.nodes.publishers import StatePublisher
from drill_twin.pipeline.recording import run_profiled, write_trajectory_bag


@pytest.fixture(scope='module')
def trajectory():
    from drill_twin.pipeline.batch import run_batch
    from drill_twin.model.params import load_params
    return run_batch(load_params(None, {'model': 'M1'}), 0.5, 'paper', 1e-2).trajectory


def _state(traj, i):
    """Sample `i` of `traj` as the BitState the batch writer builds."""
    return BitState(*(float(traj[key][i]) for key in COLUMNS))


def test_batch_bag_matches_the_live_interface(tmp_path, trajectory):
    bag = write_trajectory_bag(trajectory, tmp_path / 'batch')
    n = len(trajectory.t)
    with BagReader(bag) as reader:
        topics = {name: (t.type_name, t.message_count) for name, t in reader.topics.items()}
        qos = {name: t.qos for name, t in reader.topics.items()}
        records = list(reader)
    # every topic the node publishes but /clock; a 0.5 s run fills no 20 s metrics window
    counts = {**{name: n for name in T.STATE_TOPICS}, T.PARAMS: 1,
              **{name: 0 for name in T.METRICS_TOPICS}}
    # without profiles, no string topics
    assert topics == {f'/drill/{name}': (topic.type_name, counts[name])
                      for name, topic in T.TOPICS.items()
                      if name not in (T.CLOCK, T.DIAGNOSTICS, *T.PROFILE_TOPICS)}
    for name, (_, offered) in msgs.PUBLICATIONS.items():   # the QoS the live publishers offer
        if name != '/clock' and name not in T.PROFILE_TOPICS:
            assert qos[f'/drill/{name}'] == [qos_to_dict(offered)], name
    assert qos['/drill/params'][0]['durability'] == 'transient_local'
    t_ns = [int(round(t * 1e9)) for t in trajectory.t]
    assert records[0].topic == '/drill/params' and records[0].log_time_ns == t_ns[0]
    params = yaml.safe_load(deserialize(records[0].data, records[0].type_name).data)
    assert Params.from_dict(params) == trajectory.params
    wrench = [r for r in records if r.topic == '/drill/bit/wrench']
    assert [r.log_time_ns for r in wrench] == t_ns
    wrenches = [deserialize(r.data, r.type_name) for r in wrench]
    assert [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in wrenches] == t_ns
    np.testing.assert_array_equal([m.wrench.torque.z for m in wrenches], trajectory['T'])
    omega = [deserialize(r.data, r.type_name).data for r in records
             if r.topic == '/drill/bit/angular_speed']
    np.testing.assert_array_equal(omega, trajectory['omega'])
    with AnyReader([bag]) as reader:
        assert sum(1 for c, _, raw in reader.messages()
                   if reader.deserialize(raw, c.msgtype) is not None) == len(records)
    with pytest.raises(BagError, match='already exists'):
        write_trajectory_bag(trajectory, bag)
    assert write_trajectory_bag(trajectory, bag, overwrite=True, namespace='') == bag
    with BagReader(bag) as reader:
        assert '/bit/wrench' in reader.topics and '/params' in reader.topics


def test_batch_bag_carries_the_windowed_metrics(tmp_path, trajectory):
    """A 0.2 s window every 0.1 s: due at 0.3, 0.4, 0.5 s (the window fills at 0.21 s), with the
    values of the analysis functions on the same samples."""
    traj = replace(trajectory, params=trajectory.params.replace(severity_window=0.2))
    bag = write_trajectory_bag(traj, tmp_path / 'metrics', metrics_period=0.1)
    with BagReader(bag) as reader:
        got = {topic: [(r.log_time_ns, deserialize(r.data, r.type_name).data)
                       for r in reader.records([f'/drill/{topic}'])]
               for topic in T.METRICS_TOPICS}
    due = [int(round(t * 1e9)) for t in (0.3, 0.4, 0.5)]
    idx = [int(np.argmin(np.abs(traj.t - ns * 1e-9))) for ns in due]
    ssi = sliding_severity(traj.t, traj['omega'], 0.2)
    # the severity is undefined (not sent) while the window's mean speed is 0: the bit held still
    # from t = 0.15 s on, so only the window at 0.3 s, which holds the slip, has one; the other
    # metrics come at every due time (stick fraction 1 in the held windows)
    defined = [ns for ns, value in zip(due, ssi[idx]) if np.isfinite(value)]
    assert defined == due[:1]
    for topic, rows in got.items():
        assert [ns for ns, _ in rows] == (defined if topic == 'bit/severity' else due), topic
    np.testing.assert_allclose([v for _, v in got['bit/severity']], ssi[idx][:1], rtol=1e-10)
    p = traj.params
    flags = dict(zip(('stick', 'backward', 'bounce'), regime_flags(
        traj['omega'], traj['W'], traj['W0'], omega_stick=p.omega_stick, bounce_W=p.bounce_W)))
    for i, k in enumerate(idx):   # the 21 samples [t - 0.2, t]
        window = slice(k - 20, k + 1)
        assert got['bit/stick_fraction'][i][1] == pytest.approx(flags['stick'][window].mean())
        assert got['bit/bounce_fraction'][i][1] == pytest.approx(flags['bounce'][window].mean())
        assert got['bit/angular_speed_mean'][i][1] == pytest.approx(
            traj['omega'][window].mean(), rel=1e-12)
        assert got['bit/rop_mean'][i][1] == pytest.approx(traj['v'][window].mean(), rel=1e-12)


def test_live_publishers_send_the_bytes_of_the_batch_bag(tmp_path, trajectory, ros_context):
    """One code path: what StatePublisher puts on the wire is what write_trajectory_bag writes.

    Compared as messages, field by field: the wire bytes of Fast DDS carry uninitialised CDR
    padding (e.g. after a header's frame_id), so equal messages need not be equal bytes.
    """
    bag = write_trajectory_bag(trajectory, tmp_path / 'batch')
    with BagReader(bag) as reader:
        first = {}
        for r in reader:
            first.setdefault(r.topic, r.data)
    node = Node('sim', namespace='/drill', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    got = {}
    try:
        publisher = StatePublisher(node)
        topics = [t for t in msgs.PUBLICATIONS if t in T.STATE_TOPICS or t == T.PARAMS]
        for topic in topics:
            cls, qos = msgs.PUBLICATIONS[topic]
            node.create_subscription(cls, topic, lambda data, info, topic=topic:
                                     got.setdefault(topic, data), qos, raw=True)
        assert spin_until(executor, lambda: all(
            node.count_publishers(t) and node.count_subscribers(t) for t in topics), 10.0)
        publisher.publish_params(trajectory.params)
        publisher.publish(_state(trajectory, 0), trajectory.params)
        publisher.publish_measurement(_state(trajectory, 0))   # its own schedule, ideal sensors
        assert spin_until(executor, lambda: len(got) == len(topics), 10.0), sorted(got)
    finally:
        executor.shutdown()
        node.destroy_node()
    for topic in topics:
        cls = msgs.PUBLICATIONS[topic][0]
        live, batch = deserialize_message(got[topic], cls), deserialize_message(
            first[f'/drill/{topic}'], cls)
        assert live == batch, topic
        assert len(got[topic]) == len(first[f'/drill/{topic}']), topic


def test_batch_bag_with_the_string(tmp_path):
    """`run_profiled` samples the string without changing the run; the bag carries it."""
    from drill_twin.model.params import load_params
    from drill_twin.model.simulator import Simulator
    p = load_params()
    plain = Simulator(p).run(0.5, 1e-2)
    traj, profiles = run_profiled(Simulator(p), 0.5, 1e-2, 20.0)
    np.testing.assert_array_equal(traj.data, plain.data)   # the same samples as one run
    assert len(profiles) == 11 and profiles[0][0] == 0.0
    dt = profiles[1][1][1] / p.derived.wave_speed   # the wave step dx / c
    for k, (t, x, omega, tau, stuck) in enumerate(profiles):   # at the grid time of each 0.05 s
        assert 0.0 <= t - 0.05 * k < dt + 1e-9 and x.size == 385 and not stuck.any()
    bag = write_trajectory_bag(traj, tmp_path / 'string', profiles=profiles)
    with BagReader(bag) as reader:
        counts = {name: t.message_count for name, t in reader.topics.items()}
        records = list(reader)
    assert counts['/drill/profile'] == counts['/drill/markers'] == 11
    assert counts['/drill/profile/stuck'] == 11
    assert [r.log_time_ns for r in records] == sorted(r.log_time_ns for r in records)
    got = [msgs.profile_values(deserialize(r.data, r.type_name)) for r in records
           if r.topic == '/drill/profile']
    for (t, x, omega, tau, _), (t2, x2, omega2, torque) in zip(profiles, got):
        assert t2 == pytest.approx(t, abs=1e-9)
        np.testing.assert_array_equal(x2, x)
        np.testing.assert_array_equal(omega2, omega)
        np.testing.assert_array_equal(torque, -tau)
    markers = [deserialize(r.data, r.type_name) for r in records if r.topic == '/drill/markers']
    assert all(len(m.markers[0].points) == 2 * 384 for m in markers)
    with AnyReader([bag]) as reader:   # rosbags reads the new types from the bag's schemas
        assert sum(1 for c, _, raw in reader.messages()
                   if reader.deserialize(raw, c.msgtype) is not None) == len(records)
