"""A full file system (a small tmpfs, as root): the writer finishes the bag, recover keeps it safe.

Each test mounts its own tmpfs (skipped with the reason when that is not possible) and unmounts it
at the end. `tmpfs` is also used by test_recorder.py.
"""
import contextlib
import os
import random
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from drill_twin.bag import BagReader, MessageWriter, deserialize, recover
from drill_twin.bag.writer import BagWriteError
from drill_twin.errors import BagError


@contextlib.contextmanager
def tmpfs(path: Path, size: str, inodes: int = 0):
    """Mount a tmpfs of ``size`` (e.g. '1m') on ``path``; skip the test if that is impossible."""
    if os.geteuid() != 0:
        pytest.skip('needs root to mount a small tmpfs (a real full file system)')
    path.mkdir(parents=True, exist_ok=True)
    options = f'size={size}' + (f',nr_inodes={inodes}' if inodes else '')
    done = subprocess.run(['mount', '-t', 'tmpfs', '-o', options, 'tmpfs', str(path)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs here: {done.stderr.strip()}')
    try:
        yield path
    finally:
        subprocess.run(['umount', '-l', str(path)], check=False)


def fill(directory: Path) -> None:
    """Fill the file system of ``directory`` to the last byte."""
    with open(directory / 'filler', 'wb', buffering=0) as f:
        for block in (65536, 4096, 1):
            with contextlib.suppress(OSError):
                while f.write(b'\x00' * block):
                    pass


def _joints(i, rng):
    msg = JointState(name=['bit'], position=[rng.random() for _ in range(100)], velocity=[i])
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(10**11 + i * 10**7, 10**9)
    return msg


def test_disk_full_while_writing_finishes_the_bag(tmp_path):
    """The writer cuts the MCAP at its last complete chunk, indexes it, writes metadata.yaml."""
    with tmpfs(tmp_path / 'disk', '1m') as disk:
        bag = disk / 'run'
        rng = random.Random(7)
        writer = MessageWriter(bag)
        written = 0
        with pytest.raises(BagWriteError) as info:
            for i in range(100_000):
                writer.write_message('/drill/joint_states', _joints(i, rng), 10**11 + i * 10**7)
                written += 1
        message = str(info.value)
        assert '\n' not in message and isinstance(info.value, BagError)
        assert message.startswith(f'{bag}: cannot be written (No space left on device); '
                                  'finished with the first ')
        assert sorted(p.name for p in bag.iterdir()) == ['metadata.yaml', 'run_0.mcap']
        with BagReader(bag) as reader:
            values = [deserialize(r.data, r.type_name).velocity[0] for r in reader]
            count = reader.message_count
        kept = len(values)
        assert f'first {kept} of the {written + 1} messages' in message
        assert 0.5 * written < kept <= written and count == kept
        assert values == [float(i) for i in range(kept)]   # a gap-free prefix, in order
        meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
        assert meta['message_count'] == kept
        assert meta['topics_with_message_count'][0]['message_count'] == kept
        assert meta['duration']['nanoseconds'] == (kept - 1) * 10**7
        with AnyReader([bag]) as reader:
            assert sum(1 for _ in reader.messages()) == kept
        with open(bag / 'run_0.mcap', 'rb') as f:
            mcap = make_reader(f)
            assert sum(1 for _ in mcap.iter_messages()) == kept
            assert mcap.get_summary().statistics.message_count == kept
        # Later writes raise the same error; close() is a no-op.
        with pytest.raises(BagWriteError):
            writer.write_message('/drill/joint_states', _joints(0, rng), 0)
        writer.close()


def test_metadata_that_cannot_be_written_is_left_to_recover(tmp_path):
    """No inode left for metadata.yaml: a complete MCAP, a one-line error, recover writes it."""
    with tmpfs(tmp_path / 'disk', '4m', inodes=3) as disk:   # the root, the bag, its MCAP
        bag = disk / 'run'
        writer = MessageWriter(bag)
        for i in range(500):
            writer.write_message('/drill/rop', Float64(data=float(i)), i * 10**7)
        with pytest.raises(BagWriteError) as info:
            writer.close()
        assert str(info.value) == (
            f'{bag}: metadata.yaml cannot be written (No space left on device); run_0.mcap is '
            f'complete with 500 messages: run `drill-twin bag recover {bag}` once there is space')
        assert sorted(p.name for p in bag.iterdir()) == ['run_0.mcap']
        with BagReader(bag / 'run_0.mcap') as reader:   # the MCAP alone is complete
            assert reader.message_count == 500
        with pytest.raises(BagError, match='has no metadata.yaml'):
            BagReader(bag)
        before = (bag / 'run_0.mcap').read_bytes()
        subprocess.run(['mount', '-o', 'remount,nr_inodes=16', str(disk)], check=True)
        assert recover(bag) == bag
        assert (bag / 'run_0.mcap').read_bytes() == before   # only metadata.yaml was written
        assert sorted(p.name for p in bag.iterdir()) == ['metadata.yaml', 'run_0.mcap']
        with BagReader(bag) as reader:
            assert [deserialize(r.data, r.type_name).data for r in reader] == [
                float(i) for i in range(500)]
        with AnyReader([bag]) as reader:
            assert sum(1 for _ in reader.messages()) == 500


_KILLED_WRITER = '''
import os, signal, sys
from drill_twin.bag import MessageWriter
from std_msgs.msg import Float64
bag = MessageWriter(sys.argv[1], chunk_size=4096)
for i in range(20000):
    bag.write_message('/drill/rop', Float64(data=float(i)), i * 10_000_000)
bag.bag.flush()
os.kill(os.getpid(), signal.SIGKILL)
'''


def test_recover_in_place_on_a_full_disk_leaves_the_original_untouched(tmp_path):
    with tmpfs(tmp_path / 'disk', '1m') as disk:
        bag = disk / 'killed'
        proc = subprocess.run([sys.executable, '-c', _KILLED_WRITER, str(bag)], timeout=120)
        assert proc.returncode == -signal.SIGKILL
        assert sorted(p.name for p in bag.iterdir()) == ['killed_0.mcap']
        before = (bag / 'killed_0.mcap').read_bytes()
        fill(disk)
        done = subprocess.run([sys.executable, '-m', 'drill_twin.cli', 'bag', 'recover',
                               str(bag)], capture_output=True, text=True, timeout=120)
        assert done.returncode == 2
        assert done.stdout == ''
        lines = done.stderr.splitlines()
        assert len(lines) == 1 and 'Traceback' not in done.stderr, done.stderr
        assert lines[0].startswith(f'drill-twin bag: error: {bag / "killed_0.mcap"}: ')
        assert 'No space left on device' in lines[0] and 'the original is untouched' in lines[0]
        assert sorted(p.name for p in bag.iterdir()) == ['killed_0.mcap']   # no temporaries
        assert (bag / 'killed_0.mcap').read_bytes() == before
        # Once there is room, the same command repairs it.
        (disk / 'filler').unlink()
        done = subprocess.run([sys.executable, '-m', 'drill_twin.cli', 'bag', 'recover',
                               str(bag)], capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        with BagReader(bag) as reader:
            assert reader.message_count == 20000
