"""Read bags written by :mod:`drill_twin.bag.writer` (or by rosbag2 with the MCAP storage).

:class:`BagReader` opens a bag directory (``metadata.yaml`` + ``.mcap`` files) or one ``.mcap``
file and yields :class:`BagRecord` tuples in log-time order; :func:`bag_info` summarises a bag
like ``ros2 bag info``. Any problem with the input raises :class:`~drill_twin.errors.BagError`
with one line naming the file and what is wrong.
"""
import heapq
import os
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Dict, Iterable, Iterator, List, NamedTuple, Optional, Union

import yaml
from mcap.reader import SeekingReader

from ..errors import BagError
from .constants import (MCAP_MAGIC, MCAP_SUFFIX, MESSAGE_ENCODING, METADATA_FILE, PROFILE,
                        QOS_KEY, ROSBAG2_METADATA_KEY, ROSBAG2_METADATA_NAME, STORAGE_ID,
                        TYPE_HASH_KEY)
from .qos import parse_qos_yaml

__all__ = ['BagReader', 'BagRecord', 'TopicInfo', 'BagInfo', 'bag_info', 'find_mcap_files']

_RECOVER_HINT = 'run `drill-twin bag recover` on it'


class BagRecord(NamedTuple):
    """One message of a bag: serialised bytes and integer nanosecond stamps."""

    topic: str
    type_name: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int


@dataclass
class TopicInfo:
    """A topic of a bag: name, type, count, and the recorded channel metadata."""

    name: str
    type_name: str
    message_count: int
    serialization_format: str = MESSAGE_ENCODING
    qos: List[dict] = field(default_factory=list)
    type_hash: str = ''
    definition: str = ''


def find_mcap_files(directory: Path) -> List[Path]:
    """Return the ``.mcap`` files of a directory, sorted by name."""
    return sorted(p for p in directory.iterdir() if p.suffix == MCAP_SUFFIX and p.is_file())


def _read_metadata_yaml(path: Path) -> dict:
    """Parse ``metadata.yaml``; return its ``rosbag2_bagfile_information`` mapping."""
    try:
        loaded = yaml.safe_load(path.read_text(encoding='utf-8'))
    except (OSError, UnicodeDecodeError) as err:
        raise BagError(path, f'cannot be read: {err}') from None
    except yaml.YAMLError as err:
        line = getattr(getattr(err, 'problem_mark', None), 'line', None)
        where = f' (line {line + 1})' if line is not None else ''
        raise BagError(path, f'is not valid YAML{where}') from None
    info = loaded.get('rosbag2_bagfile_information') if isinstance(loaded, dict) else None
    if not isinstance(info, dict):
        raise BagError(path, 'has no rosbag2_bagfile_information mapping')
    storage = info.get('storage_identifier')
    if storage != STORAGE_ID:
        raise BagError(path, f'storage_identifier is {storage!r}; only {STORAGE_ID!r} is read')
    files = info.get('relative_file_paths')
    if not isinstance(files, list) or not files or not all(isinstance(f, str) for f in files):
        raise BagError(path, 'relative_file_paths is missing or not a list of file names')
    return info


def _resolve(path: Path):
    """Return ``(metadata or None, [mcap files])`` for a bag directory or file."""
    if not path.exists():
        raise BagError(path, 'does not exist')
    if path.is_file() and path.name == METADATA_FILE:
        path = path.parent
    if path.is_file():
        return None, [path]
    if not path.is_dir():
        raise BagError(path, 'is neither a bag directory nor an .mcap file')
    meta_path = path / METADATA_FILE
    if not meta_path.is_file():
        if find_mcap_files(path):
            raise BagError(path, f'has no {METADATA_FILE}: an unfinished recording? '
                           f'{_RECOVER_HINT}')
        raise BagError(path, f'is not a bag: no {METADATA_FILE} and no {MCAP_SUFFIX} file')
    info = _read_metadata_yaml(meta_path)
    files = [path / Path(name).name for name in info['relative_file_paths']]
    for file in files:
        if not file.is_file():
            raise BagError(file, f'is listed in {meta_path} but missing')
    return info, files


class _McapFile:
    """One open, checked MCAP file: header, summary and statistics read."""

    def __init__(self, path: Path) -> None:
        self.path = path
        try:
            self._f = open(path, 'rb')
        except OSError as err:
            raise BagError(path, f'cannot be opened: {err.strerror or err}') from None
        try:
            self._check()
        except BaseException:
            self._f.close()
            raise

    def _check(self) -> None:
        path, f = self.path, self._f
        size = os.fstat(f.fileno()).st_size
        head = f.read(len(MCAP_MAGIC))
        if head != MCAP_MAGIC:
            what = 'is empty' if size == 0 else 'is not an MCAP file (bad magic bytes)'
            raise BagError(path, what)
        f.seek(max(0, size - len(MCAP_MAGIC)))
        if size < 2 * len(MCAP_MAGIC) or f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise BagError(path, f'is truncated or unfinished (no MCAP footer); {_RECOVER_HINT}')
        f.seek(0)
        self.reader = SeekingReader(f)
        try:
            self.header = self.reader.get_header()
            self.summary = self.reader.get_summary()
        except Exception as err:  # noqa: BLE001 - any decoding failure is bad input
            raise BagError(path, f'has a corrupt MCAP header or summary '
                           f'({type(err).__name__}: {err}); {_RECOVER_HINT}') from None
        if self.header.profile != PROFILE:
            raise BagError(path, f'MCAP profile is {self.header.profile!r}, not {PROFILE!r}')
        if self.summary is None:
            raise BagError(path, f'has no MCAP summary section; {_RECOVER_HINT}')
        if self.summary.statistics is None:
            raise BagError(path, f'has no MCAP statistics record; {_RECOVER_HINT}')
        for channel in self.summary.channels.values():
            if channel.message_encoding != MESSAGE_ENCODING:
                raise BagError(path, f'topic {channel.topic} has message encoding '
                               f'{channel.message_encoding!r}, not {MESSAGE_ENCODING!r}')

    def rosbag2_metadata(self) -> Optional[dict]:
        """Return the ``rosbag2`` metadata record as a dict, if present and parseable."""
        try:
            for record in self.reader.iter_metadata():
                if record.name == ROSBAG2_METADATA_NAME:
                    loaded = yaml.safe_load(record.metadata.get(ROSBAG2_METADATA_KEY, ''))
                    return loaded if isinstance(loaded, dict) else None
        except Exception:  # noqa: BLE001 - the record is optional
            return None
        return None

    def records(self, topics: Optional[List[str]], start_ns: Optional[int]) -> Iterator[BagRecord]:
        schemas = self.summary.schemas
        try:
            for _, channel, message in self.reader.iter_messages(
                    topics=topics, starting_at=start_ns, log_time_order=True):
                schema = schemas.get(channel.schema_id)
                yield BagRecord(channel.topic, schema.name if schema else '', message.data,
                                message.log_time, message.publish_time)
        except Exception as err:  # noqa: BLE001 - any decoding failure is bad input
            raise BagError(self.path, f'has corrupt message data ({type(err).__name__}: {err})'
                           ) from None

    def close(self) -> None:
        self._f.close()


class BagReader:
    """Open a bag for reading.

    Parameters
    ----------
    path : str or Path
        A bag directory (with ``metadata.yaml``), its ``metadata.yaml``, or one ``.mcap`` file.

    Raises
    ------
    BagError
        If the path is missing, or any file is not a finished, readable rosbag2 MCAP.

    Notes
    -----
    Counts and times come from the MCAP statistics; ``metadata.yaml`` is only used to find the
    files. Iterate with :meth:`records` (or iterate the reader itself).
    """

    def __init__(self, path: Union[str, Path]) -> None:
        self.path = Path(path)
        self.metadata, paths = _resolve(self.path)
        self._files: List[_McapFile] = []
        try:
            for file in paths:
                self._files.append(_McapFile(file))
        except BaseException:
            self.close()
            raise
        self.topics: Dict[str, TopicInfo] = {}
        for mcap in self._files:
            stats = mcap.summary.statistics
            for cid, channel in mcap.summary.channels.items():
                schema = mcap.summary.schemas.get(channel.schema_id)
                info = self.topics.get(channel.topic)
                if info is None:
                    info = self.topics[channel.topic] = TopicInfo(
                        channel.topic, schema.name if schema else '', 0,
                        channel.message_encoding, parse_qos_yaml(channel.metadata.get(QOS_KEY, '')),
                        channel.metadata.get(TYPE_HASH_KEY, ''),
                        schema.data.decode('utf-8', 'replace') if schema else '')
                info.message_count += stats.channel_message_counts.get(cid, 0)

    @property
    def files(self) -> List[Path]:
        """The ``.mcap`` files of the bag."""
        return [m.path for m in self._files]

    @property
    def message_count(self) -> int:
        """Total number of messages."""
        return sum(m.summary.statistics.message_count for m in self._files)

    @property
    def start_ns(self) -> int:
        """Smallest log time [ns] (0 for an empty bag)."""
        starts = [m.summary.statistics.message_start_time for m in self._files
                  if m.summary.statistics.message_count]
        return min(starts) if starts else 0

    @property
    def end_ns(self) -> int:
        """Largest log time [ns] (0 for an empty bag)."""
        ends = [m.summary.statistics.message_end_time for m in self._files
                if m.summary.statistics.message_count]
        return max(ends) if ends else 0

    @property
    def ros_distro(self) -> str:
        """The ROS distribution that wrote the bag, if recorded."""
        for source in [self.metadata] + [m.rosbag2_metadata() for m in self._files]:
            if isinstance(source, dict) and source.get('ros_distro'):
                return str(source['ros_distro'])
        return ''

    @property
    def compression(self) -> List[str]:
        """Chunk compressions used (``''`` = none), sorted."""
        return sorted({c.compression for m in self._files for c in m.summary.chunk_indexes})

    def records(self, topics: Optional[Iterable[str]] = None,
                start_ns: Optional[int] = None) -> Iterator[BagRecord]:
        """Yield the messages in log-time order.

        Parameters
        ----------
        topics : iterable of str, optional
            Only these topics (all if None).
        start_ns : int, optional
            Skip messages logged before this time [ns].
        """
        wanted = None if topics is None else list(topics)
        streams = [m.records(wanted, start_ns) for m in self._files]
        if len(streams) == 1:
            return streams[0]
        return heapq.merge(*streams, key=lambda r: r.log_time_ns)

    def __iter__(self) -> Iterator[BagRecord]:
        return self.records()

    def close(self) -> None:
        """Close the files (idempotent)."""
        for mcap in self._files:
            mcap.close()

    def __enter__(self) -> 'BagReader':
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@dataclass
class BagInfo:
    """What ``drill-twin bag info`` shows; times are integer nanoseconds."""

    path: str
    files: List[str]
    size_bytes: int
    storage_id: str
    ros_distro: str
    compression: List[str]
    start_ns: int
    end_ns: int
    duration_ns: int
    message_count: int
    topics: List[TopicInfo]

    def as_dict(self) -> dict:
        """Return a JSON-serialisable dict (topics without their definition text)."""
        out = asdict(self)
        for topic in out['topics']:
            topic.pop('definition', None)
        return out

    def format(self) -> str:
        """Format a text block in the layout of ``ros2 bag info`` (times in UTC)."""
        rows = [
            ('Files', ', '.join(self.files)),
            ('Bag size', _size(self.size_bytes)),
            ('Storage id', self.storage_id),
            ('ROS Distro', self.ros_distro or 'unknown'),
            ('Compression', ', '.join(c or 'none' for c in self.compression) or 'none'),
            ('Duration', f'{self.duration_ns / 1e9:.9f}s'),
            ('Start', _stamp(self.start_ns)),
            ('End', _stamp(self.end_ns)),
            ('Messages', str(self.message_count)),
        ]
        lines = [f'{name + ":":<19}{value}' for name, value in rows]
        topic_lines = [f'Topic: {t.name} | Type: {t.type_name} | Count: {t.message_count} | '
                       f'Serialization Format: {t.serialization_format}' for t in self.topics]
        lines.append(f'{"Topic information:":<19}' + (topic_lines[0] if topic_lines else ''))
        lines.extend(' ' * 19 + line for line in topic_lines[1:])
        return '\n'.join(lines)


def _size(n: int) -> str:
    value = float(n)
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if value < 1024 or unit == 'GiB':
            return f'{value:.1f} {unit}' if unit != 'B' else f'{n} B'
        value /= 1024
    return f'{n} B'


def _stamp(ns: int) -> str:
    when = datetime.fromtimestamp(ns // 1_000_000_000, tz=timezone.utc)
    return f'{when:%b %d %Y %H:%M:%S}.{(ns % 1_000_000_000) // 1_000_000:03d} UTC ({ns / 1e9:.9f})'


def bag_info(path: Union[str, Path]) -> BagInfo:
    """Summarise a bag (directory or ``.mcap``) from its MCAP summaries.

    Raises
    ------
    BagError
        As :class:`BagReader`.
    """
    with BagReader(path) as bag:
        start, end = bag.start_ns, bag.end_ns
        return BagInfo(
            path=str(bag.path), files=[f.name for f in bag.files],
            size_bytes=sum(f.stat().st_size for f in bag.files), storage_id=STORAGE_ID,
            ros_distro=bag.ros_distro, compression=bag.compression, start_ns=start, end_ns=end,
            duration_ns=end - start, message_count=bag.message_count,
            topics=sorted(bag.topics.values(), key=lambda t: t.name))
