"""Batch runs written in-process: the live topics and messages, every sample, readable anywhere."""
import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from drill_twin.bag import BagReader, deserialize
from drill_twin.bag.batch import write_trajectory_bag
from drill_twin.errors import BagError


@pytest.fixture(scope='module')
def trajectory():
    from drill_twin.batch import run_batch
    from drill_twin.model.params import load_params
    return run_batch(load_params(None, {'model': 'M1'}), 0.5, 'paper', 1e-2).trajectory


def test_batch_bag_matches_the_live_interface(tmp_path, trajectory):
    from drill_twin.nodes._ros_io import TOPICS
    bag = write_trajectory_bag(trajectory, tmp_path / 'batch')
    n = len(trajectory.t)
    with BagReader(bag) as reader:
        topics = {name: (t.type_name, t.message_count) for name, t in reader.topics.items()}
        records = list(reader)
    assert topics == {f'/drill/{name}': (typ, n) for name, (typ, _) in TOPICS.items()
                      if name != '/clock'}
    t_ns = [int(round(t * 1e9)) for t in trajectory.t]
    wrench = [r for r in records if r.topic == '/drill/bit/wrench']
    assert [r.log_time_ns for r in wrench] == t_ns
    msgs = [deserialize(r.data, r.type_name) for r in wrench]
    assert [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in msgs] == t_ns
    np.testing.assert_array_equal([m.wrench.torque.z for m in msgs], trajectory['T'])  # lossless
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
        assert '/bit/wrench' in reader.topics
