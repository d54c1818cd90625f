"""QoS profiles as rosbag2 stores them: a YAML list of policy dicts (metadata version 9 form).

The functions here do not import rclpy: a profile is read by duck typing (``history``,
``reliability``, ``durability``, ``liveliness`` enums with a ``name``; ``depth``; durations with
``nanoseconds``), so both ``rclpy.qos.QoSProfile`` and plain dicts are accepted.
"""
from typing import Any, Iterable, List, Mapping, Union

import yaml

from .constants import DEFAULT_QOS, INFINITE_DURATION

__all__ = ['qos_to_dict', 'qos_to_yaml', 'parse_qos_yaml', 'QosLike']

QosLike = Union[None, str, Mapping[str, Any], Any, Iterable[Any]]

_INFINITE_NS = 2147483647 * 1_000_000_000  # [ns] from here on infinite (Fast DDS: INT32_MAX s)
_DURATIONS = ('deadline', 'lifespan', 'liveliness_lease_duration')
_POLICIES = ('history', 'reliability', 'durability', 'liveliness')


def _duration(value: Any) -> dict:
    """Return ``{sec, nsec}``; 0 (rmw default) and >= 2**31 - 1 s (DDS infinity) are infinite."""
    if isinstance(value, Mapping):
        return {'sec': int(value['sec']), 'nsec': int(value['nsec'])}
    ns = int(getattr(value, 'nanoseconds', value))
    if ns <= 0 or ns >= _INFINITE_NS:
        return dict(INFINITE_DURATION)
    return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}


def _policy(value: Any) -> str:
    name = getattr(value, 'name', value)
    return str(name).lower()


def qos_to_dict(profile: Any) -> dict:
    """Convert one QoS profile (an rclpy ``QoSProfile`` or a dict) to the rosbag2 v9 dict form.

    Parameters
    ----------
    profile : rclpy.qos.QoSProfile or Mapping
        The profile; missing dict keys take the twin's default (reliable, keep_last 10).

    Returns
    -------
    dict
        ``history``, ``depth``, ``reliability``, ``durability``, ``deadline``, ``lifespan``,
        ``liveliness``, ``liveliness_lease_duration`` (``{sec, nsec}``) and
        ``avoid_ros_namespace_conventions``.
    """
    get = profile.get if isinstance(profile, Mapping) else (
        lambda key, default: getattr(profile, key, default))
    out = {}
    for key, default in DEFAULT_QOS.items():
        value = get(key, default)
        if key in _POLICIES:
            out[key] = _policy(value)
        elif key in _DURATIONS:
            out[key] = _duration(value)
        elif key == 'depth':
            out[key] = int(value)
        else:
            out[key] = bool(value)
    return out


def qos_to_yaml(qos: QosLike = None) -> str:
    """Serialise offered QoS to the YAML string of the channel metadata ``offered_qos_profiles``.

    Parameters
    ----------
    qos : None, str, profile, or iterable of profiles
        None gives the twin's default output QoS; a str is taken as YAML already.

    Returns
    -------
    str
        A YAML list of profiles in block style, as rosbag2 jazzy writes it.
    """
    if isinstance(qos, str):
        return qos
    if qos is None:
        profiles = [DEFAULT_QOS]
    elif isinstance(qos, Mapping) or hasattr(qos, 'reliability'):
        profiles = [qos]
    else:
        profiles = list(qos)
    dicts = [qos_to_dict(p) for p in profiles]
    return yaml.safe_dump(dicts, default_flow_style=False, sort_keys=False).strip()


def parse_qos_yaml(text: str) -> List[dict]:
    """Parse an ``offered_qos_profiles`` string (v9 names or the older integer form) to dicts.

    Returns an empty list for an empty or unreadable string (the QoS is advisory).
    """
    if not text:
        return []
    try:
        loaded = yaml.safe_load(text)
    except yaml.YAMLError:
        return []
    if not isinstance(loaded, list):
        return []
    out = []
    for item in loaded:
        if isinstance(item, Mapping):
            try:
                out.append(qos_to_dict(_from_integer_form(item)))
            except (KeyError, TypeError, ValueError):
                continue
    return out


# rmw enum values (the pre-v9 integer form): history, reliability, durability, liveliness.
_INT_NAMES = {
    'history': {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'},
    'reliability': {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
                    4: 'best_available'},
    'durability': {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
                   4: 'best_available'},
    'liveliness': {0: 'system_default', 1: 'automatic', 3: 'manual_by_topic', 4: 'unknown',
                   5: 'best_available'},
}


def _from_integer_form(item: Mapping[str, Any]) -> dict:
    out = dict(item)
    for key, names in _INT_NAMES.items():
        if isinstance(out.get(key), int) and not isinstance(out.get(key), bool):
            out[key] = names.get(out[key], 'unknown')
    return out
