"""Serialise rclpy messages to exactly the CDR bytes a subscriber receives.

``rclpy.serialization.serialize_message`` (rmw_fastrtps ``rmw_serialize``) returns a buffer of the
*estimated* size: for some types (empty float64 sequences, empty messages) it ends in up to 8
uninitialised bytes. Those bytes differ from what the same message carries on the wire, change
from call to call, and make rosbags reject the message ("CDR message size mismatch"). So the
in-process writer trims the buffer to the exact XCDR1 length computed here from the message's
``SLOT_TYPES``: every primitive aligned to its size (at most 8) from the end of the 4-byte
encapsulation header, strings as uint32 length + UTF-8 + NUL, sequences as uint32 count + items.
"""
from typing import Any, Optional

from rosidl_parser.definition import (AbstractSequence, AbstractString, AbstractWString, Array,
                                      BasicType, NamespacedType)

__all__ = ['serialize', 'cdr_size']

_SIZES = {
    'boolean': 1, 'octet': 1, 'char': 1, 'uint8': 1, 'int8': 1,
    'int16': 2, 'uint16': 2, 'wchar': 2,
    'int32': 4, 'uint32': 4, 'float': 4,
    'int64': 8, 'uint64': 8, 'double': 8,
}


class _Unsupported(Exception):
    """A type whose wire size is not computed here (wstring, long double): keep rclpy's bytes."""


def _align(pos: int, n: int) -> int:
    return (pos + n - 1) // n * n


def _items(slot: Any, values: Any, pos: int) -> int:
    if isinstance(slot, BasicType):
        n = _SIZES.get(slot.typename)
        if n is None:
            raise _Unsupported(slot.typename)
        count = len(values)
        return _align(pos, n) + n * count if count else pos
    for value in values:
        pos = _value(slot, value, pos)
    return pos


def _value(slot: Any, value: Any, pos: int) -> int:
    if isinstance(slot, BasicType):
        n = _SIZES.get(slot.typename)
        if n is None:
            raise _Unsupported(slot.typename)
        return _align(pos, n) + n
    if isinstance(slot, AbstractWString):
        raise _Unsupported('wstring')
    if isinstance(slot, AbstractString):
        return _align(pos, 4) + 4 + len(value.encode('utf-8')) + 1
    if isinstance(slot, NamespacedType):
        return _message(value, pos)
    if isinstance(slot, Array):
        return _items(slot.value_type, value, pos)
    if isinstance(slot, AbstractSequence):
        return _items(slot.value_type, value, _align(pos, 4) + 4)
    raise _Unsupported(type(slot).__name__)


def _message(msg: Any, pos: int) -> int:
    cls = type(msg)
    names = list(cls.get_fields_and_field_types())
    if not names:
        return pos + 1  # rosidl gives an empty struct one uint8 member
    for name, slot in zip(names, cls.SLOT_TYPES):
        pos = _value(slot, getattr(msg, name), pos)
    return pos


def cdr_size(msg: Any) -> Optional[int]:
    """Exact XCDR1 size [bytes] of ``msg`` without the encapsulation header; None if unknown."""
    try:
        return _message(msg, 0)
    except _Unsupported:
        return None


def serialize(msg: Any) -> bytes:
    """``serialize_message(msg)`` trimmed to the bytes a raw subscription receives."""
    from rclpy.serialization import serialize_message
    data = serialize_message(msg)
    size = cdr_size(msg)
    if size is not None and data[:1] == b'\x00' and data[1:2] in (b'\x00', b'\x01') \
            and 4 + size <= len(data):
        return data[:4 + size]
    return data
