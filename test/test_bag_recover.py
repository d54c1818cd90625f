"""Recovery of a bag whose writer was killed: complete, readable by rosbags and mcap-ros2."""
import os
import signal
import subprocess
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from drill_twin.bag import BagReader, bag_info, deserialize, recover

# A writer that flushes every 0.2 s, writes 200 messages over ~1 s, then SIGKILLs itself.
_KILLED_WRITER = '''
import os, signal, sys, time
from drill_twin.bag import MessageWriter
from geometry_msgs.msg import WrenchStamped
bag = MessageWriter(sys.argv[1], flush_period=0.2)
for i in range(200):
    msg = WrenchStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(i * 5_000_000, 1_000_000_000)
    msg.wrench.force.z = float(i)
    bag.write_message('/drill/bit/wrench', msg, i * 5_000_000)
    time.sleep(0.005)
os.kill(os.getpid(), signal.SIGKILL)
'''


def _killed_bag(tmp_path):
    bag = tmp_path / 'killed'
    proc = subprocess.run([sys.executable, '-c', _KILLED_WRITER, str(bag)], timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert sorted(os.listdir(bag)) == ['killed_0.mcap']
    return bag


def _values(path):
    with BagReader(path) as reader:
        return [deserialize(r.data, r.type_name).wrench.force.z for r in reader]


def test_recover_in_place(tmp_path):
    bag = _killed_bag(tmp_path)
    assert recover(bag) == bag
    assert sorted(os.listdir(bag)) == ['killed_0.mcap', 'killed_0.mcap.damaged', 'metadata.yaml']
    values = _values(bag)
    # Flushed every 0.2 s of wall time at ~200 messages/s: the open chunk held at most ~40 (plus
    # one sleep's worth of scheduling slack); everything before it is kept, in order, no gaps.
    assert 200 - 80 <= len(values) <= 200
    assert values == [float(i) for i in range(len(values))]
    info = bag_info(bag)
    assert info.message_count == len(values) and info.topics[0].name == '/drill/bit/wrench'

    with AnyReader([bag]) as reader:
        got = [reader.deserialize(raw, c.msgtype).wrench.force.z for c, _, raw in reader.messages()]
    assert got == values
    with open(bag / 'killed_0.mcap', 'rb') as f:
        decoded = list(make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    assert [d.decoded_message.wrench.force.z for d in decoded] == values

    # A second recover finds a complete bag and leaves it alone.
    before = (bag / 'killed_0.mcap').read_bytes()
    assert recover(bag) == bag
    assert (bag / 'killed_0.mcap').read_bytes() == before


def test_recover_to_new_bag(tmp_path):
    bag = _killed_bag(tmp_path)
    out = recover(bag / 'killed_0.mcap', tmp_path / 'fixed')
    assert out == tmp_path / 'fixed'
    assert sorted(os.listdir(out)) == ['fixed_0.mcap', 'metadata.yaml']
    assert sorted(os.listdir(bag)) == ['killed_0.mcap']  # the source is untouched
    assert _values(out) == [float(i) for i in range(bag_info(out).message_count)]
