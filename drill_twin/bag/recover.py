"""Rebuild a complete, readable bag from an unfinished or damaged one (``drill-twin bag recover``).

What it repairs:

- an unfinished MCAP (a killed recorder, a full disk): no summary, no footer, no
  ``metadata.yaml``, perhaps a record cut off at the end;
- corrupt chunks anywhere: a CRC mismatch (when the chunk has a CRC), data that does not
  decompress, or records that do not parse. A bad chunk is skipped and the scan goes on at the
  next record (its length field, if the damage spared it), else at the next chunk of the summary's
  chunk index (when the footer and summary are intact, CRC checked), else at the next place that
  holds a chunk record that reads. Every readable chunk is kept. Lost messages are counted from
  the chunk index and message index records where they survive, with the chunk's time span;
- a complete MCAP whose ``metadata.yaml`` is missing or stale: only ``metadata.yaml`` is written.

Everything is checked before anything is written: the file is scanned once read-only (so a
foreign file -- not MCAP, another profile, nothing readable -- is refused with nothing created),
then copied into a fresh :class:`~drill_twin.bag.writer.BagWriter` in a temporary directory next
to the result, which is moved into place only once complete. A failure while writing (a full
disk) leaves the original untouched and nothing behind. Repaired in place, the original is kept as
``<name>.mcap.damaged`` (``.damaged.2``, ``.damaged.3``, ... if that exists).
"""
import bisect
import errno
import logging
import mmap
import os
import shutil
import struct
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple, Union

from mcap.opcode import Opcode
from mcap.records import Channel, ChunkIndex, Message, MessageIndex, Metadata, Schema

from ..errors import BagError
from .constants import (MCAP_MAGIC, MCAP_SUFFIX, MESSAGE_ENCODING, METADATA_FILE, PROFILE,
                        QOS_KEY, ROSBAG2_METADATA_NAME, SCHEMA_ENCODING, TYPE_HASH_KEY)
from .reader import (RECORD_PREFIX, BagReader, McapDamage, chunk_records, find_mcap_files,
                     format_span, parse_record, read_record_at, read_summary)
from .schema import split_type_name
from .metadata import TopicHandle, bag_file_name, metadata_dict, write_metadata_yaml
from .writer import BagWriteError, BagWriter

__all__ = ['recover', 'recover_bag', 'Recovery', 'LostData', 'DAMAGED_SUFFIX']

DAMAGED_SUFFIX = '.damaged'  # the original file is kept under <name>.mcap.damaged
_log = logging.getLogger(__name__)
_SUMMARY_OPCODES = frozenset({Opcode.STATISTICS, Opcode.CHUNK_INDEX, Opcode.SUMMARY_OFFSET,
                              Opcode.METADATA_INDEX, Opcode.ATTACHMENT_INDEX, Opcode.FOOTER})
_CHUNK_FIXED = 8 + 8 + 8 + 4 + 4 + 8   # chunk body without the compression string and data


@dataclass
class LostData:
    """A stretch of the file that could not be recovered.

    Attributes
    ----------
    offset : int
        Byte offset where it starts.
    reason : str
        What was wrong (CRC mismatch, decompression error, a cut-off record, ...).
    messages : int or None
        Messages it held, from the chunk or message index records (None: unknown).
    start_ns, end_ns : int or None
        Log-time span [ns] of those messages (chunk index, message index or chunk header).
    between : bool
        True when the span is not the chunk's own but the gap between the readable chunks
        around it (the data lost lies somewhere in it).
    """

    offset: int
    reason: str
    messages: Optional[int] = None
    start_ns: Optional[int] = None
    end_ns: Optional[int] = None
    between: bool = False

    def describe(self) -> str:
        """One line: what, where, how many messages, which time span."""
        count = ('an unknown number of messages' if self.messages is None
                 else f'{self.messages} message{"s" if self.messages != 1 else ""}')
        span = ''
        if self.start_ns is not None and self.end_ns is not None:
            span = (f', somewhere in {format_span(self.start_ns, self.end_ns)}' if self.between
                    else f' ({format_span(self.start_ns, self.end_ns)})')
        return f'byte {self.offset}: {count} lost{span}: {self.reason}'


@dataclass
class Recovery:
    """What :func:`recover_bag` did.

    Attributes
    ----------
    source : Path
        The MCAP file read.
    bag : Path
        The recovered bag: a directory, or the ``.mcap`` file of a lone file repaired in place.
    action : str
        ``'rebuilt'`` (a new MCAP was written), ``'metadata'`` (the MCAP was complete; only
        ``metadata.yaml`` was written) or ``'untouched'`` (the bag was complete and readable).
    messages : int
        Messages in the recovered bag.
    lost : list of LostData
        The unreadable stretches, in file order.
    untyped : int
        Readable messages dropped because their channel or schema record was lost.
    expected : int or None
        Messages the file should hold, from its intact summary statistics (None if none).
    damaged : Path or None
        Where the original file was kept (in-place repair only).
    """

    source: Path
    bag: Path
    action: str
    messages: int
    lost: List[LostData] = field(default_factory=list)
    untyped: int = 0
    expected: Optional[int] = None
    damaged: Optional[Path] = None

    @property
    def lost_messages(self) -> Optional[int]:
        """Messages lost in total (None if some stretch has an unknown count)."""
        if self.expected is not None:
            return self.expected - self.messages
        if any(item.messages is None for item in self.lost):
            return None
        return sum(item.messages for item in self.lost) + self.untyped

    def lines(self) -> List[str]:
        """Format the report: one line per lost stretch, then a summary line."""
        out = [f'{self.source}: {item.describe()}' for item in self.lost]
        if self.untyped:
            out.append(f'{self.source}: {self.untyped} readable messages dropped: their channel '
                       'or schema record was in a lost chunk')
        if self.action == 'untouched':
            out.append(f'{self.bag}: complete and readable; left untouched')
            return out
        if self.action == 'metadata':
            out.append(f'{self.bag}: the MCAP is complete ({self.messages} messages); wrote '
                       f'{METADATA_FILE}')
            return out
        lost = self.lost_messages
        tail = ('' if not self.lost and not self.untyped
                else f', {lost} lost' if lost is not None else ', an unknown number lost')
        of = f' of {self.expected}' if self.expected is not None else ''
        kept = f' (original kept as {self.damaged.name})' if self.damaged else ''
        out.append(f'{self.bag}: rebuilt with {self.messages}{of} messages{tail}{kept}')
        return out


# -- locating the file ----------------------------------------------------------------------------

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


# -- the scan ------------------------------------------------------------------------------------

class _Sink:
    """Where the scan puts what it reads: nowhere (the dry run) or a BagWriter.

    Both runs take the same decisions (which channels can be typed), so the dry run's counts
    are those of the copy.
    """

    def __init__(self, writer: Optional[BagWriter] = None) -> None:
        self.writer = writer
        self.handles: Dict[int, Optional[object]] = {}
        self.types: Dict[str, str] = {}
        self.kept = 0
        self.untyped = 0

    def topic(self, channel: Optional[Channel], schema: Optional[Schema]) -> Optional[object]:
        """Return the writer's handle (True in the dry run) for a channel, None if untypeable."""
        if channel is None or schema is None or channel.message_encoding != MESSAGE_ENCODING \
                or schema.encoding != SCHEMA_ENCODING:
            return None
        try:
            definition = schema.data.decode('utf-8')
            split_type_name(schema.name)
        except (UnicodeDecodeError, ValueError):
            return None
        if self.types.setdefault(channel.topic, schema.name) != schema.name:
            return None   # a second type on one topic: rosbag2 cannot hold it
        if self.writer is None:
            return True
        return self.writer.add_topic(channel.topic, schema.name,
                                     channel.metadata.get(QOS_KEY) or None,
                                     definition=definition,
                                     type_hash=channel.metadata.get(TYPE_HASH_KEY, ''))

    def message(self, message: Message, channel: Optional[Channel],
                schema: Optional[Schema]) -> None:
        if message.channel_id not in self.handles:
            self.handles[message.channel_id] = self.topic(channel, schema)
        handle = self.handles[message.channel_id]
        if handle is None:
            self.untyped += 1
            return
        if self.writer is not None:
            self.writer.write(handle, message.data, message.log_time, message.publish_time)
        self.kept += 1

    def metadata(self, record: Metadata) -> None:
        if record.name != ROSBAG2_METADATA_NAME and self.writer is not None:
            self.writer.add_metadata(record.name, record.metadata)


@dataclass
class _Scan:
    """The result of one pass over a file."""

    kept: int = 0
    untyped: int = 0
    lost: List[LostData] = field(default_factory=list)
    complete: bool = False      # intact summary, every chunk read, nothing lost
    expected: Optional[int] = None
    channels: int = 0


class _Scanner:
    """One sequential pass over an MCAP file that survives damage (see the module docstring)."""

    def __init__(self, source: Path, f, sink: _Sink) -> None:
        self.source, self.f, self.sink = source, f, sink
        self.size = os.fstat(f.fileno()).st_size
        self.schemas: Dict[int, Schema] = {}
        self.channels: Dict[int, Channel] = {}
        self.lost: List[LostData] = []
        self.pending: Optional[LostData] = None   # a lost chunk whose message indexes follow
        self.good_spans: List[Tuple[int, int, int]] = []   # (offset, start, end) of read chunks
        self.summary = None
        self.indexed: Dict[int, ChunkIndex] = {}
        self.offsets: List[int] = []
        self.visited: set = set()   # chunk offsets read or counted as lost

    def header(self) -> int:
        """Check the magic bytes and profile; return the offset of the record after the header."""
        self.f.seek(0)
        head = self.f.read(len(MCAP_MAGIC))
        if head != MCAP_MAGIC:
            what = 'is empty' if not head else 'is not an MCAP file (bad magic bytes)'
            raise BagError(self.source, f'{what}; nothing to recover')
        try:
            opcode, body = read_record_at(self.f, len(MCAP_MAGIC), self.size)
            if opcode != Opcode.HEADER:
                raise McapDamage('the first record is not a header')
            header = parse_record(opcode, body)
        except McapDamage as err:
            raise BagError(self.source, f'has no readable MCAP header ({err}), so it cannot be '
                           'told apart from a foreign file; nothing recovered') from None
        if header.profile != PROFILE:
            raise BagError(self.source, f'MCAP profile is {header.profile!r}, not {PROFILE!r}: '
                           'not a rosbag2 bag; nothing to recover')
        return len(MCAP_MAGIC) + RECORD_PREFIX + len(body)

    def run(self) -> _Scan:
        pos = self.header()
        limit = self.size
        try:
            _, self.summary, limit = read_summary(self.f, self.size)
        except McapDamage:
            self.summary, limit = None, self.size
        if self.summary is not None:
            self.indexed = {i.chunk_start_offset: i for i in self.summary.chunk_indexes}
            self.offsets = sorted(self.indexed)
        clean_end = False
        while pos < limit:
            try:
                opcode, body = read_record_at(self.f, pos, limit)
            except McapDamage as err:
                pos = self._damaged(pos, limit, str(err))
                if pos is None:
                    break
                continue
            end = pos + RECORD_PREFIX + len(body)
            if opcode == Opcode.DATA_END:
                clean_end = True
                break
            if opcode in _SUMMARY_OPCODES:
                break   # the summary section of a file whose footer was lost
            if opcode == Opcode.HEADER or opcode not in _KNOWN:
                pos = self._damaged(pos, limit, f'an unexpected record (opcode 0x{opcode:02x})')
                if pos is None:
                    break
                continue
            self._record(pos, opcode, body)
            pos = end
        self.pending = None
        self._fill_spans()
        for index in self.indexed.values():   # chunks of the index the scan never reached
            if index.chunk_start_offset not in self.visited:
                self.lost.append(self._lost_from_index(index, 'not reached by the scan'))
        self._register_remaining()
        expected = None
        stats = self.summary.statistics if self.summary is not None else None
        if stats is not None:
            expected = stats.message_count
        complete = (stats is not None and clean_end and not self.lost
                    and not self.sink.untyped and self.sink.kept == expected)
        self.lost.sort(key=lambda item: item.offset)
        return _Scan(kept=self.sink.kept, untyped=self.sink.untyped, lost=self.lost,
                     complete=complete, expected=expected, channels=len(self.channels))

    # -- records ---------------------------------------------------------------------------------

    def _record(self, pos: int, opcode: int, body: bytes) -> None:
        if opcode == Opcode.CHUNK:
            self._chunk(pos, body)
            return
        if opcode == Opcode.MESSAGE_INDEX:
            self._message_index(body)
            return
        if opcode not in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE, Opcode.METADATA):
            return   # attachments and unknown-but-framed records are not copied
        self.pending = None
        try:
            record = parse_record(opcode, body)
        except McapDamage as err:
            self.lost.append(LostData(pos, str(err), messages=1 if opcode == Opcode.MESSAGE
                                      else 0))
            return
        if isinstance(record, Metadata):
            self.sink.metadata(record)
        else:
            self._inner(record)

    def _inner(self, record) -> None:
        if isinstance(record, Schema):
            self.schemas.setdefault(record.id, record)
        elif isinstance(record, Channel):
            self.channels.setdefault(record.id, record)
        elif isinstance(record, Message):
            channel = self._channel(record.channel_id)
            schema = self._schema(channel.schema_id) if channel is not None else None
            self.sink.message(record, channel, schema)

    def _channel(self, cid: int) -> Optional[Channel]:
        channel = self.channels.get(cid)
        if channel is None and self.summary is not None:
            channel = self.summary.channels.get(cid)
        return channel

    def _schema(self, sid: int) -> Optional[Schema]:
        schema = self.schemas.get(sid)
        if schema is None and self.summary is not None:
            schema = self.summary.schemas.get(sid)
        return schema

    def _chunk(self, pos: int, body: bytes) -> None:
        self.visited.add(pos)
        index = self.indexed.get(pos)
        chunk = None
        try:
            chunk = parse_record(Opcode.CHUNK, body)
            records = chunk_records(chunk)
        except McapDamage as err:
            if index is not None:
                self.lost.append(self._lost_from_index(index, f'corrupt chunk: {err}'))
                self.pending = None
            else:
                lost = LostData(pos, f'corrupt chunk: {err}')
                if chunk is not None:
                    lost.start_ns, lost.end_ns = chunk.message_start_time, chunk.message_end_time
                self.lost.append(lost)
                self.pending = lost   # its message indexes, if they follow, give the count
            return
        self.pending = None
        for record in records:
            self._inner(record)
        self.good_spans.append((pos, chunk.message_start_time, chunk.message_end_time))

    def _message_index(self, body: bytes) -> None:
        lost = self.pending
        if lost is None:
            return
        try:
            index = parse_record(Opcode.MESSAGE_INDEX, body)
        except McapDamage:
            return
        if not isinstance(index, MessageIndex) or not index.records:
            return
        times = [t for t, _ in index.records]
        if lost.messages is None:   # the first index of this chunk: its times replace the header's
            lost.messages, lost.start_ns, lost.end_ns = 0, min(times), max(times)
        lost.messages += len(index.records)
        lost.start_ns, lost.end_ns = min(lost.start_ns, min(times)), max(lost.end_ns, max(times))

    # -- damage ----------------------------------------------------------------------------------

    def _lost_from_index(self, index: ChunkIndex, reason: str) -> LostData:
        """Describe a lost chunk of the summary's index: its span, its count from its indexes."""
        self.visited.add(index.chunk_start_offset)
        count: Optional[int] = 0
        for offset in index.message_index_offsets.values():
            try:
                opcode, body = read_record_at(self.f, offset, self.size)
                record = parse_record(opcode, body)
            except McapDamage:
                count = None
                break
            if not isinstance(record, MessageIndex):
                count = None
                break
            count += len(record.records)
        if not index.message_index_offsets:
            count = None
        return LostData(index.chunk_start_offset, reason, count, index.message_start_time,
                        index.message_end_time)

    def _damaged(self, pos: int, limit: int, reason: str) -> Optional[int]:
        """Account for unreadable bytes at ``pos``; return where the scan goes on (None: stop).

        The scan resumes at the first record of the run of readable records that ends exactly
        where the next chunk starts (the next one of the summary's index, else the next bytes
        that frame a chunk record), or at the data's end: so the message indexes, schemas,
        channels and metadata between a damaged chunk and the next one are still read.
        """
        self.pending = None
        nxt = self._next_chunk(pos, limit)
        stop = nxt if nxt is not None else limit
        resume = self._run_start(pos, stop)
        self.f.seek(pos)
        prefix = self.f.read(RECORD_PREFIX + 16)
        opcode = prefix[0] if prefix else None
        if self.offsets:
            inside = [self.indexed[o] for o in self.offsets
                      if pos <= o < resume and o not in self.visited]
            for index in inside:
                self.lost.append(self._lost_from_index(index, reason))
        elif opcode == Opcode.CHUNK or opcode == Opcode.MESSAGE or opcode not in _KNOWN:
            lost = LostData(pos, f'{reason} ({resume - pos} bytes skipped)',
                            messages=1 if opcode == Opcode.MESSAGE else None)
            if opcode == Opcode.CHUNK and len(prefix) == RECORD_PREFIX + 16:
                start, end = struct.unpack_from('<QQ', prefix, RECORD_PREFIX)
                if start <= end:
                    lost.start_ns, lost.end_ns = start, end
            self.lost.append(lost)
            if opcode != Opcode.MESSAGE:
                self.pending = lost   # the message indexes the scan reads next count it
        # else: a damaged index, metadata, schema or channel record: no message in it
        return resume if resume < limit else None

    def _next_chunk(self, pos: int, limit: int) -> Optional[int]:
        """Return the offset of the next chunk record after ``pos`` (None if there is none)."""
        if self.offsets:
            i = bisect.bisect_right(self.offsets, pos)
            return self.offsets[i] if i < len(self.offsets) else None
        if limit - pos < 2 * RECORD_PREFIX:
            return None
        with mmap.mmap(self.f.fileno(), 0, access=mmap.ACCESS_READ) as data:
            at = pos
            while True:
                at = data.find(b'\x06', at + 1, limit)
                if at < 0:
                    return None
                if _plausible_chunk(data, at, limit):
                    return at

    def _run_start(self, pos: int, stop: int) -> int:
        """Return the first offset in (pos, stop] from which readable records end at ``stop``."""
        if stop - pos <= RECORD_PREFIX:
            return stop
        with mmap.mmap(self.f.fileno(), 0, access=mmap.ACCESS_READ) as data:
            first = max(pos + 1, stop - _RUN_WINDOW)
            for at in range(first, stop - RECORD_PREFIX + 1):
                if data[at] in _RUN_OPCODES and _runs_to(data, at, stop):
                    return at
        return stop

    def _fill_spans(self) -> None:
        """Give a lost stretch of unknown span the gap between the readable chunks around it."""
        spans = sorted(self.good_spans)
        offsets = [s[0] for s in spans]
        for lost in self.lost:
            if lost.start_ns is not None:
                continue
            i = bisect.bisect_left(offsets, lost.offset)
            before = spans[i - 1][2] if i > 0 else None
            after = spans[i][1] if i < len(spans) else None
            if before is not None or after is not None:
                lost.start_ns = before if before is not None else after
                lost.end_ns = after if after is not None else before
                lost.between = True

    def _register_remaining(self) -> None:
        """Add the typed channels no surviving message used, so their topics stay in the bag."""
        known = dict(self.summary.channels) if self.summary is not None else {}
        known.update(self.channels)
        for cid in sorted(known):
            if cid not in self.sink.handles:
                channel = known[cid]
                self.sink.handles[cid] = self.sink.topic(channel, self._schema(channel.schema_id))


_KNOWN = frozenset(int(op) for op in Opcode)
# Records that lie between chunks (and, in unchunked files, messages): a run of them ending where
# the next chunk starts is where a scan resumes after damage; searched in the last _RUN_WINDOW
# bytes before that chunk.
_RUN_OPCODES = frozenset({Opcode.MESSAGE_INDEX, Opcode.SCHEMA, Opcode.CHANNEL, Opcode.METADATA,
                          Opcode.MESSAGE})
_RUN_WINDOW = 1 << 20


def _runs_to(data, at: int, stop: int) -> bool:
    """Whether readable records of `_RUN_OPCODES` follow each other from ``at`` to ``stop``."""
    while at < stop:
        if at + RECORD_PREFIX > stop:
            return False
        opcode, length = struct.unpack_from('<BQ', data, at)
        end = at + RECORD_PREFIX + length
        if opcode not in _RUN_OPCODES or end > stop:
            return False
        try:
            parse_record(opcode, bytes(data[at + RECORD_PREFIX:end]))
        except McapDamage:
            return False
        at = end
    return True


def _plausible_chunk(data, at: int, limit: int) -> bool:
    """Whether the bytes at ``at`` frame a chunk record exactly (checked before decoding)."""
    if at + RECORD_PREFIX + _CHUNK_FIXED > limit:
        return False
    length = struct.unpack_from('<Q', data, at + 1)[0]
    if length < _CHUNK_FIXED or at + RECORD_PREFIX + length > limit:
        return False
    body = at + RECORD_PREFIX
    start, end, _, _, name_length = struct.unpack_from('<QQQII', data, body)
    if start > end or name_length not in (0, 3, 4):
        return False
    name = bytes(data[body + 32:body + 32 + name_length])
    if name not in (b'', b'lz4', b'zstd'):
        return False
    data_length = struct.unpack_from('<Q', data, body + 32 + name_length)[0]
    return _CHUNK_FIXED + name_length + data_length == length


def _scan(source: Path, sink: _Sink) -> _Scan:
    try:
        with open(source, 'rb') as f:
            return _Scanner(source, f, sink).run()
    except BagWriteError:
        raise
    except OSError as err:
        if isinstance(err, BagError):
            raise
        raise BagError(source, f'cannot be read: {err.strerror or err}') from None


# -- writing -------------------------------------------------------------------------------------

def _metadata_is_current(bag_dir: Path, scan: _Scan) -> bool:
    try:
        with BagReader(bag_dir) as reader:
            return (reader.metadata is not None
                    and reader.metadata.get('message_count') == scan.expected)
    except BagError:
        return False


def _write_metadata_only(source: Path, bag_dir: Path) -> None:
    """Write ``metadata.yaml`` for a complete MCAP, from its summary."""
    with open(source, 'rb') as f:
        _, summary, _ = read_summary(f, os.fstat(f.fileno()).st_size)
    topics = []
    for cid, channel in sorted(summary.channels.items()):
        schema = summary.schemas.get(channel.schema_id)
        topics.append(TopicHandle(channel.topic, schema.name if schema else '', cid,
                                  channel.metadata.get(QOS_KEY, ''),
                                  channel.metadata.get(TYPE_HASH_KEY, '')))
    stats = summary.statistics
    info = metadata_dict(source.name, topics, dict(stats.channel_message_counts),
                         stats.message_start_time, stats.message_end_time)
    try:
        write_metadata_yaml(bag_dir, info)
    except OSError as err:
        raise BagError(bag_dir, f'{METADATA_FILE} cannot be written ({err.strerror or err}); '
                       'nothing was changed') from None


def _write_failure(err: BaseException) -> str:
    """Return the cause of a failed write, for a one-line message."""
    cause = getattr(err, 'cause', None)
    if isinstance(cause, OSError):
        return cause.strerror or str(cause)
    if isinstance(err, BagError):
        return str(err.problem).split(';')[0]
    return getattr(err, 'strerror', None) or str(err)


def _rebuild(source: Path, parent: Path, name: str) -> Tuple[Path, Path, _Scan]:
    """Copy what reads of ``source`` into ``<tmp>/<name>`` under ``parent``.

    Returns ``(temporary root, bag directory inside it, scan)``; the caller moves the bag and
    removes the root. Raises BagError (nothing left behind) if it cannot be written.
    """
    try:
        tmp_root = Path(tempfile.mkdtemp(prefix='.recover-', dir=parent))
    except OSError as err:
        raise BagError(source, f'the recovered bag cannot be written in {parent} '
                       f'({err.strerror or err}); the original is untouched') from None
    try:
        with BagWriter(tmp_root / name) as writer:
            scan = _scan(source, _Sink(writer))
        return tmp_root, tmp_root / name, scan
    except OSError as err:   # BagWriteError, BagError of the writer, or a raw OSError
        shutil.rmtree(tmp_root, ignore_errors=True)
        raise BagError(source, f'the recovered bag cannot be written ({_write_failure(err)}); '
                       'the original is untouched') from None
    except BaseException:
        shutil.rmtree(tmp_root, ignore_errors=True)
        raise


def _claim(original: Path) -> Tuple[Path, bool]:
    """Keep ``original`` under a name no other file has: ``<name>.damaged``, ``.damaged.2``, ...

    Returns ``(that name, linked)``: a hard link when the file system has them (the original
    keeps its name until the rebuilt file replaces it), else the original renamed.
    """
    base = original.with_name(original.name + DAMAGED_SUFFIX)
    for n in range(1, 10_000):
        candidate = base if n == 1 else base.with_name(f'{base.name}.{n}')
        try:
            os.link(original, candidate)
            return candidate, True
        except FileExistsError:
            continue
        except OSError as err:
            if err.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.EXDEV, errno.EMLINK):
                raise
            if candidate.exists():
                continue
            os.rename(original, candidate)
            return candidate, False
    raise BagError(original, f'has too many {DAMAGED_SUFFIX} copies beside it')


def _put_in_place(source: Path, bag_dir: Optional[Path], tmp_bag: Path) -> Path:
    """Replace ``source`` by the rebuilt MCAP (and metadata.yaml); return the kept original."""
    rebuilt = source.with_name(bag_file_name(tmp_bag)) if bag_dir is not None else source
    try:
        damaged, linked = _claim(source)
    except OSError as err:
        raise BagError(source, f'cannot be kept aside ({err.strerror or err}); the original '
                       'is untouched') from None
    try:
        os.replace(tmp_bag / bag_file_name(tmp_bag), rebuilt)
    except OSError as err:
        if linked:
            damaged.unlink()
        else:
            os.rename(damaged, source)
        raise BagError(source, f'the recovered file cannot be put in place '
                       f'({err.strerror or err}); the original is untouched') from None
    if linked and rebuilt != source:
        source.unlink()
    if bag_dir is not None:
        try:
            os.replace(tmp_bag / METADATA_FILE, bag_dir / METADATA_FILE)
        except OSError as err:
            raise BagError(bag_dir, f'{METADATA_FILE} cannot be put in place '
                           f'({err.strerror or err}); run recover again') from None
    return damaged


def recover_bag(path: Union[str, Path], out: Union[str, Path, None] = None) -> Recovery:
    """Rebuild a complete, readable bag from an unfinished or damaged one; say what was lost.

    Parameters
    ----------
    path : str or Path
        A bag directory, or one ``.mcap`` file.
    out : str or Path, optional
        A new bag directory to write (refused if it exists). By default the bag is repaired in
        place: the original file is kept as ``<name>.mcap.damaged`` (or ``.damaged.N``), the
        rebuilt file takes its place, and ``metadata.yaml`` is written (for a bag directory). A
        bag that is complete and reads cleanly is left untouched; a complete MCAP with a
        missing or stale ``metadata.yaml`` only gets a new ``metadata.yaml``.

    Returns
    -------
    Recovery
        The result and what was lost (:meth:`Recovery.lines` formats it).

    Raises
    ------
    BagError
        If the path is missing, is not a rosbag2 MCAP, holds nothing readable, the output
        exists, or the result cannot be written (the original is then untouched and nothing is
        left behind).
    """
    path = Path(path)
    source, bag_dir = _source(path)
    if out is not None:
        out = Path(out)
        if out.exists() or out.is_symlink():
            raise BagError(out, 'already exists; refusing to overwrite it')
    scan = _scan(source, _Sink())
    if scan.kept == 0 and scan.untyped:
        raise BagError(source, f'its {scan.untyped} readable messages cannot be typed: the '
                       'schema and channel records were in the lost part '
                       f'({scan.lost[0].reason if scan.lost else "not found"}); '
                       'nothing recovered')
    if scan.kept == 0 and scan.channels == 0 and scan.lost:
        raise BagError(source, 'holds no readable channel or message after its header '
                       f'({scan.lost[0].reason}); nothing to recover')
    if out is not None:
        return _recover_to(source, out)
    target = bag_dir if bag_dir is not None else source
    if scan.complete:
        if bag_dir is None or _metadata_is_current(bag_dir, scan):
            return Recovery(source, target, 'untouched', scan.kept, expected=scan.expected)
        _write_metadata_only(source, bag_dir)
        return Recovery(source, target, 'metadata', scan.kept, expected=scan.expected)
    parent = bag_dir if bag_dir is not None else source.parent
    name = bag_dir.name if bag_dir is not None else source.stem
    tmp_root, tmp_bag, scan = _rebuild(source, parent, name)
    try:
        damaged = _put_in_place(source, bag_dir, tmp_bag)
    finally:
        shutil.rmtree(tmp_root, ignore_errors=True)
    return Recovery(source, target, 'rebuilt', scan.kept, scan.lost, scan.untyped,
                    scan.expected, damaged)


def _recover_to(source: Path, out: Path) -> Recovery:
    created: List[Path] = []
    parent = out.parent
    while not parent.exists():
        created.append(parent)
        parent = parent.parent
    try:
        for directory in reversed(created):
            directory.mkdir()
    except OSError as err:
        _remove_dirs(created)
        raise BagError(out, f'cannot be created: {err.strerror or err}') from None
    try:
        tmp_root, tmp_bag, scan = _rebuild(source, out.parent, out.name)
    except BaseException:
        _remove_dirs(created)
        raise
    try:
        if out.exists():
            raise BagError(out, 'appeared while recovering; refusing to overwrite it')
        os.rename(tmp_bag, out)
    finally:
        shutil.rmtree(tmp_root, ignore_errors=True)
    return Recovery(source, out, 'rebuilt', scan.kept, scan.lost, scan.untyped, scan.expected)


def _remove_dirs(created: List[Path]) -> None:
    for directory in created:   # deepest first
        try:
            directory.rmdir()
        except OSError:
            pass


def recover(path: Union[str, Path], out: Union[str, Path, None] = None) -> Path:
    """Rebuild a complete, readable bag (see :func:`recover_bag`); return its path.

    What was lost (and where the original was kept) is logged as warnings on the
    ``drill_twin.bag.recover`` logger -- with no logging configured, Python prints them on
    stderr -- and a clean result at info level.

    Raises
    ------
    BagError
        As :func:`recover_bag`.
    """
    result = recover_bag(path, out)
    lossy = bool(result.lost or result.untyped)
    for line in result.lines():
        (_log.warning if lossy else _log.info)(line)
    return result.bag
