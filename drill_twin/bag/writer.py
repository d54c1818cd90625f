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
import os
import shutil
import threading
import time
from pathlib import Path
from typing import Dict, Optional, Union

from mcap.data_stream import RecordBuilder
from mcap.records import Channel, Schema
from mcap.writer import CompressionType, Writer

from .. import __version__
from ..errors import BagError
from .constants import (COMPRESSIONS, DEFAULT_CHUNK_SIZE, DEFAULT_COMPRESSION,
                        DEFAULT_FLUSH_PERIOD, MCAP_SUFFIX, MESSAGE_ENCODING, METADATA_FILE,
                        PROFILE, QOS_KEY, ROSBAG2_METADATA_KEY, ROSBAG2_METADATA_NAME,
                        SCHEMA_ENCODING, TYPE_HASH_KEY)
from .metadata import (TopicHandle, bag_file_name, dump_yaml, metadata_dict,
                       write_metadata_yaml)
from .qos import QosLike, qos_to_yaml
from .repair import finish_failed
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
                self._mcap.add_metadata(ROSBAG2_METADATA_NAME,
                                        {ROSBAG2_METADATA_KEY: dump_yaml(info)})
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

        Called with the lock held (:func:`drill_twin.bag.repair.finish_failed` does the work).
        """
        self._closed = True
        try:
            self._file.close()   # flushes the buffer again; what does not fit is cut off below
        except OSError:
            pass
        self.error = BagWriteError(self.directory, finish_failed(self, cause), cause)
        return self.error

    def _adopt(self, layout) -> None:
        """Make counts and times describe the messages of ``layout`` (what the file holds)."""
        counts = layout.counts
        self._counts = {cid: counts.get(cid, 0) for cid in self._counts}
        self._start_ns, self._end_ns = layout.span()

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc) -> None:
        self.close()
