"""Recovery of killed, truncated and corrupt bags: complete, readable by rosbags and mcap-ros2.

Corrupt chunks are skipped and counted; foreign input is refused before anything is written; an
in-place repair never overwrites an earlier kept original.
"""
import os
import signal
import struct
import subprocess
import sys

import pytest
from geometry_msgs.msg import WrenchStamped
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.records import Message as McapMessage
from mcap.stream_reader import breakup_chunk
from mcap.writer import Writer as McapWriter
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from drill_twin.bag import BagReader, MessageWriter, bag_info, deserialize, recover
from drill_twin.bag.recover import recover_bag
from drill_twin.errors import BagError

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


# -- corrupt chunks ------------------------------------------------------------------------------

# A writer with small chunks that flushes everything, then SIGKILLs itself: an unfinished MCAP
# (no summary, no footer, no metadata.yaml) whose chunks are all complete.
_KILLED_CHUNKED = '''
import os, signal, sys
from drill_twin.bag import MessageWriter
from geometry_msgs.msg import WrenchStamped
from std_msgs.msg import Float64
bag = MessageWriter(sys.argv[1], chunk_size=4096)
for i in range(3000):
    msg = WrenchStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(i * 10_000_000, 1_000_000_000)
    msg.wrench.force.z = float(i)
    bag.write_message('/drill/bit/wrench', msg, i * 10_000_000)
    if i % 10 == 0:
        bag.write_message('/drill/rop', Float64(data=float(i)), i * 10_000_000)
bag.bag.flush()
os.kill(os.getpid(), signal.SIGKILL)
'''


def _killed_chunked(tmp_path):
    bag = tmp_path / 'killed'
    proc = subprocess.run([sys.executable, '-c', _KILLED_CHUNKED, str(bag)], timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert sorted(os.listdir(bag)) == ['killed_0.mcap']
    return bag


def _twin_bag(path, n=6000):
    """A bag as the batch writer makes one: 100 Hz wrench, joint states and a scalar."""
    with MessageWriter(path) as bag:
        for i in range(n):
            t = 10**11 + i * 10**7
            wrench = WrenchStamped()
            wrench.header.stamp.sec, wrench.header.stamp.nanosec = divmod(t, 10**9)
            wrench.wrench.force.z = float(i)
            bag.write_message('/drill/bit/wrench', wrench, t)
            joints = JointState(name=['top_drive', 'bit'], velocity=[10.0, 0.001 * i])
            joints.header.stamp = wrench.header.stamp
            bag.write_message('/drill/joint_states', joints, t)
            bag.write_message('/drill/bit/rop', Float64(data=float(i)), t)
    return path


def _chunks(path):
    """(offset, length) of every complete top-level chunk record, read independently."""
    data = path.read_bytes()
    pos, out = 8, []
    while pos + 9 <= len(data):
        opcode, length = struct.unpack_from('<BQ', data, pos)
        if opcode == 0x0F or pos + 9 + length > len(data):   # DataEnd, or the unfinished end
            break
        if opcode == 0x06:
            out.append((pos, 9 + length))
        pos += 9 + length
    return out


def _chunk_messages(path, offset):
    """The messages of the chunk at ``offset``, decoded by the mcap package."""
    with open(path, 'rb') as f:
        f.seek(offset + 9)
        chunk = Chunk.read(ReadDataStream(f))
    return [r for r in breakup_chunk(chunk) if isinstance(r, McapMessage)]


def _wrench_values(bag):
    with BagReader(bag) as reader:
        return [deserialize(r.data, r.type_name).wrench.force.z
                for r in reader.records(['/drill/bit/wrench'])]


def _kept_wrenches(lost):
    """The wrench values a recovery keeps when the messages ``lost`` are lost."""
    lost_times = {m.log_time for m in lost if len(m.data) > 12}   # Float64 CDR is 12 bytes
    return [float(i) for i in range(3000) if i * 10_000_000 not in lost_times]


def _flip(path, at, n=64):
    data = bytearray(path.read_bytes())
    for i in range(at, at + n):
        data[i] ^= 0xFF
    path.write_bytes(bytes(data))


def _all_messages(path):
    with open(path, 'rb') as f:
        return sorted((c.topic, m.log_time, m.data)
                      for _, c, m in make_reader(f).iter_messages(log_time_order=False))


def _readers_agree(bag, n):
    with BagReader(bag) as reader:
        assert reader.message_count == n == sum(1 for _ in reader)
    with AnyReader([bag]) as reader:
        assert sum(1 for _ in reader.messages()) == n
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
    with open(next(bag.glob('*_0.mcap')), 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert sum(1 for _ in reader.iter_decoded_messages()) == n


def test_corrupt_chunk_of_a_finished_bag_is_skipped_and_reported(tmp_path):
    """metadata.yaml and footer present, 64 bytes flipped inside a zstd chunk: the CLI."""
    bag = _twin_bag(tmp_path / 'run')
    mcap = bag / 'run_0.mcap'
    before = _all_messages(mcap)
    chunks = _chunks(mcap)
    offset, length = chunks[len(chunks) // 2]
    lost = _chunk_messages(mcap, offset)
    _flip(mcap, offset + length // 2)
    corrupted = mcap.read_bytes()

    done = subprocess.run([sys.executable, '-m', 'drill_twin.cli', 'bag', 'recover', str(bag)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 1, done.stderr   # recovered, but messages were lost
    start = min(m.log_time for m in lost) / 1e9
    end = max(m.log_time for m in lost) / 1e9
    lines = done.stdout.splitlines()
    assert len(lines) == 2 and not done.stderr, (done.stdout, done.stderr)
    # the reason: a CRC mismatch, or zstd data that does not decompress, as the bytes fall
    assert lines[0].startswith(f'{mcap}: byte {offset}: {len(lost)} messages lost '
                               f'({start:.3f}..{end:.3f} s): corrupt chunk: ')
    assert lines[1] == (f'{bag}: rebuilt with {len(before) - len(lost)} of {len(before)} '
                        f'messages, {len(lost)} lost (original kept as run_0.mcap.damaged)')
    assert (bag / 'run_0.mcap.damaged').read_bytes() == corrupted
    # Everything but the lost chunk, every chunk after it included, in three readers.
    lost_keys = sorted((m.log_time, m.data) for m in lost)
    after = _all_messages(mcap)
    assert sorted((t, d) for _, t, d in before if (t, d) not in set(lost_keys)) == sorted(
        (t, d) for _, t, d in after)
    assert len(after) == len(before) - len(lost) and len(chunks) > 4
    _readers_agree(bag, len(after))
    meta = (bag / 'metadata.yaml').read_text()
    assert f'message_count: {len(after)}' in meta
    # Now complete: a second recover leaves it alone.
    assert recover_bag(bag).action == 'untouched'


def test_corrupt_chunk_of_a_killed_recording_is_skipped(tmp_path):
    """No footer, no metadata.yaml: the scan goes on past the bad chunk; the count and span come
    from the message index records that follow it."""
    bag = _killed_chunked(tmp_path)
    mcap = bag / 'killed_0.mcap'
    total = 3000 + 300   # every message reached the file (flushed before the kill)
    chunks = _chunks(mcap)
    offset, length = chunks[3]
    lost = _chunk_messages(mcap, offset)
    _flip(mcap, offset + length // 2)
    result = recover_bag(bag)
    assert result.action == 'rebuilt' and result.expected is None
    assert [(x.offset, x.messages, x.start_ns, x.end_ns) for x in result.lost] == [
        (offset, len(lost), min(m.log_time for m in lost), max(m.log_time for m in lost))]
    assert result.messages == total - len(lost) and result.lost_messages == len(lost)
    values = _wrench_values(bag)
    assert values == _kept_wrenches(lost)
    assert values[-1] == 2999.0   # every chunk after the bad one is kept
    _readers_agree(bag, result.messages)


def test_chunk_with_a_damaged_length_field(tmp_path):
    """The record framing is lost: the scan finds the next chunk record and goes on there."""
    bag = _killed_chunked(tmp_path)
    mcap = bag / 'killed_0.mcap'
    chunks = _chunks(mcap)
    offset, _ = chunks[5]
    lost = _chunk_messages(mcap, offset)
    _flip(mcap, offset + 1, 8)   # the record length
    result = recover_bag(bag)
    assert [(x.offset, x.messages) for x in result.lost] == [(offset, len(lost))]
    assert 'past the end of the data' in result.lost[0].reason
    assert _wrench_values(bag) == _kept_wrenches(lost)


def test_first_chunk_lost_without_footer_keeps_the_rest_typed(tmp_path):
    """Schema and channel records are also outside the chunks: losing the first chunk, which
    holds them too, does not make the later messages untypeable."""
    bag = _killed_chunked(tmp_path)
    mcap = bag / 'killed_0.mcap'
    offset, length = _chunks(mcap)[0]
    lost = _chunk_messages(mcap, offset)
    _flip(mcap, offset + length // 2)
    result = recover_bag(bag)
    assert result.untyped == 0 and [x.messages for x in result.lost] == [len(lost)]
    assert result.messages == 3000 + 300 - len(lost)
    assert sorted(t.name for t in bag_info(bag).topics) == ['/drill/bit/wrench', '/drill/rop']


def test_second_in_place_recover_keeps_the_first_original(tmp_path):
    bag = _killed_chunked(tmp_path)
    first = recover_bag(bag)
    assert first.damaged == bag / 'killed_0.mcap.damaged'
    original = first.damaged.read_bytes()
    offset, length = _chunks(bag / 'killed_0.mcap')[1]
    _flip(bag / 'killed_0.mcap', offset + length // 2)
    second = recover_bag(bag)
    assert second.damaged == bag / 'killed_0.mcap.damaged.2'
    assert (bag / 'killed_0.mcap.damaged').read_bytes() == original
    assert second.lines()[-1].endswith('(original kept as killed_0.mcap.damaged.2)')
    assert sorted(os.listdir(bag)) == ['killed_0.mcap', 'killed_0.mcap.damaged',
                                       'killed_0.mcap.damaged.2', 'metadata.yaml']


# -- foreign input: checked before anything is written --------------------------------------------

def _foreign_mcap(path, profile):
    with open(path, 'wb') as f:
        writer = McapWriter(f)
        writer.start(profile=profile, library='someone else')
        schema = writer.register_schema('pkg/msg/T', 'jsonschema', b'{}')
        channel = writer.register_channel('/t', 'json', schema)
        writer.add_message(channel, log_time=1, data=b'{}', publish_time=1)
        writer.finish()
    return path


@pytest.mark.parametrize('kind', ['text', 'profile', 'header_then_garbage'])
def test_recover_to_a_new_bag_refuses_foreign_files_and_leaves_nothing(tmp_path, kind):
    source = tmp_path / 'in' / 'thing.mcap'
    source.parent.mkdir()
    if kind == 'text':
        source.write_text('not a bag\n' * 100)
    elif kind == 'profile':
        _foreign_mcap(source, 'x-custom')
    else:
        _foreign_mcap(source, 'ros2')
        data = source.read_bytes()
        source.write_bytes(data[:data.index(b'someone else') + 12] + bytes(range(256)) * 20)
    before = source.read_bytes()
    out = tmp_path / 'new' / 'fixed'
    done = subprocess.run([sys.executable, '-m', 'drill_twin.cli', 'bag', 'recover',
                           str(source), '-o', str(out)], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 2 and done.stdout == ''
    assert len(done.stderr.splitlines()) == 1 and 'Traceback' not in done.stderr
    assert done.stderr.startswith(f'drill-twin bag: error: {source}: ')
    expected = {'text': 'is not an MCAP file', 'profile': "MCAP profile is 'x-custom'",
                'header_then_garbage': 'nothing to recover'}[kind]
    assert expected in done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ['in']   # no NEW, no parent, no temp
    assert source.read_bytes() == before
    with pytest.raises(BagError):
        recover(source)   # in place: refused the same way, nothing renamed
    assert sorted(os.listdir(source.parent)) == ['thing.mcap']


def test_cli_bag_help_and_info(tmp_path):
    bag = _killed_bag(tmp_path)
    cli = [sys.executable, '-m', 'drill_twin.cli', 'bag']
    done = subprocess.run(cli + ['recover', '--help'], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and '--out' in done.stdout
    done = subprocess.run(cli + ['info', str(bag)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and 'has no metadata.yaml' in done.stderr
    recover(bag)
    done = subprocess.run(cli + ['info', str(bag)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and 'Topic: /drill/bit/wrench' in done.stdout


def test_a_cut_chunks_span_starts_where_the_kept_messages_end(tmp_path):
    """A truncated last chunk that also holds a message logged late with an early time (a command
    stamped 0, as the controller's heartbeat was): its loss is the span after the kept messages,
    not from 0 (issue 17: "lost (0.000..6.760 s)" while the kept messages span 0..6.61 s)."""
    bag = tmp_path / 'cut'
    step = 10_000_000   # [ns] 100 Hz
    with MessageWriter(bag, chunk_size=4096) as writer:   # chunks of some 60 messages
        for i in range(1, 301):
            writer.write_message('/drill/bit/angular_speed', Float64(data=float(i)), i * step)
            if i % 50 == 0:   # the stale one, logged at 0 between the others
                writer.write_message('/drill/top_drive/command_value', Float64(data=-1.0), 0)
    mcap = bag / 'cut_0.mcap'
    with open(mcap, 'rb') as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes,
                        key=lambda c: c.chunk_start_offset)
    last = chunks[-1]
    assert last.message_start_time == 0   # the stale message sits in the last chunk
    data = mcap.read_bytes()
    mcap.write_bytes(data[:last.chunk_start_offset + last.chunk_length // 2])   # cut inside it
    (bag / 'metadata.yaml').unlink()
    result = recover_bag(bag)
    with BagReader(bag) as reader:
        kept_end = max(r.log_time_ns for r in reader)
    assert kept_end == chunks[-2].message_end_time
    (lost,) = result.lost
    assert (lost.start_ns, lost.end_ns) == (kept_end, last.message_end_time)
    assert f'({kept_end / 1e9:.3f}..3.000 s)' in lost.describe()
