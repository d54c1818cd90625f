"""Read bags written by :mod:`drill_twin.bag.writer` (or by rosbag2 with the MCAP storage).

:class:`BagReader` opens a bag directory (``metadata.yaml`` + ``.mcap`` files) or one ``.mcap``
file and yields :class:`BagRecord` tuples in log-time order; :func:`bag_info` summarises a bag
like ``ros2 bag info``. Any problem with the input raises :class:`~drill_twin.errors.BagError`
with one line naming the file and what is wrong: a corrupt chunk (CRC mismatch, data that does not
decompress or parse) names its byte offset and time span.

The strict low-level parsing of MCAP records (:func:`read_record_at`, :func:`chunk_records`,
:func:`read_summary`) is shared with :mod:`drill_twin.bag.recover` and the writer's salvage of a
bag whose disk filled up: unlike ``mcap``'s readers it never trusts a length field, checks the
chunk CRC when there is one, and raises :class:`McapDamage` instead of arbitrary exceptions.
"""
import heapq
import io
import os
import struct
import zlib
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Dict, Iterable, Iterator, List, NamedTuple, Optional, Tuple, Union

import yaml
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import (AttachmentIndex, Channel, Chunk, ChunkIndex, DataEnd, Footer, Header,
                          McapRecord, Message, MessageIndex, Metadata, MetadataIndex, Schema,
                          Statistics, SummaryOffset)
from mcap.summary import Summary

from ..errors import BagError
from .constants import (MCAP_MAGIC, MCAP_SUFFIX, MESSAGE_ENCODING, METADATA_FILE, PROFILE,
                        QOS_KEY, ROSBAG2_METADATA_KEY, ROSBAG2_METADATA_NAME, STORAGE_ID,
                        TYPE_HASH_KEY)
from .qos import parse_qos_yaml

__all__ = ['BagReader', 'BagRecord', 'TopicInfo', 'BagInfo', 'bag_info', 'find_mcap_files',
           'McapDamage', 'read_record_at', 'parse_record', 'chunk_records', 'read_summary',
           'format_span', 'RECORD_PREFIX', 'FOOTER_RECORD_SIZE']

_RECOVER_HINT = 'run `drill-twin bag recover` on it'

RECORD_PREFIX = 9                # opcode (uint8) + record length (uint64)
FOOTER_RECORD_SIZE = RECORD_PREFIX + 8 + 8 + 4   # summary_start, summary_offset_start, crc
MAX_RECORD_LENGTH = 4 << 30      # [bytes] as mcap's record_size_limit: longer = a corrupt length
_CHUNK_COMPRESSIONS = ('', 'zstd', 'lz4')
_PARSERS = {
    Opcode.HEADER: Header.read, Opcode.DATA_END: DataEnd.read, Opcode.SCHEMA: Schema.read,
    Opcode.CHANNEL: Channel.read, Opcode.CHUNK: Chunk.read,
    Opcode.MESSAGE_INDEX: MessageIndex.read, Opcode.CHUNK_INDEX: ChunkIndex.read,
    Opcode.METADATA: Metadata.read, Opcode.METADATA_INDEX: MetadataIndex.read,
    Opcode.STATISTICS: Statistics.read, Opcode.SUMMARY_OFFSET: SummaryOffset.read,
    Opcode.ATTACHMENT_INDEX: AttachmentIndex.read, Opcode.FOOTER: Footer.read,
}
_KNOWN_OPCODES = frozenset(int(op) for op in Opcode)
_MESSAGE_HEAD = struct.Struct('<HIQQ')   # channel_id, sequence, log_time, publish_time
_MESSAGE_FIXED = _MESSAGE_HEAD.size


# -- strict low-level parsing ----------------------------------------------------------------------

class McapDamage(Exception):
    """A record or chunk that cannot be read; ``str()`` says why (callers turn it into BagError)."""


class _ExactStream(ReadDataStream):
    """A ReadDataStream that raises on a short read (mcap's returns fewer bytes silently)."""

    def read(self, length: int) -> bytes:
        data = super().read(length)
        if len(data) != length:
            raise EndOfFile()
        return data


def parse_record(opcode: int, body: bytes) -> McapRecord:
    """Parse one record body (without opcode and length) strictly.

    Raises
    ------
    McapDamage
        If a field runs past the body, a string is not UTF-8, a chunk's sizes disagree with its
        record length or names an unknown compression, or the opcode has no parser here.
    """
    stream = _ExactStream(io.BytesIO(body))
    try:
        if opcode == Opcode.MESSAGE:
            record = Message.read(stream, len(body))
        else:
            parser = _PARSERS.get(opcode)
            if parser is None:
                raise McapDamage(f'unexpected record opcode 0x{opcode:02x}')
            record = parser(stream)
    except McapDamage:
        raise
    except Exception as err:  # noqa: BLE001 - EndOfFile, struct.error, UnicodeDecodeError, ...
        name = Opcode(opcode).name.lower() if opcode in _KNOWN_OPCODES else f'0x{opcode:02x}'
        raise McapDamage(f'{name} record does not parse ({type(err).__name__})') from None
    if isinstance(record, Chunk):
        if record.compression not in _CHUNK_COMPRESSIONS:
            raise McapDamage(f'chunk names an unknown compression {record.compression[:16]!r}')
        if record.message_start_time > record.message_end_time:
            raise McapDamage('chunk header has its start time after its end time')
        if record.uncompressed_size > MAX_RECORD_LENGTH:
            raise McapDamage('chunk header has an absurd uncompressed size')
    return record


def read_record_at(f, offset: int, limit: int) -> Tuple[int, bytes]:
    """Read the record at ``offset`` of an open binary file; return ``(opcode, body)``.

    ``limit`` is the offset the record must end before (the file size, or the start of the
    summary). Raises McapDamage (and reads nothing large) if the record is cut off by ``limit``
    or its length is absurd.
    """
    f.seek(offset)
    prefix = f.read(RECORD_PREFIX)
    if len(prefix) < RECORD_PREFIX or offset + RECORD_PREFIX > limit:
        raise McapDamage(f'the file ends inside a record header at byte {offset}')
    opcode, length = struct.unpack('<BQ', prefix)
    if length > MAX_RECORD_LENGTH or offset + RECORD_PREFIX + length > limit:
        raise McapDamage(f'the record at byte {offset} (opcode 0x{opcode:02x}) claims {length} '
                         'bytes, past the end of the data')
    body = f.read(length)
    if len(body) != length:
        raise McapDamage(f'the file ends inside the record at byte {offset}')
    return opcode, body


def chunk_records(chunk: Chunk) -> List[McapRecord]:
    """Decompress a chunk, check its CRC (when it has one) and parse every record in it.

    Raises
    ------
    McapDamage
        If the data does not decompress to ``uncompressed_size`` bytes, the CRC differs, or a
        record inside is cut off or does not parse. Records of unknown opcodes are skipped, as
        the MCAP specification asks.
    """
    try:
        if chunk.compression == 'zstd':
            import zstandard
            declared = zstandard.frame_content_size(chunk.data)
            if declared not in (-1, chunk.uncompressed_size):   # -1: the frame does not say
                raise McapDamage(f'zstd frame declares {declared} bytes, the chunk header '
                                 f'{chunk.uncompressed_size}')
            data = zstandard.decompress(chunk.data, max_output_size=chunk.uncompressed_size)
        elif chunk.compression == 'lz4':
            import lz4.frame
            data = lz4.frame.decompress(chunk.data)
        else:
            data = chunk.data
    except Exception as err:  # noqa: BLE001 - zstd/lz4 errors have no common base class
        raise McapDamage(f'{chunk.compression} data does not decompress ({err})') from None
    if len(data) != chunk.uncompressed_size:
        raise McapDamage(f'data decompresses to {len(data)} bytes, not the '
                         f'{chunk.uncompressed_size} its header says')
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise McapDamage('CRC mismatch')
    records: List[McapRecord] = []
    pos, size = 0, len(data)
    while pos < size:
        if pos + RECORD_PREFIX > size:
            raise McapDamage(f'a record header is cut off at byte {pos} of the chunk data')
        opcode, length = struct.unpack_from('<BQ', data, pos)
        end = pos + RECORD_PREFIX + length
        if end > size:
            raise McapDamage(f'the record at byte {pos} of the chunk data runs past its end')
        if opcode == Opcode.MESSAGE:   # the hot path: unpacked in place
            if length < _MESSAGE_FIXED:
                raise McapDamage(f'the message record at byte {pos} of the chunk data is too '
                                 'short')
            channel_id, sequence, log_time, publish_time = _MESSAGE_HEAD.unpack_from(
                data, pos + RECORD_PREFIX)
            records.append(Message(channel_id=channel_id, sequence=sequence, log_time=log_time,
                                   publish_time=publish_time,
                                   data=data[pos + RECORD_PREFIX + _MESSAGE_FIXED:end]))
        elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
            records.append(parse_record(opcode, data[pos + RECORD_PREFIX:end]))
        pos = end
    return records


def read_summary(f, size: int) -> Tuple[Footer, Optional[Summary], int]:
    """Read and check the footer and summary section of an open MCAP file.

    Returns ``(footer, summary or None, end of the data section)``; the summary is None when the
    footer says there is none. The summary CRC is checked when the footer carries one (mcap's
    readers do not check it).

    Raises
    ------
    McapDamage
        If there is no footer before the closing magic, the summary CRC differs, or a summary
        record does not parse.
    """
    footer_at = size - len(MCAP_MAGIC) - FOOTER_RECORD_SIZE
    if footer_at < len(MCAP_MAGIC):
        raise McapDamage('too short for a footer')
    f.seek(size - len(MCAP_MAGIC))
    if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
        raise McapDamage('no closing magic bytes')
    opcode, body = read_record_at(f, footer_at, size - len(MCAP_MAGIC))
    if opcode != Opcode.FOOTER:
        raise McapDamage('no footer record before the closing magic bytes')
    footer = parse_record(opcode, body)
    if footer.summary_start == 0:
        return footer, None, footer_at
    if not len(MCAP_MAGIC) <= footer.summary_start <= footer_at:
        raise McapDamage(f'the footer points to a summary at byte {footer.summary_start}')
    f.seek(footer.summary_start)
    section = f.read(footer_at - footer.summary_start)
    if footer.summary_crc:
        prefix = struct.pack('<BQQQ', Opcode.FOOTER, FOOTER_RECORD_SIZE - RECORD_PREFIX,
                             footer.summary_start, footer.summary_offset_start)
        if zlib.crc32(prefix, zlib.crc32(section)) != footer.summary_crc:
            raise McapDamage('summary CRC mismatch')
    summary = Summary()
    pos = 0
    while pos < len(section):
        if pos + RECORD_PREFIX > len(section):
            raise McapDamage('a summary record is cut off')
        opcode, length = struct.unpack_from('<BQ', section, pos)
        end = pos + RECORD_PREFIX + length
        if end > len(section):
            raise McapDamage('a summary record runs past the footer')
        body = section[pos + RECORD_PREFIX:end]
        if opcode in _PARSERS and opcode not in (Opcode.CHUNK, Opcode.FOOTER, Opcode.HEADER,
                                                 Opcode.DATA_END):
            record = parse_record(opcode, body)
            if isinstance(record, Schema):
                summary.schemas[record.id] = record
            elif isinstance(record, Channel):
                summary.channels[record.id] = record
            elif isinstance(record, Statistics):
                summary.statistics = record
            elif isinstance(record, ChunkIndex):
                summary.chunk_indexes.append(record)
            elif isinstance(record, AttachmentIndex):
                summary.attachment_indexes.append(record)
            elif isinstance(record, MetadataIndex):
                summary.metadata_indexes.append(record)
        pos = end
    return footer, summary, footer.summary_start


def format_span(start_ns: int, end_ns: int) -> str:
    """Format a log-time span [ns] as ``t0..t1 s`` (millisecond resolution)."""
    return f'{start_ns / 1e9:.3f}..{end_ns / 1e9:.3f} s'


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
    """One open, checked MCAP file: header, summary (CRC checked) and statistics read."""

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
        try:
            opcode, body = read_record_at(f, len(MCAP_MAGIC), size)
            self.header = parse_record(opcode, body) if opcode == Opcode.HEADER else None
            if self.header is None:
                raise McapDamage('the first record is not a header')
            _, self.summary, _ = read_summary(f, size)
        except McapDamage as err:
            raise BagError(path, f'has a corrupt MCAP header or summary ({err}); '
                           f'{_RECOVER_HINT}') from None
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
        size = os.fstat(self._f.fileno()).st_size
        for index in self.summary.metadata_indexes:
            if index.name != ROSBAG2_METADATA_NAME:
                continue
            try:
                opcode, body = read_record_at(self._f, index.offset, size)
                record = parse_record(opcode, body) if opcode == Opcode.METADATA else None
                loaded = yaml.safe_load(record.metadata.get(ROSBAG2_METADATA_KEY, ''))
            except Exception:  # noqa: BLE001 - the record is optional
                return None
            return loaded if isinstance(loaded, dict) else None
        return None

    def chunk_messages(self, index: ChunkIndex) -> List[Message]:
        """Read, check and parse the chunk of ``index``; return its messages in file order.

        Raises
        ------
        BagError
            Naming the chunk's byte offset and time span, if it is corrupt.
        """
        size = os.fstat(self._f.fileno()).st_size
        try:
            opcode, body = read_record_at(self._f, index.chunk_start_offset, size)
            if opcode != Opcode.CHUNK:
                raise McapDamage(f'no chunk record there (opcode 0x{opcode:02x})')
            chunk = parse_record(opcode, body)
            messages = [r for r in chunk_records(chunk) if isinstance(r, Message)]
            for message in messages:
                if message.channel_id not in self.summary.channels:
                    raise McapDamage(f'a message names channel {message.channel_id}, '
                                     'which the summary does not have')
        except McapDamage as err:
            raise BagError(self.path, f'the chunk at byte {index.chunk_start_offset} '
                           f'({format_span(index.message_start_time, index.message_end_time)}) '
                           f'is corrupt: {err}; {_RECOVER_HINT}') from None
        return messages

    def records(self, topics: Optional[List[str]], start_ns: Optional[int]) -> Iterator[BagRecord]:
        """Yield the messages in log-time order (ties in file order), chunk by chunk."""
        summary = self.summary
        if not summary.chunk_indexes:
            yield from self._unindexed_records(topics, start_ns)
            return
        channels, schemas = summary.channels, summary.schemas
        wanted = None if topics is None else {
            cid for cid, channel in channels.items() if channel.topic in topics}
        # One heap of chunks (keyed by their first log time) and of the messages of the chunks
        # opened so far, as mcap's reader orders them: (log time, chunk offset, index in chunk).
        queue: list = []
        for index in summary.chunk_indexes:
            if start_ns is not None and index.message_end_time < start_ns:
                continue
            if (wanted is not None and index.message_index_offsets
                    and not wanted.intersection(index.message_index_offsets)):
                continue
            queue.append((index.message_start_time, index.chunk_start_offset, -1, index))
        heapq.heapify(queue)
        while queue:
            _, offset, position, item = heapq.heappop(queue)
            if position >= 0:
                yield item
                continue
            for i, message in enumerate(self.chunk_messages(item)):
                if wanted is not None and message.channel_id not in wanted:
                    continue
                if start_ns is not None and message.log_time < start_ns:
                    continue
                channel = channels[message.channel_id]
                schema = schemas.get(channel.schema_id)
                heapq.heappush(queue, (message.log_time, offset, i, BagRecord(
                    channel.topic, schema.name if schema else '', message.data,
                    message.log_time, message.publish_time)))

    def _unindexed_records(self, topics, start_ns) -> Iterator[BagRecord]:
        """Read a file without chunk indexes (not one of ours) with mcap's linear reader."""
        self._f.seek(0)
        reader = SeekingReader(self._f)
        schemas = self.summary.schemas
        try:
            for _, channel, message in reader.iter_messages(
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
        if self.end_ns < _SIMULATED_BEFORE_NS:
            lines.append(f'{"":<19}(stamps in 1970: simulated time, 0 = the start of the run)')
        topic_lines = [f'Topic: {t.name} | Type: {t.type_name} | Count: {t.message_count} | '
                       f'Serialization Format: {t.serialization_format}' for t in self.topics]
        lines.append(f'{"Topic information:":<19}' + (topic_lines[0] if topic_lines else ''))
        lines.extend(' ' * 19 + line for line in topic_lines[1:])
        return '\n'.join(lines)


_SIMULATED_BEFORE_NS = 946_684_800 * 1_000_000_000   # 2000-01-01: earlier stamps are sim time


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
