"""The ROS 2 side of bags: rclpy message objects, CDR stamps, message classes, rclpy QoS.

Everything that knows about CDR or rclpy lives here; :mod:`drill_twin.bag.writer` and
:mod:`drill_twin.bag.reader` only move bytes. rclpy is imported lazily, so reading a bag's summary
does not need it.
"""
import importlib
import struct
from pathlib import Path
from typing import Any, Mapping, Optional, Union

from .cdr import serialize
from .constants import DEFAULT_CHUNK_SIZE, DEFAULT_COMPRESSION, DEFAULT_FLUSH_PERIOD
from .qos import QosLike
from .schema import split_type_name
from .writer import BagWriter, TopicHandle

__all__ = ['MessageWriter', 'message_class', 'type_name_of', 'has_header',
           'header_stamp_ns', 'deserialize', 'qos_profile_from_dict', 'subscription_qos']

_HEADER_TYPES = ('std_msgs/Header', 'std_msgs/msg/Header')


def message_class(type_name: str) -> type:
    """Import the Python class of ``pkg/msg/Type`` (via importlib, no rosidl_runtime_py).

    Raises
    ------
    ValueError
        If the type name is malformed or the package does not provide the type.
    """
    package, name = split_type_name(type_name)
    try:
        return getattr(importlib.import_module(f'{package}.msg'), name)
    except (ImportError, AttributeError):
        raise ValueError(f'message type {type_name} is not installed') from None


def type_name_of(msg_or_class: Any) -> str:
    """Return ``pkg/msg/Type`` of an rclpy message object or class."""
    cls = msg_or_class if isinstance(msg_or_class, type) else type(msg_or_class)
    parts = cls.__module__.split('.')
    if len(parts) < 2 or parts[1] != 'msg':
        raise ValueError(f'{cls.__qualname__} is not a ROS 2 message class')
    return f'{parts[0]}/msg/{cls.__name__}'


def has_header(cls: type) -> bool:
    """Return True when the first field of message class ``cls`` is a ``std_msgs/Header``."""
    fields = cls.get_fields_and_field_types()
    return bool(fields) and next(iter(fields.values())) in _HEADER_TYPES


def header_stamp_ns(data: bytes) -> Optional[int]:
    """Read ``header.stamp`` [ns] of a CDR message whose first field is a ``std_msgs/Header``.

    The stamp follows the 4-byte encapsulation header: int32 sec, uint32 nanosec, in the byte
    order the encapsulation names. Returns None when ``data`` is too short.
    """
    if len(data) < 12:
        return None
    order = '<' if data[1] & 1 else '>'
    sec, nanosec = struct.unpack_from(order + 'iI', data, 4)
    return sec * 1_000_000_000 + nanosec


def deserialize(data: bytes, type_name: str) -> Any:
    """Deserialise CDR bytes to an rclpy message of ``pkg/msg/Type``."""
    from rclpy.serialization import deserialize_message
    return deserialize_message(data, message_class(type_name))


def qos_profile_from_dict(qos: Mapping[str, Any], min_depth: int = 10) -> Any:
    """Build an rclpy ``QoSProfile`` for publishing a recorded topic again.

    Reliability and durability follow the recorded offer (unknown values fall back to reliable
    and volatile); the history is keep_last with ``max(depth, min_depth)``.
    """
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    reliability = (ReliabilityPolicy.BEST_EFFORT if qos.get('reliability') == 'best_effort'
                   else ReliabilityPolicy.RELIABLE)
    durability = (DurabilityPolicy.TRANSIENT_LOCAL if qos.get('durability') == 'transient_local'
                  else DurabilityPolicy.VOLATILE)
    depth = max(int(qos.get('depth', 0) or 0), min_depth)
    return QoSProfile(depth=depth, reliability=reliability, durability=durability)


def subscription_qos(offered: Any, depth: int) -> Any:
    """Build the QoS that receives every offer of a topic, keep_last ``depth``.

    Reliable only if all publishers are, transient-local (latched) only if all are. `offered`
    is a sequence of the publishers' rclpy ``QoSProfile`` (``get_publishers_info_by_topic``).
    """
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
    latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
    return QoSProfile(
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class MessageWriter:
    """Write rclpy message objects into a bag, in-process (batch runs), byte for byte as live.

    Composes a :class:`~drill_twin.bag.writer.BagWriter`; parameters are those of BagWriter.
    Messages are serialised with :func:`drill_twin.bag.cdr.serialize`, so a batch bag holds the
    same bytes as a live recording of the same messages.
    Topics are added on first use with the type of the message class and the default output QoS
    unless :meth:`add_topic` was called first.

    Examples
    --------
    >>> with MessageWriter('bags/run1') as bag:          # doctest: +SKIP
    ...     bag.write_message('/drill/bit/wrench', msg, log_time_ns=t_ns)
    """

    def __init__(self, directory: Union[str, Path], overwrite: bool = False,
                 compression: str = DEFAULT_COMPRESSION, chunk_size: int = DEFAULT_CHUNK_SIZE,
                 flush_period: float = DEFAULT_FLUSH_PERIOD) -> None:
        self.bag = BagWriter(directory, overwrite=overwrite, compression=compression,
                             chunk_size=chunk_size, flush_period=flush_period)

    def add_topic(self, topic: str, msg_type: Union[str, type], qos: QosLike = None) -> TopicHandle:
        """Add ``topic`` with a type given as ``pkg/msg/Type`` or as a message class."""
        type_name = msg_type if isinstance(msg_type, str) else type_name_of(msg_type)
        return self.bag.add_topic(topic, type_name, qos)

    def write_message(self, topic: str, msg: Any, log_time_ns: int,
                      publish_time_ns: Optional[int] = None) -> None:
        """Serialise ``msg`` to CDR (the bytes a live subscriber receives) and append it.

        Parameters
        ----------
        topic : str
            Fully qualified topic name (the live node's, e.g. ``/drill/bit/wrench``).
        msg : rclpy message
            The message object.
        log_time_ns : int
            Simulation time of the message [ns].
        publish_time_ns : int, optional
            Publish time [ns]; defaults to ``log_time_ns``.
        """
        if topic not in self.bag.topics:
            self.add_topic(topic, type(msg))
        self.bag.write(topic, serialize(msg), log_time_ns, publish_time_ns)

    def close(self) -> Path:
        """Finish the bag (idempotent); return its directory."""
        return self.bag.close()

    def __enter__(self) -> 'MessageWriter':
        return self

    def __exit__(self, *exc) -> None:
        self.close()
