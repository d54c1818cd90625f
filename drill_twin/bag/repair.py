"""Repairing an MCAP whose writing failed: cut it at its last complete record and finish it.

The writer's half of the repair code (``bag recover``, :mod:`drill_twin.bag.recover`, rebuilds
any damaged bag; this finishes the writer's own file in place when the disk refuses data, without
rewriting it). :func:`finish_failed` is what :class:`~drill_twin.bag.writer.BagWriter` calls after
a failed write; it reads the writer's bookkeeping through a small interface -- ``directory``,
``path``, ``message_count``, ``metadata()``, ``_schema_records``, ``_channel_records`` and
``_adopt(layout)`` -- so that this module does not import the writer.
"""
import errno
import os
import struct
import zlib
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Channel, Chunk, ChunkIndex, DataEnd, Footer, Message, MessageIndex,
                          Metadata, MetadataIndex, Schema, Statistics, SummaryOffset)

from .constants import (MCAP_MAGIC, METADATA_FILE, ROSBAG2_METADATA_KEY, ROSBAG2_METADATA_NAME)
from .metadata import dump_yaml, write_metadata_yaml
from .reader import (FOOTER_RECORD_SIZE, RECORD_PREFIX, McapDamage, chunk_records, format_span,
                     parse_record, read_record_at)

__all__ = ['Layout', 'finish_failed', 'written_layout', 'finish_layout', 'append_summary']


def finish_failed(writer, cause: OSError) -> str:
    """Finish the bag of `writer` with what reached the file after ``cause``; say what was kept.

    The mcap writer's state is abandoned (it counts data that never reached the disk): the file
    (closed by the caller) is cut at its last complete record and finished here
    (:func:`finish_layout`). Returns the problem text of the error the writer raises.
    """
    attempted = writer.message_count
    reason = cause.strerror or str(cause)
    hint = f'run `drill-twin bag recover {writer.directory}` once there is space'
    try:
        with open(writer.path, 'r+b', buffering=0) as f:
            layout = written_layout(f)
            outcome = finish_layout(f, layout, writer)
    except (OSError, McapDamage) as err:
        layout, outcome = None, f'{writer.path.name} could not be finished ' \
            f'({getattr(err, "strerror", None) or err}): {hint}'
    kept = writer.message_count if layout is not None else 0
    start, end = layout.span() if layout is not None else (None, None)
    what = f'{kept} of the {attempted} messages'
    if start is not None:
        what += f' ({format_span(start, end)})'
    message = f'cannot be written ({reason}); '
    if outcome is None:
        message += f'finished with the first {what}'
    elif outcome == METADATA_FILE:
        message += (f'{writer.path.name} is finished with the first {what}, but '
                    f'{METADATA_FILE} cannot be written: {hint}')
    else:
        message += f'{what} are in complete chunks, but {outcome}'
    return message


@dataclass
class Layout:
    """The complete records at the start of an MCAP the writer could not finish."""

    end: int                                   # offset where the complete records end
    chunk_indexes: List[ChunkIndex] = field(default_factory=list)
    chunk_counts: List[Dict[int, int]] = field(default_factory=list)   # per chunk: channel -> n
    metadata_indexes: List[MetadataIndex] = field(default_factory=list)

    @property
    def counts(self) -> Dict[int, int]:
        """Messages per channel id."""
        total: Dict[int, int] = {}
        for counts in self.chunk_counts:
            for cid, n in counts.items():
                total[cid] = total.get(cid, 0) + n
        return total

    def span(self) -> Tuple[Optional[int], Optional[int]]:
        """Smallest and largest log time [ns] of the messages (None, None if there are none)."""
        used = [i for i, c in zip(self.chunk_indexes, self.chunk_counts) if any(c.values())]
        if not used:
            return None, None
        return (min(i.message_start_time for i in used), max(i.message_end_time for i in used))

    def drop_last_chunks(self, size: int) -> bool:
        """Forget trailing chunks until at least ``size`` bytes are freed; False if none left."""
        if not self.chunk_indexes:
            return False
        freed = 0
        while self.chunk_indexes and freed < size:
            index = self.chunk_indexes.pop()
            self.chunk_counts.pop()
            freed += self.end - index.chunk_start_offset
            self.end = index.chunk_start_offset
        self.metadata_indexes = [m for m in self.metadata_indexes if m.offset < self.end]
        return True


def written_layout(f) -> Layout:
    """Index the complete records of an MCAP this module wrote, up to where writing failed.

    Reads only record headers, chunk headers and message indexes, except for the last chunk,
    which is decompressed and checked (it may lack some of its message indexes, or be the
    record a partial write left).
    """
    size = os.fstat(f.fileno()).st_size
    f.seek(0)
    if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
        raise McapDamage('the MCAP header never reached the disk')
    layout = Layout(end=len(MCAP_MAGIC))
    pos, first_index_at = len(MCAP_MAGIC), None
    while True:
        try:
            opcode, body = read_record_at(f, pos, size)
            record = parse_record(opcode, body)
        except McapDamage:
            break   # cut off by the failed write (or, after a failed finish, the summary)
        end = pos + RECORD_PREFIX + len(body)
        if isinstance(record, Chunk):
            layout.chunk_indexes.append(ChunkIndex(
                message_start_time=record.message_start_time,
                message_end_time=record.message_end_time, chunk_start_offset=pos,
                chunk_length=end - pos, message_index_offsets={}, message_index_length=0,
                compression=record.compression, compressed_size=len(record.data),
                uncompressed_size=record.uncompressed_size))
            layout.chunk_counts.append({})
            first_index_at = None
        elif isinstance(record, MessageIndex) and layout.chunk_indexes:
            index = layout.chunk_indexes[-1]
            first_index_at = pos if first_index_at is None else first_index_at
            index.message_index_offsets[record.channel_id] = pos
            index.message_index_length = end - first_index_at
            layout.chunk_counts[-1][record.channel_id] = len(record.records)
        elif isinstance(record, Metadata):
            layout.metadata_indexes.append(MetadataIndex(offset=pos, length=end - pos,
                                                         name=record.name))
        elif not isinstance(record, (Schema, Channel)) and opcode != Opcode.HEADER:
            break   # DataEnd of a failed finish(), or anything unexpected: data ends here
        layout.end = pos = end
    if layout.chunk_indexes:
        check_last_chunk(f, size, layout)
    return layout


_NO_SPACE = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)
_FINISH_ATTEMPTS = 4   # summary attempts, each after dropping chunks to make room


def finish_layout(f, layout: 'Layout', writer) -> Optional[str]:
    """Finish an MCAP cut at ``layout.end``: append its summary, then write ``metadata.yaml``.

    When the disk has no room for them, the last chunks are dropped to make it (a bag finished
    with slightly less is worth more than one that needs a recover on a full disk). Returns
    None on success, ``METADATA_FILE`` if only ``metadata.yaml`` could not be written, else the
    reason the MCAP could not be finished (it is then cut at its last complete record).
    """
    problem = 'no room for its summary'
    for _ in range(_FINISH_ATTEMPTS):
        writer._adopt(layout)
        record = (ROSBAG2_METADATA_NAME, {ROSBAG2_METADATA_KEY: dump_yaml(writer.metadata())})
        appended = 0
        try:
            appended = append_summary(f, layout, writer._schema_records,
                                      writer._channel_records, record)
            os.fsync(f.fileno())
            write_metadata_yaml(writer.directory, writer.metadata())
            return None
        except OSError as err:
            if err.errno not in _NO_SPACE:
                if appended:
                    return METADATA_FILE
                f.truncate(layout.end)
                return f'{writer.path.name} could not be finished ({err.strerror or err})'
            problem = err.strerror or str(err)
        need = max(appended, 16 * 1024) + 2 * len(dump_yaml(writer.metadata())) + 8192
        if not layout.drop_last_chunks(need):
            break
        f.truncate(layout.end)
    f.truncate(layout.end)
    writer._adopt(layout)
    return f'{writer.path.name} could not be finished ({problem})'


def check_last_chunk(f, size: int, layout: Layout) -> None:
    """Drop the last chunk if it does not read; drop its message indexes if some are missing."""
    index = layout.chunk_indexes[-1]
    try:
        opcode, body = read_record_at(f, index.chunk_start_offset, size)
        messages = [r for r in chunk_records(parse_record(opcode, body))
                    if isinstance(r, Message)]
    except McapDamage:
        layout.chunk_indexes.pop()
        layout.chunk_counts.pop()
        layout.end = index.chunk_start_offset
    else:
        counts: Dict[int, int] = {}
        for message in messages:
            counts[message.channel_id] = counts.get(message.channel_id, 0) + 1
        if counts != layout.chunk_counts[-1]:   # its message indexes did not all reach the disk
            index.message_index_offsets, index.message_index_length = {}, 0
            layout.chunk_counts[-1] = counts
            layout.end = index.chunk_start_offset + index.chunk_length
    layout.metadata_indexes = [m for m in layout.metadata_indexes if m.offset < layout.end]


def append_summary(f, layout: Layout, schemas: Dict[int, Schema],
                   channels: Dict[int, Channel], metadata: Optional[Tuple[str, dict]]) -> int:
    """Write (at ``layout.end``, cutting what follows) metadata, DataEnd, summary and footer.

    The same records, in the same order, as ``mcap.writer.Writer.finish`` writes, for the
    complete records of ``layout``. Returns the number of bytes appended; raises OSError if
    they do not fit.
    """
    head = RecordBuilder()
    metadata_indexes = list(layout.metadata_indexes)
    if metadata is not None:
        Metadata(name=metadata[0], metadata=metadata[1]).write(head)
        metadata_indexes.append(MetadataIndex(offset=layout.end, length=head.count,
                                              name=metadata[0]))
    DataEnd(data_section_crc=0).write(head)
    head_data = head.end()
    summary_start = layout.end + len(head_data)
    counts = {cid: n for cid, n in layout.counts.items() if n}
    start_ns, end_ns = layout.span()
    statistics = Statistics(
        message_count=sum(counts.values()), schema_count=len(schemas),
        channel_count=len(channels), attachment_count=0, metadata_count=len(metadata_indexes),
        chunk_count=len(layout.chunk_indexes), message_start_time=start_ns or 0,
        message_end_time=end_ns or 0, channel_message_counts=counts)
    summary = RecordBuilder()
    offsets: List[SummaryOffset] = []
    for opcode, records in ((Opcode.SCHEMA, list(schemas.values())),
                            (Opcode.CHANNEL, list(channels.values())),
                            (Opcode.STATISTICS, [statistics]),
                            (Opcode.CHUNK_INDEX, layout.chunk_indexes),
                            (Opcode.ATTACHMENT_INDEX, []),
                            (Opcode.METADATA_INDEX, metadata_indexes)):
        start = summary.count
        for record in records:
            record.write(summary)
        offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                     group_length=summary.count - start))
    summary_offset_start = summary_start + summary.count
    for offset in offsets:
        offset.write(summary)
    summary_data = summary.end()
    crc = zlib.crc32(struct.pack('<BQQQ', Opcode.FOOTER, FOOTER_RECORD_SIZE - RECORD_PREFIX,
                                 summary_start, summary_offset_start), zlib.crc32(summary_data))
    tail = RecordBuilder()
    Footer(summary_start=summary_start, summary_offset_start=summary_offset_start,
           summary_crc=crc).write(tail)
    data = memoryview(head_data + summary_data + tail.end() + MCAP_MAGIC)
    f.seek(layout.end)
    f.truncate(layout.end)
    while data:
        written = f.write(data)
        if not written:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        data = data[written:]
    return len(head_data) + len(summary_data) + FOOTER_RECORD_SIZE + len(MCAP_MAGIC)
