"""A site's tag mapping: browse names (and display units) for the twin's variables, from YAML.

By default each variable is browsed under its own name (the signal names of `SIGNALS`, the
inputs of `table.INPUTS`, the parameter keys, mapped as ``parameters.KEY``) in SI units. A
mapping file renames some of them to a site's tags and may give a display unit per tag, so that
a control system written for those tags connects unchanged::

    object: Rig                        # browse name of the root object (default DrillTwin)
    tags:
      theta_dot: {tag: SurfaceRPM, unit: rpm}
      surface_torque: {tag: SurfaceTorque, unit: kN m}
      omega: DownholeRPM               # a bare tag keeps the SI unit

A unit is one of `CONVERSIONS` for the variable's SI unit; values are served as SI * factor and
written values are divided by it. Every refusal names the key, the value and what is allowed.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Optional

from drill_twin.adapters.table import INPUTS, OUTPUTS, PARAMETERS
from drill_twin.errors import ConfigError
from drill_twin.model.params import read_yaml

__all__ = ['CONVERSIONS', 'PARAMETER', 'Tag', 'TagMap', 'load_tag_map', 'known_names', 'si_unit']

#: SI unit -> {site unit: factor}, site value = SI value * factor.
CONVERSIONS: dict[str, dict[str, float]] = {
    'rad/s': {'rpm': 60.0 / (2.0 * math.pi)},
    'rad': {'rev': 1.0 / (2.0 * math.pi), 'deg': 180.0 / math.pi},
    'N': {'kN': 1e-3},
    'N m': {'kN m': 1e-3},
    'm/s': {'m/h': 3600.0},
    'm': {'mm': 1e3},
}
_TAG = re.compile(r'^[A-Za-z_][A-Za-z0-9_.\-]{0,127}$')
DEFAULT_OBJECT = 'DrillTwin'


PARAMETER = 'parameters.'   # parameter keys are mapped as parameters.KEY (their own folder)


def known_names() -> tuple[str, ...]:
    """Every name a mapping may rename: signals, inputs, ``parameters.KEY``."""
    return (tuple(s.name for s in OUTPUTS) + tuple(i.name for i in INPUTS)
            + tuple(PARAMETER + k for k in PARAMETERS))


def si_unit(name: str) -> str:
    """Return the SI unit of variable `name` ('' for a word-valued parameter, '-' for none)."""
    if name.startswith(PARAMETER):
        return PARAMETERS[name[len(PARAMETER):]].unit
    return {**{i.name: i.unit for i in INPUTS}, **{s.name: s.unit for s in OUTPUTS}}[name]


def _own_name(name: str) -> str:
    return name[len(PARAMETER):] if name.startswith(PARAMETER) else name


def _folder(name: str) -> str:
    return 'parameters' if name.startswith(PARAMETER) else ''


@dataclass(frozen=True)
class Tag:
    """How one variable is served: browse name, unit, factor (site = SI * factor)."""

    name: str
    unit: str
    factor: float = 1.0


@dataclass(frozen=True)
class TagMap:
    """The browse names of one site (`load_tag_map`); `tag(name)` for any known name."""

    object: str = DEFAULT_OBJECT
    renamed: Mapping[str, Tag] = field(default_factory=dict)

    def tag(self, name: str) -> Tag:
        """Return the tag of variable `name` (its own name and SI unit unless renamed)."""
        return self.renamed.get(name) or Tag(_own_name(name), si_unit(name))


def load_tag_map(path: Optional[str | Path]) -> TagMap:
    """Read a tag-mapping YAML file (module docstring); None gives the default mapping.

    Raises
    ------
    ConfigError
        An unreadable file, an unknown variable or key, a tag used twice or not a name, or a unit
        that is not a conversion of the variable's SI unit.
    """
    if path is None:
        return TagMap()
    raw = read_yaml(path, '--tags')
    if not isinstance(raw, dict) or set(raw) - {'object', 'tags'}:
        extra = sorted(set(raw) - {'object', 'tags'}) if isinstance(raw, dict) else raw
        raise ConfigError('--tags', str(path), f'a mapping with keys object, tags (not {extra})')
    obj = raw.get('object', DEFAULT_OBJECT)
    _check_name('object', obj)
    tags = raw.get('tags') or {}
    if not isinstance(tags, dict):
        raise ConfigError('tags', tags, 'a mapping of variable name -> tag')
    known = known_names()
    out: dict[str, Tag] = {}
    used: dict[tuple[str, str], str] = {}   # (folder, tag) -> variable
    for name, entry in tags.items():
        if name not in known:
            raise ConfigError(f'tags.{name}', entry, 'a variable of the twin: ' + ', '.join(known))
        out[name] = _entry(name, entry)
        where = (_folder(name), out[name].name)
        if where in used:
            raise ConfigError(f'tags.{name}', out[name].name,
                              f'a tag of its own (tags.{used[where]} has it)')
        used[where] = name
    for name in known:   # a tag may not shadow another variable's own name
        where = (_folder(name), _own_name(name))
        if name not in out and where in used:
            raise ConfigError(f'tags.{used[where]}', where[1], 'a tag that is not the name of '
                              f'the variable {name} (rename that one too)')
    return TagMap(obj, out)


def _entry(name: str, entry: Any) -> Tag:
    unit = si_unit(name)
    if isinstance(entry, str):
        entry = {'tag': entry}
    if not isinstance(entry, dict) or 'tag' not in entry or set(entry) - {'tag', 'unit'}:
        raise ConfigError(f'tags.{name}', entry, 'a tag, or {tag: NAME, unit: UNIT}')
    _check_name(f'tags.{name}', entry['tag'])
    site = entry.get('unit', unit)
    if site == unit:
        return Tag(entry['tag'], unit)
    choices = CONVERSIONS.get(unit, {})
    if site not in choices:
        allowed = ' | '.join([unit] + list(choices)) if unit else 'no unit (a word)'
        raise ConfigError(f'tags.{name}.unit', site, allowed)
    return Tag(entry['tag'], site, choices[site])


def _check_name(key: str, value: Any) -> None:
    if not isinstance(value, str) or not _TAG.match(value):
        raise ConfigError(key, value, 'a browse name: a letter or _, then letters, digits, '
                          '_ . - (at most 128)')
