"""Bag writer: round trips through our reader, rosbags and mcap-ros2, format details, misuse."""
import json

import pytest
import yaml
from geometry_msgs.msg import WrenchStamped
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty, Float64

from drill_twin.bag import BagReader, BagWriter, MessageWriter, bag_info, deserialize
from drill_twin.bag.cdr import cdr_size, serialize
from drill_twin.bag.constants import DEFAULT_QOS_YAML
from drill_twin.bag.qos import parse_qos_yaml, qos_to_yaml
from drill_twin.bag.schema import message_definition, type_hash
from drill_twin.errors import BagError

WRENCH, JOINTS, SCALAR = '/drill/bit/wrench', '/drill/joint_states', '/drill/rop'
N = 300


def _wrench(i):
    msg = WrenchStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(1_000_000_000 + i * 10_000_000,
                                                            1_000_000_000)
    msg.header.frame_id = 'bit'
    msg.wrench.force.z = -1000.0 - i
    msg.wrench.torque.z = 0.25 * i
    return msg


def _joints(i):
    # Empty float64 sequences: the case where serialize_message pads with garbage.
    return JointState(name=['top_drive', 'bit'], velocity=[1.0, 0.5 * i])


def _write_bag(path, compression='zstd'):
    """A bag of N wrenches (10 ms apart from 1 s), N // 10 joint states, N // 10 scalars."""
    with MessageWriter(path, compression=compression, chunk_size=4096) as bag:
        for i in range(N):
            t = 1_000_000_000 + i * 10_000_000
            bag.write_message(WRENCH, _wrench(i), t)
            if i % 10 == 0:
                bag.write_message(JOINTS, _joints(i), t)
                bag.write_message(SCALAR, Float64(data=float(i)), t)
    return path


@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'none'])
def test_round_trip_three_readers(tmp_path, compression):
    bag = _write_bag(tmp_path / 'run1', compression)
    assert sorted(p.name for p in bag.iterdir()) == ['metadata.yaml', 'run1_0.mcap']

    with BagReader(bag) as reader:
        records = list(reader)
    assert len(records) == N + 2 * (N // 10)
    assert [r.log_time_ns for r in records] == sorted(r.log_time_ns for r in records)
    wrenches = [deserialize(r.data, r.type_name) for r in records if r.topic == WRENCH]
    assert [w.wrench.force.z for w in wrenches] == [-1000.0 - i for i in range(N)]

    # rosbags, deserialising every message from the schemas embedded in the bag.
    with AnyReader([bag]) as reader:
        got = [(c.topic, t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages()]
    assert len(got) == len(records)
    assert [(topic, t) for topic, t, _ in got] == [(r.topic, r.log_time_ns) for r in records]
    torques = [m.wrench.torque.z for topic, _, m in got if topic == WRENCH]
    assert torques == [0.25 * i for i in range(N)]
    assert [list(m.velocity) for topic, _, m in got if topic == JOINTS] == [
        [1.0, 0.5 * i] for i in range(0, N, 10)]

    # mcap + mcap-ros2-support.
    with open(bag / 'run1_0.mcap', 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        decoded = list(reader.iter_decoded_messages())
        summary = reader.get_summary()
    assert [(d.channel.topic, d.message.log_time) for d in decoded] == [
        (r.topic, r.log_time_ns) for r in records]
    assert [d.decoded_message.data for d in decoded if d.channel.topic == SCALAR] == [
        float(i) for i in range(0, N, 10)]
    assert {c.compression for c in summary.chunk_indexes} == {
        {'none': ''}.get(compression, compression)}

    # metadata.yaml agrees with the MCAP statistics.
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    stats = summary.statistics
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    assert meta['message_count'] == stats.message_count == len(records)
    assert meta['starting_time']['nanoseconds_since_epoch'] == stats.message_start_time
    assert meta['duration']['nanoseconds'] == stats.message_end_time - stats.message_start_time
    per_topic = {t['topic_metadata']['name']: t['message_count']
                 for t in meta['topics_with_message_count']}
    assert per_topic == {summary.channels[cid].topic: n
                         for cid, n in stats.channel_message_counts.items()}
    assert meta['relative_file_paths'] == ['run1_0.mcap']
    assert meta['files'][0]['message_count'] == N + 60


def test_schema_hash_qos_and_header(tmp_path):
    bag = _write_bag(tmp_path / 'run1')
    store = get_typestore(Stores.ROS2_JAZZY)
    with open(bag / 'run1_0.mcap', 'rb') as f:
        reader = make_reader(f)
        header, summary = reader.get_header(), reader.get_summary()
    assert header.profile == 'ros2' and header.library.startswith('drill_twin/')
    channels = {c.topic: c for c in summary.channels.values()}
    wrench = channels[WRENCH]
    schema = summary.schemas[wrench.schema_id]
    assert (schema.name, schema.encoding, wrench.message_encoding) == (
        'geometry_msgs/msg/WrenchStamped', 'ros2msg', 'cdr')
    text = schema.data.decode()
    blocks = [line for line in text.splitlines() if line.startswith('MSG: ')]
    assert blocks == ['MSG: geometry_msgs/Wrench', 'MSG: geometry_msgs/Vector3',
                      'MSG: std_msgs/Header', 'MSG: builtin_interfaces/Time']
    for name in ('geometry_msgs/msg/WrenchStamped', 'sensor_msgs/msg/JointState',
                 'std_msgs/msg/Float64'):
        assert type_hash(name) == store.hash_rihs01(name)
    assert wrench.metadata['topic_type_hash'] == store.hash_rihs01(schema.name)
    assert wrench.metadata['offered_qos_profiles'] == DEFAULT_QOS_YAML
    qos = parse_qos_yaml(wrench.metadata['offered_qos_profiles'])
    assert qos[0]['reliability'] == 'reliable' and qos[0]['depth'] == 10
    # the rosbag2 metadata record parses like metadata.yaml
    with open(bag / 'run1_0.mcap', 'rb') as f:
        records = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert yaml.safe_load(records['rosbag2']['serialized_metadata'])['message_count'] == N + 60


def test_definition_of_nested_and_array_types():
    text = message_definition('sensor_msgs/msg/JointState')
    assert text.count('=' * 80) == 2  # std_msgs/Header, builtin_interfaces/Time
    assert 'float64[] velocity' in text
    with pytest.raises(BagError, match='share/no_such_pkg/msg/Thing.msg'):
        message_definition('no_such_pkg/msg/Thing')


def test_serialize_is_exact_cdr():
    for msg in (_joints(3), JointState(), Empty(), _wrench(5), Float64(data=2.0)):
        data = serialize(msg)
        assert len(data) == 4 + cdr_size(msg)
        assert serialize(msg) == data  # deterministic: no uninitialised tail
    assert len(serialize(JointState())) == 36 and len(serialize(Empty())) == 5


def test_info_text_and_json(tmp_path):
    bag = _write_bag(tmp_path / 'run1')
    info = bag_info(bag)
    end = 1_000_000_000 + (N - 1) * 10_000_000
    assert (info.message_count, info.start_ns, info.end_ns) == (N + 60, 1_000_000_000, end)
    assert info.duration_ns == (N - 1) * 10_000_000 and info.ros_distro == 'jazzy'
    assert [(t.name, t.message_count) for t in info.topics] == [(WRENCH, N), (JOINTS, 30),
                                                                (SCALAR, 30)]
    data = json.loads(json.dumps(info.as_dict()))
    assert data['topics'][0]['type_name'] == 'geometry_msgs/msg/WrenchStamped'
    text = info.format()
    assert 'Messages:          360' in text
    assert f'Topic: {WRENCH} | Type: geometry_msgs/msg/WrenchStamped | Count: {N} |' in text
    assert bag_info(bag / 'run1_0.mcap').message_count == N + 60


def test_existing_bag_refused_unless_overwrite(tmp_path):
    bag = _write_bag(tmp_path / 'run1')
    before = (bag / 'run1_0.mcap').read_bytes()
    with pytest.raises(BagError, match='already exists'):
        BagWriter(bag)
    assert (bag / 'run1_0.mcap').read_bytes() == before
    with BagWriter(bag, overwrite=True) as writer:
        writer.add_topic('/x', 'std_msgs/msg/Float64')
        writer.write('/x', serialize(Float64(data=1.0)), 5)
    assert bag_info(bag).message_count == 1
    other = tmp_path / 'notes'
    other.mkdir()
    (other / 'keep.txt').write_text('mine')
    with pytest.raises(BagError, match='holds no bag'):
        BagWriter(other, overwrite=True)
    assert (other / 'keep.txt').exists()


def test_misuse(tmp_path):
    writer = BagWriter(tmp_path / 'b')
    with pytest.raises(ValueError, match='not added'):
        writer.write('/nope', b'\x00\x01\x00\x00', 0)
    writer.add_topic('/x', 'std_msgs/msg/Float64', qos_to_yaml(None))
    with pytest.raises(ValueError, match='already has type'):
        writer.add_topic('/x', 'std_msgs/msg/String')
    assert writer.close() == writer.close() == tmp_path / 'b'  # idempotent
    with pytest.raises(RuntimeError, match='closed'):
        writer.write('/x', b'', 0)
    with pytest.raises(ValueError, match='compression'):
        BagWriter(tmp_path / 'c', compression='bz2')
    assert bag_info(tmp_path / 'b').message_count == 0


def test_flushed_at_least_every_period(tmp_path):
    """With flush_period 0.1 s, messages are in the file (closed chunks) before close()."""
    import time
    writer = BagWriter(tmp_path / 'b', flush_period=0.1)
    writer.add_topic('/x', 'std_msgs/msg/Float64')
    for i in range(20):
        writer.write('/x', serialize(Float64(data=float(i))), i)
        time.sleep(0.01)
    time.sleep(0.1)
    writer.flush_if_due()
    with open(writer.path, 'rb') as f:
        seen = 0
        try:
            for record in StreamReader(f).records:
                seen += type(record).__name__ == 'Message'
        except Exception:  # the unfinished end of the file
            pass
    assert seen == 20
    writer.close()


def test_serialized_messages_are_byte_reproducible():
    """Equal messages give equal bytes: the alignment padding Fast DDS leaves uninitialised is
    zeroed, so a batch bag written twice is the same file content message for message."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from drill_twin.bag.cdr import serialize
    msg = JointState(name=['top_drive', 'bit', 'bit_axial'], position=[1.0, 2.0, 3.0],
                     velocity=[4.0, 5.0, 6.0], effort=[7.0, 8.0, 9.0])
    msg.header.stamp.sec, msg.header.frame_id = 5, 'x'   # a string, then 8-byte aligned doubles
    blobs = {serialize(msg) for _ in range(200)}
    assert len(blobs) == 1
    (blob,) = blobs
    assert deserialize_message(blob, JointState) == msg
