"""Rebuild a complete bag from what a killed recorder left (``drill-twin bag recover``).

A killed writer leaves an MCAP without summary and footer (and no ``metadata.yaml``). Every record
up to the damage is still there: the file is scanned sequentially (chunks decompress
transparently), schemas and channels are registered again in a fresh
:class:`~drill_twin.bag.writer.BagWriter`, messages and metadata are copied, and the scan stops at
the first record that cannot be read (the chunk that was open when the process died). The result
has indexes, statistics, summary and ``metadata.yaml``.
"""
import shutil
import tempfile
from pathlib import Path
from typing import Dict, Optional, Tuple, Union

from mcap.records import Channel, DataEnd, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from ..errors import BagError
from .constants import (MCAP_MAGIC, MCAP_SUFFIX, METADATA_FILE, PROFILE, QOS_KEY,
                        ROSBAG2_METADATA_NAME, TYPE_HASH_KEY)
from .reader import BagReader, find_mcap_files
from .writer import BagWriter, TopicHandle, bag_file_name

__all__ = ['recover', 'DAMAGED_SUFFIX']

DAMAGED_SUFFIX = '.damaged'  # the original file is kept under <name>.mcap.damaged


def _source(path: Path) -> Tuple[Path, Optional[Path]]:
    """Return ``(mcap file, bag directory or None)`` for a bag directory or an ``.mcap`` file."""
    if not path.exists():
        raise BagError(path, 'does not exist')
    if path.is_dir():
        files = find_mcap_files(path)
        if not files:
            raise BagError(path, f'holds no {MCAP_SUFFIX} file; nothing to recover')
        if len(files) > 1:
            raise BagError(path, f'holds {len(files)} {MCAP_SUFFIX} files; '
                           'recover them one at a time')
        return files[0], path
    bag_dir = path.parent if path.name == bag_file_name(path.parent) else None
    return path, bag_dir


def _check_magic(source: Path) -> None:
    try:
        with open(source, 'rb') as f:
            head = f.read(len(MCAP_MAGIC))
    except OSError as err:
        raise BagError(source, f'cannot be opened: {err.strerror or err}') from None
    if head != MCAP_MAGIC:
        what = 'is empty' if not head else 'is not an MCAP file (bad magic bytes)'
        raise BagError(source, f'{what}; nothing to recover')


def _is_complete(path: Path) -> bool:
    try:
        BagReader(path).close()
    except BagError:
        return False
    return True


def _copy(source: Path, writer: BagWriter) -> int:
    """Copy every readable record of ``source`` into ``writer``; return the messages copied."""
    schemas: Dict[int, Schema] = {}
    channels: Dict[int, Channel] = {}
    handles: Dict[int, Optional[TopicHandle]] = {}
    copied = 0
    with open(source, 'rb') as f:
        records = StreamReader(f).records
        while True:
            try:
                record = next(records)
            except StopIteration:
                break
            except Exception:  # noqa: BLE001 - the damaged tail: stop at the first bad record
                break
            if isinstance(record, Header) and record.profile != PROFILE:
                raise BagError(source, f'MCAP profile is {record.profile!r}, not {PROFILE!r}')
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                if record.channel_id not in handles:
                    handles[record.channel_id] = _add_channel(writer, channels, schemas,
                                                              record.channel_id)
                handle = handles[record.channel_id]
                if handle is not None:
                    writer.write(handle, record.data, record.log_time, record.publish_time)
                    copied += 1
            elif isinstance(record, Metadata) and record.name != ROSBAG2_METADATA_NAME:
                writer.add_metadata(record.name, record.metadata)
            elif isinstance(record, (DataEnd, Footer)):
                break
    return copied


def _add_channel(writer: BagWriter, channels: Dict[int, Channel], schemas: Dict[int, Schema],
                 channel_id: int) -> Optional[TopicHandle]:
    channel = channels.get(channel_id)
    schema = schemas.get(channel.schema_id) if channel else None
    if channel is None or schema is None:
        return None  # a message whose channel was lost: cannot be typed
    try:
        return writer.add_topic(channel.topic, schema.name, channel.metadata.get(QOS_KEY) or None,
                                definition=schema.data.decode('utf-8'),
                                type_hash=channel.metadata.get(TYPE_HASH_KEY, ''))
    except (ValueError, UnicodeDecodeError):
        return None


def recover(path: Union[str, Path], out: Union[str, Path, None] = None) -> Path:
    """Rebuild a complete, readable bag from an unfinished or damaged one.

    Parameters
    ----------
    path : str or Path
        The bag directory a killed recorder left, or one ``.mcap`` file.
    out : str or Path, optional
        A new bag directory to write (refused if it exists). By default the bag is repaired in
        place: the original file is kept as ``<name>.mcap.damaged``, the rebuilt file takes its
        place, and ``metadata.yaml`` is written (for a bag directory). A bag that already
        reads cleanly is left untouched.

    Returns
    -------
    Path
        The recovered bag directory (or the ``.mcap`` file for a lone file repaired in place).

    Raises
    ------
    BagError
        If the path is missing, is not an MCAP file, or the output exists.
    """
    path = Path(path)
    source, bag_dir = _source(path)
    _check_magic(source)
    if out is not None:
        with BagWriter(out) as writer:
            _copy(source, writer)
        return Path(out)
    target = bag_dir if bag_dir is not None else source
    if _is_complete(target):
        return target
    parent = bag_dir if bag_dir is not None else source.parent
    tmp_root = Path(tempfile.mkdtemp(prefix='.recover-', dir=parent))
    try:
        name = bag_dir.name if bag_dir is not None else source.stem
        tmp_bag = tmp_root / name
        with BagWriter(tmp_bag) as writer:
            _copy(source, writer)
        rebuilt = source.with_name(bag_file_name(tmp_bag)) if bag_dir is not None else source
        source.replace(source.with_name(source.name + DAMAGED_SUFFIX))
        (tmp_bag / writer.path.name).replace(rebuilt)
        if bag_dir is not None:
            (tmp_bag / METADATA_FILE).replace(bag_dir / METADATA_FILE)
    finally:
        shutil.rmtree(tmp_root, ignore_errors=True)
    return target
