"""Message definitions for ``ros2msg`` schema records and RIHS01 type hashes.

Both come from the installed ``share/<pkg>/msg/<Type>.msg`` and ``.json`` files.

The full text follows rosbag2 jazzy (``local_message_definition_source.cpp``): the root ``.msg``
text, then every dependency once, depth first, each level sorted, each block introduced by a line
of 80 ``=`` and ``MSG: pkg/Type``.
"""
import functools
import json
import os
import re
import sys
from pathlib import Path
from typing import List, Tuple

from ..errors import BagError

__all__ = ['split_type_name', 'message_definition', 'type_hash', 'msg_file']

_PRIMITIVES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string', 'wstring', 'time', 'duration',
})
_DELIMITER = '=' * 80
_NAME = re.compile(r'^[A-Za-z][A-Za-z0-9_]*$')


def split_type_name(type_name: str) -> Tuple[str, str]:
    """Split ``pkg/msg/Type`` (or ``pkg/Type``) into ``(pkg, Type)``; ValueError otherwise."""
    parts = type_name.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        parts = [parts[0], parts[2]]
    if len(parts) != 2 or not all(_NAME.match(p) for p in parts):
        raise ValueError(f'{type_name!r} is not a message type name like pkg/msg/Type')
    return parts[0], parts[1]


def _share_dirs(package: str) -> List[Path]:
    dirs = []
    try:
        from ament_index_python.packages import get_package_share_directory
        dirs.append(Path(get_package_share_directory(package)))
    except (ImportError, LookupError, OSError, ValueError):
        pass
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) + [sys.prefix]:
        if prefix:
            dirs.append(Path(prefix) / 'share' / package)
    return dirs


def msg_file(type_name: str, suffix: str = '.msg') -> Path:
    """Return the installed ``share/<pkg>/msg/<Type><suffix>`` of a message type.

    Raises
    ------
    BagError
        If no installed package provides the file.
    """
    package, name = split_type_name(type_name)
    for share in _share_dirs(package):
        path = share / 'msg' / (name + suffix)
        if path.is_file():
            return path
    raise BagError(f'share/{package}/msg/{name}{suffix}',
                   f'not found (is package {package} installed and on AMENT_PREFIX_PATH?)')


def _dependencies(text: str, package: str) -> List[str]:
    """Sorted ``pkg/Type`` names of the non-primitive field types of one ``.msg`` text."""
    deps = set()
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        field_type = line.split()[0]
        base = re.split(r'[\[<]', field_type, maxsplit=1)[0]
        if base in _PRIMITIVES:
            continue
        parts = base.split('/')
        if len(parts) == 1:
            deps.add(f'{package}/{base}')
        else:
            deps.add(f'{parts[0]}/{parts[-1]}')
    return sorted(deps)


@functools.lru_cache(maxsize=None)
def _read_msg(type_name: str) -> str:
    path = msg_file(type_name)
    try:
        return path.read_text(encoding='utf-8')
    except (OSError, UnicodeDecodeError) as err:
        raise BagError(path, f'cannot be read: {err}') from None


@functools.lru_cache(maxsize=None)
def message_definition(type_name: str) -> str:
    """Return the full ``ros2msg`` definition text of a message type, dependencies included.

    Parameters
    ----------
    type_name : str
        ``pkg/msg/Type``, e.g. ``geometry_msgs/msg/WrenchStamped``.

    Returns
    -------
    str
        The text for an MCAP Schema record of encoding ``ros2msg``.

    Raises
    ------
    BagError
        If the ``.msg`` of the type or of one of its dependencies is not installed.
    """
    package, name = split_type_name(type_name)
    seen = set()

    def expand(pkg: str, typ: str) -> str:
        text = _read_msg(f'{pkg}/msg/{typ}')
        out = text
        for dep in _dependencies(text, pkg):
            if dep in seen:
                continue
            seen.add(dep)
            dep_pkg, dep_typ = dep.split('/')
            out += f'\n{_DELIMITER}\nMSG: {dep}\n' + expand(dep_pkg, dep_typ)
        return out

    return expand(package, name)


@functools.lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """Return the ``RIHS01_...`` type hash of a message type from its installed ``.json``.

    Returns an empty string when the ``.json`` is not installed (the hash is optional in a bag).
    """
    package, name = split_type_name(type_name)
    try:
        path = msg_file(type_name, '.json')
        described = json.loads(path.read_text(encoding='utf-8'))
    except (BagError, OSError, ValueError):
        return ''
    wanted = f'{package}/msg/{name}'
    for entry in described.get('type_hashes', []):
        if entry.get('type_name') == wanted:
            return str(entry.get('hash_string', ''))
    return ''
