"""One pass over an MCAP file that survives damage: what ``bag recover`` reads.

See :mod:`drill_twin.bag.recover` for what it repairs.

`Scanner` walks the records in file order and hands what reads to a `Sink` (the writer of the
rebuilt bag, or nothing in the dry run); `_Types` keeps the Schema and Channel records that type
the messages; `_Damage` accounts for what does not read (`LostData`: where, how many messages,
which span) and says where the scan goes on.
"""
import bisect
import mmap
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple

from mcap.opcode import Opcode
from mcap.records import Channel, ChunkIndex, Message, MessageIndex, Metadata, Schema

from ..errors import BagError
from .constants import (MCAP_MAGIC, MESSAGE_ENCODING, PROFILE, QOS_KEY, ROSBAG2_METADATA_NAME,
                        SCHEMA_ENCODING, TYPE_HASH_KEY)
from .reader import (RECORD_PREFIX, McapDamage, chunk_records, format_span, parse_record,
                     read_record_at, read_summary)
from .schema import split_type_name

__all__ = ['LostData', 'Sink', 'ScanResult', 'Scanner']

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

    A span from a chunk's header alone starts no earlier than the end of the readable chunk
    before it: the header's start is its earliest message, and one message logged late with an
    early time (a command stamped 0, a latched topic) would stretch it back to the start of the
    recording, as if the kept messages were lost too.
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


class Sink:
    """Where the scan puts what it reads: nowhere (the dry run) or a BagWriter (``writer``).

    Both runs take the same decisions (which channels can be typed), so the dry run's counts
    are those of the copy.
    """

    def __init__(self, writer=None) -> None:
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
        """Copy a message whose channel can be typed; count it as kept or untyped."""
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
        """Copy a Metadata record (not the rosbag2 one: the writer writes its own)."""
        if record.name != ROSBAG2_METADATA_NAME and self.writer is not None:
            self.writer.add_metadata(record.name, record.metadata)


@dataclass
class ScanResult:
    """The result of one pass over a file."""

    kept: int = 0
    untyped: int = 0
    lost: List[LostData] = field(default_factory=list)
    complete: bool = False      # intact summary, every chunk read, nothing lost
    expected: Optional[int] = None
    channels: int = 0


class _Types:
    """The Schema and Channel records met so far; the intact summary's as a fallback."""

    def __init__(self, summary) -> None:
        self.summary = summary
        self.schemas: Dict[int, Schema] = {}
        self.channels: Dict[int, Channel] = {}

    def keep(self, record) -> None:
        """Keep a Schema or Channel record (the first of an id wins)."""
        if isinstance(record, Schema):
            self.schemas.setdefault(record.id, record)
        elif isinstance(record, Channel):
            self.channels.setdefault(record.id, record)

    def channel(self, cid: int) -> Optional[Channel]:
        """Return the Channel record of id `cid` (None if lost)."""
        channel = self.channels.get(cid)
        if channel is None and self.summary is not None:
            channel = self.summary.channels.get(cid)
        return channel

    def schema(self, sid: int) -> Optional[Schema]:
        """Return the Schema record of id `sid` (None if lost)."""
        schema = self.schemas.get(sid)
        if schema is None and self.summary is not None:
            schema = self.summary.schemas.get(sid)
        return schema

    def known_channels(self) -> Dict[int, Channel]:
        """Every Channel record, the summary's and the scan's."""
        known = dict(self.summary.channels) if self.summary is not None else {}
        known.update(self.channels)
        return known


class _Damage:
    """What does not read: the lost stretches, their counts and spans, and where to go on.

    Parameters
    ----------
    f : file
        The MCAP, opened for reading.
    size : int
        Its size [bytes].
    indexed : dict
        Chunk offset -> ChunkIndex of the intact summary (empty without one).
    """

    def __init__(self, f, size: int, indexed: Dict[int, ChunkIndex]) -> None:
        self.f, self.size, self.indexed = f, size, indexed
        self.offsets = sorted(indexed)
        self.lost: List[LostData] = []
        self.pending: Optional[LostData] = None   # a lost chunk whose message indexes follow
        self.good_spans: List[Tuple[int, int, int]] = []   # (offset, start, end) of read chunks
        self.visited: set = set()   # chunk offsets read or counted as lost
        self._header_spans: set = set()   # offsets of lost chunks spanned by their header alone

    def record(self, pos: int, reason: str, messages: Optional[int]) -> None:
        """Count a record outside chunks that does not parse."""
        self.lost.append(LostData(pos, reason, messages=messages))

    def good_chunk(self, pos: int, start_ns: int, end_ns: int) -> None:
        """Note a chunk that read, and its log-time span [ns]."""
        self.pending = None
        self.good_spans.append((pos, start_ns, end_ns))

    def corrupt_chunk(self, pos: int, chunk, reason: str) -> None:
        """Count a chunk whose records do not read (`chunk`: its parsed header, or None)."""
        index = self.indexed.get(pos)
        if index is not None:
            self.lost.append(self.from_index(index, reason))
            self.pending = None
            return
        lost = LostData(pos, reason)
        if chunk is not None:
            lost.start_ns, lost.end_ns = chunk.message_start_time, chunk.message_end_time
            self._header_spans.add(pos)
        self.lost.append(lost)
        self.pending = lost   # its message indexes, if they follow, give the count

    def message_index(self, body: bytes) -> None:
        """Count (and time) the lost chunk just before this MessageIndex record."""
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
            self._header_spans.discard(lost.offset)
        lost.messages += len(index.records)
        lost.start_ns, lost.end_ns = min(lost.start_ns, min(times)), max(lost.end_ns, max(times))

    def from_index(self, index: ChunkIndex, reason: str) -> 'LostData':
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

    def damaged(self, pos: int, limit: int, reason: str) -> Optional[int]:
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
                self.lost.append(self.from_index(index, reason))
        elif opcode == Opcode.CHUNK or opcode == Opcode.MESSAGE or opcode not in _KNOWN:
            lost = LostData(pos, f'{reason} ({resume - pos} bytes skipped)',
                            messages=1 if opcode == Opcode.MESSAGE else None)
            if opcode == Opcode.CHUNK and len(prefix) == RECORD_PREFIX + 16:
                start, end = struct.unpack_from('<QQ', prefix, RECORD_PREFIX)
                if start <= end:
                    lost.start_ns, lost.end_ns = start, end
                    self._header_spans.add(pos)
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

    def finish(self) -> List['LostData']:
        """Complete the spans and add the indexed chunks never reached; the lost, in file order."""
        self.pending = None
        self._fill_spans()
        for index in self.indexed.values():   # chunks of the index the scan never reached
            if index.chunk_start_offset not in self.visited:
                self.lost.append(self.from_index(index, 'not reached by the scan'))
        self.lost.sort(key=lambda item: item.offset)
        return self.lost

    def _fill_spans(self) -> None:
        """Give a lost stretch of unknown span the gap between the readable chunks around it.

        A span from a chunk's header starts no earlier than the readable chunk before it ends
        (`LostData`).
        """
        spans = sorted(self.good_spans)
        offsets = [s[0] for s in spans]
        for lost in self.lost:
            i = bisect.bisect_left(offsets, lost.offset)
            before = spans[i - 1][2] if i > 0 else None
            if lost.start_ns is not None:
                if (lost.offset in self._header_spans and before is not None
                        and lost.start_ns < before <= lost.end_ns):
                    lost.start_ns = before
                continue
            after = spans[i][1] if i < len(spans) else None
            if before is not None or after is not None:
                lost.start_ns = before if before is not None else after
                lost.end_ns = after if after is not None else before
                lost.between = True


class Scanner:
    """One sequential pass over an MCAP file that survives damage (see the module docstring).

    Parameters
    ----------
    source : Path
        The file (for messages).
    f : file
        It, opened for reading.
    sink : Sink
        Where what reads goes.
    """

    def __init__(self, source: Path, f, sink: Sink) -> None:
        self.source, self.f, self.sink = source, f, sink
        self.size = os.fstat(f.fileno()).st_size
        self.types = _Types(None)
        self.damage = _Damage(f, self.size, {})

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

    def _summary(self) -> int:
        """Read the summary if intact; return where the data section ends (the scan's limit)."""
        try:
            _, summary, limit = read_summary(self.f, self.size)
        except McapDamage:
            summary, limit = None, self.size
        self.types = _Types(summary)
        if summary is not None:
            self.damage = _Damage(self.f, self.size,
                                  {i.chunk_start_offset: i for i in summary.chunk_indexes})
        return limit

    def _records(self, pos: int, limit: int) -> bool:
        """Scan from ``pos`` to ``limit``; return True if the data section ended cleanly."""
        while pos < limit:
            try:
                opcode, body = read_record_at(self.f, pos, limit)
            except McapDamage as err:
                pos = self.damage.damaged(pos, limit, str(err))
                if pos is None:
                    return False
                continue
            end = pos + RECORD_PREFIX + len(body)
            if opcode == Opcode.DATA_END:
                return True
            if opcode in _SUMMARY_OPCODES:
                return False   # the summary section of a file whose footer was lost
            if opcode == Opcode.HEADER or opcode not in _KNOWN:
                pos = self.damage.damaged(pos, limit,
                                          f'an unexpected record (opcode 0x{opcode:02x})')
                if pos is None:
                    return False
                continue
            self._record(pos, opcode, body)
            pos = end
        return False

    def run(self) -> ScanResult:
        """Scan the file once; what was kept, lost and expected."""
        pos = self.header()
        limit = self._summary()
        clean_end = self._records(pos, limit)
        lost = self.damage.finish()
        self._register_remaining()
        summary = self.types.summary
        stats = summary.statistics if summary is not None else None
        expected = stats.message_count if stats is not None else None
        complete = (stats is not None and clean_end and not lost
                    and not self.sink.untyped and self.sink.kept == expected)
        return ScanResult(kept=self.sink.kept, untyped=self.sink.untyped, lost=lost,
                          complete=complete, expected=expected,
                          channels=len(self.types.channels))

    # -- records ---------------------------------------------------------------------------------

    def _record(self, pos: int, opcode: int, body: bytes) -> None:
        if opcode == Opcode.CHUNK:
            self._chunk(pos, body)
            return
        if opcode == Opcode.MESSAGE_INDEX:
            self.damage.message_index(body)
            return
        if opcode not in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE, Opcode.METADATA):
            return   # attachments and unknown-but-framed records are not copied
        self.damage.pending = None
        try:
            record = parse_record(opcode, body)
        except McapDamage as err:
            self.damage.record(pos, str(err), 1 if opcode == Opcode.MESSAGE else 0)
            return
        if isinstance(record, Metadata):
            self.sink.metadata(record)
        else:
            self._inner(record)

    def _inner(self, record) -> None:
        if isinstance(record, Message):
            channel = self.types.channel(record.channel_id)
            schema = self.types.schema(channel.schema_id) if channel is not None else None
            self.sink.message(record, channel, schema)
        else:
            self.types.keep(record)

    def _chunk(self, pos: int, body: bytes) -> None:
        self.damage.visited.add(pos)
        chunk = None
        try:
            chunk = parse_record(Opcode.CHUNK, body)
            records = chunk_records(chunk)
        except McapDamage as err:
            self.damage.corrupt_chunk(pos, chunk, f'corrupt chunk: {err}')
            return
        self.damage.pending = None
        for record in records:
            self._inner(record)
        self.damage.good_chunk(pos, chunk.message_start_time, chunk.message_end_time)

    def _register_remaining(self) -> None:
        """Add the typed channels no surviving message used, so their topics stay in the bag."""
        known = self.types.known_channels()
        for cid in sorted(known):
            if cid not in self.sink.handles:
                channel = known[cid]
                self.sink.handles[cid] = self.sink.topic(channel,
                                                         self.types.schema(channel.schema_id))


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
