"""The one bag writer: a rosbag2 directory (``metadata.yaml`` v9 + ``<name>_0.mcap``).

Encoding-agnostic: a message is bytes on a topic with a type name and integer nanosecond stamps.
Schemas (``ros2msg``, full text) and type hashes come from the installed ``.msg``/``.json`` files
unless given. The MCAP gets message indexes, statistics and a summary, compressed chunks, and the
``rosbag2`` metadata record; ``metadata.yaml`` is written last, so a directory without it is an
unfinished recording (see :mod:`drill_twin.bag.recover`). The open chunk is flushed to the file at
least every ``flush_period`` seconds of wall time, so a killed writer loses at most about that.
"""
import os
import shutil
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Union

import yaml
from mcap.writer import CompressionType, Writer

from .. import __version__
from ..errors import BagError
from .constants import (COMPRESSIONS, DEFAULT_CHUNK_SIZE, DEFAULT_COMPRESSION,
                        DEFAULT_FLUSH_PERIOD, MCAP_SUFFIX, MESSAGE_ENCODING, METADATA_FILE,
                        METADATA_VERSION, PROFILE, QOS_KEY, ROS_DISTRO, ROSBAG2_METADATA_KEY,
                        ROSBAG2_METADATA_NAME, SCHEMA_ENCODING, STORAGE_ID, TYPE_HASH_KEY)
from .qos import QosLike, parse_qos_yaml, qos_to_yaml
from .schema import message_definition, split_type_name
from .schema import type_hash as _type_hash

__all__ = ['BagWriter', 'TopicHandle', 'bag_file_name', 'metadata_dict', 'LIBRARY']

LIBRARY = f'drill_twin/{__version__}'
_COMPRESSION = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE, '': CompressionType.NONE}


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
        If the directory exists (and ``overwrite`` is false) or cannot be created.
    ValueError
        On an unknown compression or a non-positive chunk size or flush period.

    Notes
    -----
    Use as a context manager or call :meth:`close`; both finish the MCAP and then write
    ``metadata.yaml``. Methods are thread-safe.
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
        _prepare_directory(self.directory, overwrite)
        try:
            self._file = open(self.path, 'xb')
        except OSError as err:
            raise BagError(self.path, f'cannot be created: {err.strerror or err}') from None
        self._mcap = Writer(self._file, chunk_size=chunk_size,
                            compression=_COMPRESSION[compression])
        self._mcap.start(profile=PROFILE, library=LIBRARY)
        self._file.flush()
        self._lock = threading.Lock()
        self._topics: Dict[str, TopicHandle] = {}
        self._schemas: Dict[tuple, int] = {}
        self._counts: Dict[int, int] = {}
        self._start_ns: Optional[int] = None
        self._end_ns: Optional[int] = None
        self._flush_period = float(flush_period)
        self._next_flush = time.monotonic() + self._flush_period
        self._closed = False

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
            if key not in self._schemas:
                self._schemas[key] = self._mcap.register_schema(type_name, SCHEMA_ENCODING,
                                                                text.encode('utf-8'))
            metadata = {QOS_KEY: qos_yaml}
            if digest:
                metadata[TYPE_HASH_KEY] = digest
            channel_id = self._mcap.register_channel(topic, MESSAGE_ENCODING,
                                                     self._schemas[key], metadata)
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
            self._mcap.add_message(handle.channel_id, log_time=log_time_ns, data=bytes(data),
                                   publish_time=publish, sequence=count)
            if self._start_ns is None or log_time_ns < self._start_ns:
                self._start_ns = log_time_ns
            if self._end_ns is None or log_time_ns > self._end_ns:
                self._end_ns = log_time_ns
            self._flush_locked(force=False)

    def add_metadata(self, name: str, data: Dict[str, str]) -> None:
        """Add an MCAP Metadata record (string key/value pairs) to the file."""
        with self._lock:
            self._check_open()
            self._mcap.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    def flush_if_due(self) -> None:
        """Flush the open chunk to the file if ``flush_period`` has passed since the last flush."""
        with self._lock:
            if not self._closed:
                self._flush_locked(force=False)

    def flush(self) -> None:
        """Finish the open chunk and push everything written so far to the operating system."""
        with self._lock:
            if not self._closed:
                self._flush_locked(force=True)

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
        """Messages written so far."""
        return sum(self._counts.values())

    @property
    def closed(self) -> bool:
        """True once :meth:`close` ran."""
        return self._closed

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f'bag {self.directory} is closed')

    def metadata(self) -> dict:
        """Return the ``rosbag2_bagfile_information`` content for what was written so far."""
        return metadata_dict(self.path.name, list(self._topics.values()), self._counts,
                             self._start_ns or 0, self._end_ns or 0)

    # -- finishing -------------------------------------------------------------------------------

    def close(self) -> Path:
        """Finish the MCAP (summary, statistics, indexes), then write ``metadata.yaml``.

        Idempotent. Returns the bag directory.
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
            finally:
                self._file.close()
            tmp = self.directory / (METADATA_FILE + '.tmp')
            tmp.write_text(_dump({'rosbag2_bagfile_information': info}), encoding='utf-8')
            os.replace(tmp, self.directory / METADATA_FILE)
            return self.directory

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
