"""Bad input: every reader entry point gives one BagError line naming the file and the problem."""
import pytest
from mcap.reader import make_reader
from std_msgs.msg import Float64

from drill_twin.bag import BagReader, MessageWriter, bag_info, recover
from drill_twin.errors import BagError


def _small_bag(path, n=50):
    with MessageWriter(path, chunk_size=512) as bag:
        for i in range(n):
            bag.write_message('/drill/rop', Float64(data=float(i)), i * 10_000_000)
    return path


def _chunk_index(path, i):
    with open(path, 'rb') as f:
        return make_reader(f).get_summary().chunk_indexes[i]


def _error(path, call):
    with pytest.raises(BagError) as info:
        call(path)
    message = str(info.value)
    assert '\n' not in message and 'Traceback' not in message
    assert isinstance(info.value, OSError)
    return message


READERS = [pytest.param(lambda p: BagReader(p).close(), id='BagReader'),
           pytest.param(bag_info, id='bag_info'),
           pytest.param(lambda p: list(BagReader(p)), id='iterate')]


@pytest.mark.parametrize('read', READERS)
def test_missing_path(tmp_path, read):
    message = _error(tmp_path / 'nope', read)
    assert message == f'{tmp_path / "nope"}: does not exist'


@pytest.mark.parametrize('read', READERS)
def test_empty_and_garbage_files(tmp_path, read):
    (tmp_path / 'empty.mcap').write_bytes(b'')
    assert _error(tmp_path / 'empty.mcap', read).endswith('empty.mcap: is empty')
    (tmp_path / 'junk.mcap').write_bytes(b'this is not a bag at all\n' * 40)
    assert 'junk.mcap: is not an MCAP file' in _error(tmp_path / 'junk.mcap', read)


@pytest.mark.parametrize('read', READERS)
@pytest.mark.parametrize('keep', [0.5, 0.97])
def test_truncated_file(tmp_path, read, keep):
    bag = _small_bag(tmp_path / 'run1')
    data = (bag / 'run1_0.mcap').read_bytes()
    (bag / 'run1_0.mcap').write_bytes(data[:int(len(data) * keep)])
    message = _error(bag, read)
    assert 'run1_0.mcap: is truncated or unfinished' in message and 'recover' in message


def test_corrupt_chunk_names_the_file_and_the_span(tmp_path):
    bag = _small_bag(tmp_path / 'run1')
    path = bag / 'run1_0.mcap'
    index = _chunk_index(path, 3)
    data = bytearray(path.read_bytes())
    # Overwrite 64 bytes inside a compressed chunk; the footer and summary stay intact.
    middle = index.chunk_start_offset + index.chunk_length // 2
    data[middle:middle + 64] = b'\xff' * 64
    path.write_bytes(bytes(data))
    with BagReader(bag) as reader:   # opening reads only the summary: fine
        assert reader.message_count == 50
    message = _error(bag, lambda p: list(BagReader(p)))
    span = f'{index.message_start_time / 1e9:.3f}..{index.message_end_time / 1e9:.3f} s'
    assert message.startswith(f'{path}: the chunk at byte {index.chunk_start_offset} ({span}) '
                              'is corrupt: ')
    assert message.endswith('run `drill-twin bag recover` on it')
    assert 'Zstd' not in message


def test_flipped_bytes_in_an_uncompressed_chunk_fail_its_crc(tmp_path):
    with MessageWriter(tmp_path / 'raw', chunk_size=512, compression='none') as bag:
        for i in range(50):
            bag.write_message('/drill/rop', Float64(data=float(i)), i * 10_000_000)
    path = tmp_path / 'raw' / 'raw_0.mcap'
    index = _chunk_index(path, 2)
    data = bytearray(path.read_bytes())
    data[index.chunk_start_offset + index.chunk_length - 3] ^= 0x01   # in the last message's data
    path.write_bytes(bytes(data))
    assert _error(path, lambda p: list(BagReader(p))).endswith(
        'is corrupt: CRC mismatch; run `drill-twin bag recover` on it')


def test_corrupt_summary_is_caught_by_its_crc(tmp_path):
    bag = _small_bag(tmp_path / 'run1')
    path = bag / 'run1_0.mcap'
    data = bytearray(path.read_bytes())
    data[-200] ^= 0x01   # inside the summary section (chunk indexes)
    path.write_bytes(bytes(data))
    message = _error(bag, bag_info)
    assert 'has a corrupt MCAP header or summary (summary CRC mismatch)' in message


def test_directory_problems(tmp_path):
    bag = _small_bag(tmp_path / 'run1')
    meta = bag / 'metadata.yaml'
    text = meta.read_text()

    meta.write_text('rosbag2_bagfile_information: [unclosed\n  : :')
    assert _error(bag, bag_info) == f'{meta}: is not valid YAML (line 2)'
    meta.write_text('just a string')
    assert 'no rosbag2_bagfile_information' in _error(bag, bag_info)
    meta.write_text(text.replace('storage_identifier: mcap', 'storage_identifier: sqlite3'))
    assert "storage_identifier is 'sqlite3'" in _error(bag, bag_info)
    meta.write_text(text.replace('- run1_0.mcap', '- other_0.mcap', 1))
    assert _error(bag, bag_info) == f'{bag / "other_0.mcap"}: is listed in {meta} but missing'

    meta.unlink()
    message = _error(bag, bag_info)
    assert message.startswith(f'{bag}: has no metadata.yaml') and 'recover' in message
    (bag / 'run1_0.mcap').unlink()
    assert _error(bag, bag_info) == f'{bag}: is not a bag: no metadata.yaml and no .mcap file'


def test_recover_refuses_garbage(tmp_path):
    (tmp_path / 'junk.mcap').write_bytes(b'\x00' * 100)
    assert 'is not an MCAP file' in _error(tmp_path / 'junk.mcap', recover)
    assert 'does not exist' in _error(tmp_path / 'none', recover)
    (tmp_path / 'emptydir').mkdir()
    assert 'nothing to recover' in _error(tmp_path / 'emptydir', recover)


def test_info_of_a_twin_bag_says_its_stamps_are_simulated_time():
    """A twin run starts at simulated time 0: bag info says why its dates are in 1970."""
    from pathlib import Path

    from drill_twin.bag import bag_info
    text = bag_info(Path(__file__).resolve().parents[1] / 'bags' / 'paper_M1').format()
    assert 'Start:             Jan 01 1970 00:00:00.010 UTC (0.010000000)' in text
    assert '(stamps in 1970: simulated time, 0 = the start of the run)' in text
    assert 'Topic: /drill/joint_states | Type: sensor_msgs/msg/JointState | Count: 10000' in text
