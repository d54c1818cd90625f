"""The one bag writer: a rosbag2 directory (``metadata.yaml`` v9 + ``<name>_0.mcap``).

Encoding-agnostic: a message is bytes on a topic with a type name and integer nanosecond stamps.
Schemas (``ros2msg``, full text) and type hashes come from the installed ``.msg``/``.json`` files
unless given; each Schema and Channel record is also written outside the chunks, when its topic
is added, so that one corrupt chunk cannot make the messages of later chunks untypeable. The MCAP
gets message indexes, statistics and a summary, compressed chunks, and the ``rosbag2`` metadata
record; ``metadata.yaml`` is written last, so a directory without it is an
unfinished recording (see :mod:`drill_twin.bag.recover`). The open chunk is flushed to the file at
least every ``flush_period`` seconds of wall time, so a killed writer loses at most about that.

When a write fails (disk full, quota, I/O error) the writer does not leave a broken file: it cuts
the MCAP back to its last complete record, appends a summary (schemas, channels, statistics, chunk
and metadata indexes) for what is there, writes ``metadata.yaml`` counting exactly that, and raises
:class:`BagWriteError` saying what was kept. If even the summary does not fit, the MCAP is left cut
at its last complete record, without ``metadata.yaml``, which ``drill-twin bag recover`` finishes.
"""
import errno
import os
import shutil
import struct
import threading
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple, Union

import yaml
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Channel, Chunk, ChunkIndex, DataEnd, Footer, Message, MessageIndex,
                          Metadata, MetadataIndex, Schema, Statistics, SummaryOffset)
from mcap.writer import CompressionType, Writer

from .. import __version__
from ..errors import BagError
from .constants import (COMPRESSIONS, DEFAULT_CHUNK_SIZE, DEFAULT_COMPRESSION,
                        DEFAULT_FLUSH_PERIOD, MCAP_MAGIC, MCAP_SUFFIX, MESSAGE_ENCODING,
                        METADATA_FILE, METADATA_VERSION, PROFILE, QOS_KEY, ROS_DISTRO,
                        ROSBAG2_METADATA_KEY, ROSBAG2_METADATA_NAME, SCHEMA_ENCODING, STORAGE_ID,
                        TYPE_HASH_KEY)
from .qos import QosLike, parse_qos_yaml, qos_to_yaml
from .reader import (FOOTER_RECORD_SIZE, RECORD_PREFIX, McapDamage, chunk_records, format_span,
                     parse_record, read_record_at)
from .schema import message_definition, split_type_name
from .schema import type_hash as _type_hash

__all__ = ['BagWriter', 'BagWriteError', 'TopicHandle', 'bag_file_name', 'metadata_dict',
           'write_metadata_yaml', 'LIBRARY']

LIBRARY = f'drill_twin/{__version__}'
_COMPRESSION = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE, '': CompressionType.NONE}


class BagWriteError(BagError):
    """Writing a bag failed (disk full, quota, I/O error).

    Raised after the writer finished the bag with what reached the file; the message says what
    was kept and, if the bag could not be finished, that ``drill-twin bag recover`` will.
    ``cause`` is the OSError the file system raised.
    """

    def __init__(self, path: object, problem: str, cause: Optional[OSError] = None) -> None:
        super().__init__(path, problem)
        self.cause = cause


@dataclass(frozen=True)
class TopicHandle:
    """A topic added to a :class:`BagWriter` (one MCAP channel)."""

    topic: str
    type_name: str
    channel_id: int
    qos_yaml: str
    type_hash: str


def bag_file_name(directory: Union[str, Path]) -> str:
    """Return the storage file name of a bag directory: ``<dirname>_0.mcap``."""
    return f'{Path(directory).name}_0{MCAP_SUFFIX}'


def metadata_dict(file_name: str, topics: List[TopicHandle], counts: Dict[int, int],
                  start_ns: int, end_ns: int) -> dict:
    """Build the ``rosbag2_bagfile_information`` content (metadata version 9) of a one-file bag.

    Parameters
    ----------
    file_name : str
        The ``.mcap`` file, relative to the bag directory.
    topics : list of TopicHandle
        Every channel of the file.
    counts : dict
        Message count per channel id.
    start_ns, end_ns : int
        Smallest and largest log time [ns]; ignored when there are no messages.
    """
    total = sum(counts.values())
    start = start_ns if total else 0
    duration = max(0, end_ns - start_ns) if total else 0
    return {
        'version': METADATA_VERSION,
        'storage_identifier': STORAGE_ID,
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': total,
        'topics_with_message_count': [
            {
                'topic_metadata': {
                    'name': t.topic,
                    'type': t.type_name,
                    'serialization_format': MESSAGE_ENCODING,
                    'offered_qos_profiles': parse_qos_yaml(t.qos_yaml),
                    'type_description_hash': t.type_hash,
                },
                'message_count': counts.get(t.channel_id, 0),
            }
            for t in topics
        ],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [file_name],
        'files': [{
            'path': file_name,
            'starting_time': {'nanoseconds_since_epoch': start},
            'duration': {'nanoseconds': duration},
            'message_count': total,
        }],
        'custom_data': {},
        'ros_distro': ROS_DISTRO,
    }


def _dump(data: dict) -> str:
    return yaml.safe_dump(data, default_flow_style=False, sort_keys=False)


def write_metadata_yaml(directory: Path, info: dict) -> Path:
    """Write ``metadata.yaml`` of a bag atomically (a temporary file, then a rename).

    Raises OSError (the temporary file removed) if it cannot be written.
    """
    tmp = directory / (METADATA_FILE + '.tmp')
    try:
        with open(tmp, 'w', encoding='utf-8') as f:
            f.write(_dump({'rosbag2_bagfile_information': info}))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, directory / METADATA_FILE)
    except OSError:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise
    return directory / METADATA_FILE


def _prepare_directory(directory: Path, overwrite: bool) -> None:
    """Create an empty bag directory; refuse an existing bag unless ``overwrite``."""
    if directory.exists() and not directory.is_dir():
        raise BagError(directory, 'exists and is not a directory')
    if directory.is_dir() and any(directory.iterdir()):
        if not overwrite:
            raise BagError(directory, 'already exists; refusing to overwrite it '
                           '(choose another name or ask for overwrite)')
        entries = list(directory.iterdir())
        is_bag = any(e.name == METADATA_FILE or e.suffix == MCAP_SUFFIX for e in entries)
        if not is_bag:
            raise BagError(directory, 'is not empty and holds no bag; refusing to delete it')
        shutil.rmtree(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise BagError(directory, f'cannot be created: {err.strerror or err}') from None


class BagWriter:
    """Write one rosbag2-compatible MCAP bag directory.

    Parameters
    ----------
    directory : str or Path
        The bag directory to create; the MCAP inside is ``<dirname>_0.mcap``.
    overwrite : bool
        Replace an existing bag at ``directory`` (only one that holds ``metadata.yaml`` or
        ``.mcap`` files); by default an existing non-empty directory is refused.
    compression : {'zstd', 'lz4', 'none'}
        Compression of the MCAP chunks.
    chunk_size : int
        Uncompressed chunk size [bytes] after which a chunk is finished.
    flush_period : float
        Longest wall time [s] an unflushed chunk is kept in memory; checked on every
        :meth:`write` and :meth:`flush_if_due`.

    Raises
    ------
    BagError
        If the directory exists (and ``overwrite`` is false) or cannot be created (a
        :class:`BagWriteError`, with nothing left behind, if the disk is full).
    ValueError
        On an unknown compression or a non-positive chunk size or flush period.

    Notes
    -----
    Use as a context manager or call :meth:`close`; both finish the MCAP and then write
    ``metadata.yaml``. Methods are thread-safe. Any method that writes raises
    :class:`BagWriteError` when the file system refuses the data; the bag is then already
    finished with what was written (see the module docstring), :attr:`closed` is true,
    :attr:`error` holds the exception, and later writes raise it again.
    """

    def __init__(self, directory: Union[str, Path], overwrite: bool = False,
                 compression: str = DEFAULT_COMPRESSION, chunk_size: int = DEFAULT_CHUNK_SIZE,
                 flush_period: float = DEFAULT_FLUSH_PERIOD) -> None:
        if compression not in _COMPRESSION:
            raise ValueError(f'compression={compression!r} is invalid; allowed: {COMPRESSIONS}')
        if chunk_size <= 0 or not flush_period > 0:
            raise ValueError('chunk_size and flush_period must be > 0')
        self.directory = Path(directory)
        self.path = self.directory / bag_file_name(self.directory)
        created = not self.directory.exists()
        _prepare_directory(self.directory, overwrite)
        try:
            self._file = open(self.path, 'xb')
        except OSError as err:
            raise BagError(self.path, f'cannot be created: {err.strerror or err}') from None
        try:
            self._mcap = Writer(self._file, chunk_size=chunk_size,
                                compression=_COMPRESSION[compression])
            self._mcap.start(profile=PROFILE, library=LIBRARY)
            self._file.flush()
        except OSError as err:
            self._remove_unstarted(created)
            raise BagWriteError(self.path, f'cannot be created: {err.strerror or err}',
                                err) from None
        self._lock = threading.Lock()
        self._topics: Dict[str, TopicHandle] = {}
        self._schemas: Dict[tuple, int] = {}
        self._schema_records: Dict[int, Schema] = {}
        self._channel_records: Dict[int, Channel] = {}
        self._counts: Dict[int, int] = {}
        self._start_ns: Optional[int] = None
        self._end_ns: Optional[int] = None
        self._flush_period = float(flush_period)
        self._next_flush = time.monotonic() + self._flush_period
        self._closed = False
        self.error: Optional[BagWriteError] = None

    def _remove_unstarted(self, created: bool) -> None:
        """Remove the file (and the directory, if created here) of a bag that never started."""
        try:
            self._file.close()
        except OSError:
            pass
        try:
            self.path.unlink()
            if created:
                self.directory.rmdir()
        except OSError:
            pass

    # -- writing ---------------------------------------------------------------------------------

    def add_topic(self, topic: str, type_name: str, qos: QosLike = None, *,
                  definition: Optional[str] = None,
                  type_hash: Optional[str] = None) -> TopicHandle:
        """Add a topic (an MCAP channel with its schema); adding it again returns the same handle.

        Parameters
        ----------
        topic : str
            Fully qualified topic name, e.g. ``/drill/bit/wrench``.
        type_name : str
            ``pkg/msg/Type``.
        qos : None, str, QoSProfile, dict or list of them
            The offered QoS (None: the twin's default, reliable keep_last 10).
        definition : str, optional
            Full ``ros2msg`` text; looked up from the installed ``.msg`` files if omitted.
        type_hash : str, optional
            ``RIHS01_...``; looked up from the installed ``.json`` if omitted.

        Raises
        ------
        ValueError
            If the topic was added with another type, or the type name is malformed.
        BagError
            If the message definition is not installed.
        BagWriteError
            If the file system refused the data (the bag is finished with what was written).
        """
        with self._lock:
            self._check_open()
            if topic in self._topics:
                handle = self._topics[topic]
                if handle.type_name != type_name:
                    raise ValueError(f'topic {topic} already has type {handle.type_name}, '
                                     f'not {type_name}')
                return handle
            split_type_name(type_name)
            text = message_definition(type_name) if definition is None else definition
            digest = _type_hash(type_name) if type_hash is None else type_hash
            qos_yaml = qos_to_yaml(qos)
            key = (type_name, text)
            data = text.encode('utf-8')
            metadata = {QOS_KEY: qos_yaml}
            if digest:
                metadata[TYPE_HASH_KEY] = digest
            # The mcap writer puts Schema and Channel records into the open chunk; they are also
            # written here, outside chunks (the MCAP spec allows repeated identical records), so
            # a corrupt chunk never takes the definitions of later chunks' messages with it.
            top_level = RecordBuilder()
            try:
                if key not in self._schemas:
                    schema_id = self._mcap.register_schema(type_name, SCHEMA_ENCODING, data)
                    self._schemas[key] = schema_id
                    self._schema_records[schema_id] = Schema(
                        id=schema_id, name=type_name, encoding=SCHEMA_ENCODING, data=data)
                    self._schema_records[schema_id].write(top_level)
                channel_id = self._mcap.register_channel(topic, MESSAGE_ENCODING,
                                                         self._schemas[key], metadata)
                self._channel_records[channel_id] = Channel(
                    id=channel_id, topic=topic, message_encoding=MESSAGE_ENCODING,
                    schema_id=self._schemas[key], metadata=metadata)
                self._channel_records[channel_id].write(top_level)
                self._file.write(top_level.end())
            except OSError as err:
                raise self._salvage(err) from None
            handle = TopicHandle(topic, type_name, channel_id, qos_yaml, digest)
            self._topics[topic] = handle
            self._counts[channel_id] = 0
            return handle

    def write(self, topic: Union[str, TopicHandle], data: bytes, log_time_ns: int,
              publish_time_ns: Optional[int] = None) -> None:
        """Append one serialised message.

        Parameters
        ----------
        topic : str or TopicHandle
            A topic added with :meth:`add_topic`.
        data : bytes
            The serialised message (CDR for ROS 2), written as is.
        log_time_ns : int
            Log time [ns]: the simulation time of the message for the twin.
        publish_time_ns : int, optional
            Publish time [ns]; defaults to ``log_time_ns``.

        Raises
        ------
        BagWriteError
            If the file system refused the data (the bag is finished with what was written).
        """
        name = topic.topic if isinstance(topic, TopicHandle) else topic
        log_time_ns = int(log_time_ns)
        publish = log_time_ns if publish_time_ns is None else int(publish_time_ns)
        with self._lock:
            self._check_open()
            handle = self._topics.get(name)
            if handle is None:
                raise ValueError(f'topic {name} was not added to the bag')
            count = self._counts[handle.channel_id] = self._counts[handle.channel_id] + 1
            if self._start_ns is None or log_time_ns < self._start_ns:
                self._start_ns = log_time_ns
            if self._end_ns is None or log_time_ns > self._end_ns:
                self._end_ns = log_time_ns
            try:
                self._mcap.add_message(handle.channel_id, log_time=log_time_ns,
                                       data=bytes(data), publish_time=publish, sequence=count)
                self._flush_locked(force=False)
            except OSError as err:
                raise self._salvage(err) from None

    def add_metadata(self, name: str, data: Dict[str, str]) -> None:
        """Add an MCAP Metadata record (string key/value pairs) to the file."""
        with self._lock:
            self._check_open()
            try:
                self._mcap.add_metadata(name, {str(k): str(v) for k, v in data.items()})
            except OSError as err:
                raise self._salvage(err) from None

    def flush_if_due(self) -> None:
        """Flush the open chunk to the file if ``flush_period`` has passed since the last flush."""
        with self._lock:
            if not self._closed:
                try:
                    self._flush_locked(force=False)
                except OSError as err:
                    raise self._salvage(err) from None

    def flush(self) -> None:
        """Finish the open chunk and push everything written so far to the operating system."""
        with self._lock:
            if not self._closed:
                try:
                    self._flush_locked(force=True)
                except OSError as err:
                    raise self._salvage(err) from None

    def _flush_locked(self, force: bool) -> None:
        now = time.monotonic()
        if force or now >= self._next_flush:
            self._mcap.flush()
            self._next_flush = now + self._flush_period

    # -- state -----------------------------------------------------------------------------------

    @property
    def topics(self) -> Dict[str, TopicHandle]:
        """The added topics by name."""
        return dict(self._topics)

    @property
    def message_count(self) -> int:
        """Messages written so far (after a failure: the messages the finished bag holds)."""
        return sum(self._counts.values())

    @property
    def closed(self) -> bool:
        """True once :meth:`close` ran, or a failed write finished the bag."""
        return self._closed

    def _check_open(self) -> None:
        if self.error is not None:
            raise self.error
        if self._closed:
            raise RuntimeError(f'bag {self.directory} is closed')

    def metadata(self) -> dict:
        """Return the ``rosbag2_bagfile_information`` content for what was written so far."""
        return metadata_dict(self.path.name, list(self._topics.values()), self._counts,
                             self._start_ns or 0, self._end_ns or 0)

    # -- finishing -------------------------------------------------------------------------------

    def close(self) -> Path:
        """Finish the MCAP (summary, statistics, indexes), then write ``metadata.yaml``.

        Idempotent (also after a failed write finished the bag). Returns the bag directory.

        Raises
        ------
        BagWriteError
            If the file system refused the summary (the bag is then finished with its complete
            chunks) or ``metadata.yaml`` (the MCAP is complete; ``bag recover`` writes it).
        """
        with self._lock:
            if self._closed:
                return self.directory
            self._closed = True
            info = self.metadata()
            try:
                self._mcap.add_metadata(ROSBAG2_METADATA_NAME, {ROSBAG2_METADATA_KEY: _dump(info)})
                self._mcap.finish()
                self._file.flush()
                os.fsync(self._file.fileno())
                self._file.close()
            except OSError as err:
                raise self._salvage(err) from None
            try:
                write_metadata_yaml(self.directory, info)
            except OSError as err:
                self.error = BagWriteError(self.directory, (
                    f'{METADATA_FILE} cannot be written ({err.strerror or err}); '
                    f'{self.path.name} is complete with {self.message_count} messages: '
                    f'run `drill-twin bag recover {self.directory}` once there is space'), err)
                raise self.error from None
            return self.directory

    def _salvage(self, cause: OSError) -> BagWriteError:
        """Finish the bag with what reached the file after ``cause``; return the error to raise.

        Called with the lock held. The mcap writer's state is abandoned (it counts data that
        never reached the disk): the file is cut at its last complete record and finished here
        (:func:`_finish_layout`).
        """
        self._closed = True
        attempted = self.message_count
        reason = cause.strerror or str(cause)
        try:
            self._file.close()   # flushes the buffer again; what does not fit is cut off below
        except OSError:
            pass
        hint = f'run `drill-twin bag recover {self.directory}` once there is space'
        try:
            with open(self.path, 'r+b', buffering=0) as f:
                layout = _written_layout(f)
                outcome = _finish_layout(f, layout, self)
        except (OSError, McapDamage) as err:
            layout, outcome = None, f'{self.path.name} could not be finished ' \
                f'({getattr(err, "strerror", None) or err}): {hint}'
        kept = self.message_count if layout is not None else 0
        start, end = layout.span() if layout is not None else (None, None)
        what = f'{kept} of the {attempted} messages'
        if start is not None:
            what += f' ({format_span(start, end)})'
        message = f'cannot be written ({reason}); '
        if outcome is None:
            message += f'finished with the first {what}'
        elif outcome == METADATA_FILE:
            message += (f'{self.path.name} is finished with the first {what}, but '
                        f'{METADATA_FILE} cannot be written: {hint}')
        else:
            message += f'{what} are in complete chunks, but {outcome}'
        self.error = BagWriteError(self.directory, message, cause)
        return self.error

    def _adopt(self, layout: '_Layout') -> None:
        """Make counts and times describe the messages of ``layout`` (what the file holds)."""
        counts = layout.counts
        self._counts = {cid: counts.get(cid, 0) for cid in self._counts}
        self._start_ns, self._end_ns = layout.span()

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        # A forgotten writer still leaves a readable bag (not a substitute for close()).
        try:
            if not self._closed:
                self.close()
        except Exception:  # noqa: BLE001 - interpreter teardown: nothing sensible to report
            pass


# -- finishing a file whose writes failed -------------------------------------------------------

@dataclass
class _Layout:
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


def _written_layout(f) -> _Layout:
    """Index the complete records of an MCAP this module wrote, up to where writing failed.

    Reads only record headers, chunk headers and message indexes, except for the last chunk,
    which is decompressed and checked (it may lack some of its message indexes, or be the
    record a partial write left).
    """
    size = os.fstat(f.fileno()).st_size
    f.seek(0)
    if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
        raise McapDamage('the MCAP header never reached the disk')
    layout = _Layout(end=len(MCAP_MAGIC))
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
        _check_last_chunk(f, size, layout)
    return layout


_NO_SPACE = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)
_FINISH_ATTEMPTS = 4   # summary attempts, each after dropping chunks to make room


def _finish_layout(f, layout: '_Layout', writer: BagWriter) -> Optional[str]:
    """Finish an MCAP cut at ``layout.end``: append its summary, then write ``metadata.yaml``.

    When the disk has no room for them, the last chunks are dropped to make it (a bag finished
    with slightly less is worth more than one that needs a recover on a full disk). Returns
    None on success, ``METADATA_FILE`` if only ``metadata.yaml`` could not be written, else the
    reason the MCAP could not be finished (it is then cut at its last complete record).
    """
    problem = 'no room for its summary'
    for _ in range(_FINISH_ATTEMPTS):
        writer._adopt(layout)
        record = (ROSBAG2_METADATA_NAME, {ROSBAG2_METADATA_KEY: _dump(writer.metadata())})
        appended = 0
        try:
            appended = _append_summary(f, layout, writer._schema_records,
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
        need = max(appended, 16 * 1024) + 2 * len(_dump(writer.metadata())) + 8192
        if not layout.drop_last_chunks(need):
            break
        f.truncate(layout.end)
    f.truncate(layout.end)
    writer._adopt(layout)
    return f'{writer.path.name} could not be finished ({problem})'


def _check_last_chunk(f, size: int, layout: _Layout) -> None:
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


def _append_summary(f, layout: _Layout, schemas: Dict[int, Schema],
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
