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


def _align(pos: int, n: int, gaps: list) -> int:
    aligned = (pos + n - 1) // n * n
    if aligned > pos:
        gaps.append((pos, aligned))
    return aligned


def _items(slot: Any, values: Any, pos: int, gaps: list) -> int:
    if isinstance(slot, BasicType):
        n = _SIZES.get(slot.typename)
        if n is None:
            raise _Unsupported(slot.typename)
        count = len(values)
        return _align(pos, n, gaps) + n * count if count else pos
    for value in values:
        pos = _value(slot, value, pos, gaps)
    return pos


def _value(slot: Any, value: Any, pos: int, gaps: list) -> int:
    if isinstance(slot, BasicType):
        n = _SIZES.get(slot.typename)
        if n is None:
            raise _Unsupported(slot.typename)
        return _align(pos, n, gaps) + n
    if isinstance(slot, AbstractWString):
        raise _Unsupported('wstring')
    if isinstance(slot, AbstractString):
        return _align(pos, 4, gaps) + 4 + len(value.encode('utf-8')) + 1
    if isinstance(slot, NamespacedType):
        return _message(value, pos, gaps)
    if isinstance(slot, Array):
        return _items(slot.value_type, value, pos, gaps)
    if isinstance(slot, AbstractSequence):
        return _items(slot.value_type, value, _align(pos, 4, gaps) + 4, gaps)
    raise _Unsupported(type(slot).__name__)


def _message(msg: Any, pos: int, gaps: list) -> int:
    cls = type(msg)
    names = list(cls.get_fields_and_field_types())
    if not names:
        return pos + 1  # rosidl gives an empty struct one uint8 member
    for name, slot in zip(names, cls.SLOT_TYPES):
        pos = _value(slot, getattr(msg, name), pos, gaps)
    return pos


def _layout(msg: Any) -> Optional[tuple[int, list]]:
    """(size, padding gaps [(start, end) byte offsets after the header]) of ``msg``, or None."""
    gaps: list = []
    try:
        return _message(msg, 0, gaps), gaps
    except _Unsupported:
        return None


def cdr_size(msg: Any) -> Optional[int]:
    """Exact XCDR1 size [bytes] of ``msg`` without the encapsulation header; None if unknown."""
    layout = _layout(msg)
    return None if layout is None else layout[0]


def serialize(msg: Any) -> bytes:
    """``serialize_message(msg)`` trimmed to its exact size, with zeroed alignment padding.

    The same message then always gives the same bytes (Fast DDS leaves the padding
    uninitialised, so without this a batch bag would not be byte-reproducible).
    """
    from rclpy.serialization import serialize_message
    data = serialize_message(msg)
    layout = _layout(msg)
    if layout is None or data[:1] != b'\x00' or data[1:2] not in (b'\x00', b'\x01'):
        return data
    size, gaps = layout
    if 4 + size > len(data):
        return data
    out = bytearray(data[:4 + size])
    for start, end in gaps:
        out[4 + start:4 + end] = bytes(end - start)
    return bytes(out)
