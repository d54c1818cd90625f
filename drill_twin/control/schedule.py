"""Open-loop surface schedules: holds, ramps and steps in top-drive speed and in weight on bit.

A `Schedule` is a pure function of simulated time: ``update(t)`` gives the command at ``t`` [s],
with ``t = 0`` the start (or the last reset) of the simulation. The default law, the paper's
Theta(t) = Omega0 t, is `Schedule.constant(Omega0)`.

YAML form (``config/schedule_*.yaml``); each channel is optional, a bare number is a constant::

    top_drive_speed:          # [rad/s]; a key ending in _rpm is in rpm, converted once on load
      initial_rpm: 0.0        # the value from t = 0 until the first segment
      segments:               # in order; each starts where the previous ended, or `at` [s]
        - ramp: {to_rpm: 120.0, duration: 10.0}   # linear from the current value
        - hold: {duration: 50.0}                  # keep the value
        - step: {to_rpm: 80.0}                    # jump (here at t = 60 s)
    W0: 172.0e+3              # [N]

After the last segment the value holds.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence


from drill_twin.control.base import Measurement, SurfaceCommand
from drill_twin.errors import ConfigError
from drill_twin.model.params import check_command, check_number, read_yaml

__all__ = ['Segment', 'Channel', 'Schedule', 'load_schedule', 'RPM']

RPM = math.pi / 30.0          # [rad/s] per rpm
KINDS = ('hold', 'ramp', 'step')
CHANNELS = ('top_drive_speed', 'W0')
_TOP_KEYS = CHANNELS + ('description',)
_UNITS = {'top_drive_speed': 'rad/s', 'W0': 'N'}


@dataclass(frozen=True)
class Segment:
    """One piece of a channel.

    Attributes
    ----------
    kind : {'hold', 'ramp', 'step'}
        Keep the value, move linearly to `target` over `duration`, or jump to `target`.
    start : float
        Simulated time the segment begins [s].
    duration : float
        Length [s]: > 0 for a ramp, 0 for a step, >= 0 or inf (a final hold) for a hold.
    target : float or None
        Value at the end of a ramp or step [channel unit]; None for a hold.
    """

    kind: str
    start: float
    duration: float
    target: Optional[float]

    @property
    def end(self) -> float:
        """Simulated time the segment ends [s]."""
        return self.start + self.duration


@dataclass(frozen=True)
class Channel:
    """A piecewise-linear signal of time: `initial` until the first segment, then the segments."""

    initial: float
    segments: tuple[Segment, ...] = ()

    def value(self, t: float) -> float:
        """Return the value at simulated time `t` [s] (the initial value for t < first segment)."""
        v = self.initial
        for seg in self.segments:
            if t < seg.start:
                break
            if seg.kind == 'ramp':
                if t < seg.end:
                    return v + (seg.target - v) * (t - seg.start) / seg.duration
                v = seg.target
            elif seg.kind == 'step':
                v = seg.target
        return v

    @property
    def end(self) -> float:
        """When the last segment ends [s] (0 without segments; inf after an open final hold)."""
        return self.segments[-1].end if self.segments else 0.0


class Schedule:
    """Open-loop control law: top-drive speed [rad/s] and weight on bit [N] as functions of time.

    Parameters
    ----------
    top_drive_speed : Channel or None
        The speed setpoint [rad/s]; None leaves the speed to the simulator (its Omega0).
    W0 : Channel or None
        The weight-on-bit setpoint [N]; None leaves the weight to the simulator (its W0).
    description : str
        Free text for logs.
    """

    def __init__(self, top_drive_speed: Optional[Channel], W0: Optional[Channel] = None,
                 description: str = '') -> None:
        self.top_drive_speed, self.W0, self.description = top_drive_speed, W0, description

    @classmethod
    def constant(cls, Omega0: float, W0: Optional[float] = None) -> 'Schedule':
        """Build the paper's Theta(t) = Omega0 t: constant speed `Omega0` [rad/s] (and `W0` [N])."""
        speed = check_number('Omega0', Omega0, 'rad/s')
        weight = None if W0 is None else Channel(_weight('W0', W0))
        return cls(Channel(speed), weight, f'constant {speed:g} rad/s')

    @classmethod
    def from_dict(cls, raw: Any, source: str = 'schedule') -> 'Schedule':
        """Build from the YAML mapping (module docstring).

        Raises
        ------
        ConfigError
            An unknown key, a missing value, a non-finite or negative number, overlapping
            segments; the message names the key (e.g. ``top_drive_speed.segments[1].duration``).
        """
        if not isinstance(raw, Mapping):
            raise ConfigError(source, raw, 'a mapping with keys ' + ', '.join(CHANNELS))
        for key in raw:
            if key not in _TOP_KEYS:
                raise ConfigError(str(key), raw[key],
                                  'a key of a schedule: ' + ', '.join(_TOP_KEYS))
        if not any(key in raw for key in CHANNELS):
            raise ConfigError(source, dict(raw), 'at least one of ' + ', '.join(CHANNELS))
        channels = {key: _channel(key, raw[key]) if key in raw else None for key in CHANNELS}
        return cls(channels['top_drive_speed'], channels['W0'], str(raw.get('description', '')))

    @property
    def end(self) -> float:
        """When the last segment of any channel ends [s]; the command is constant afterwards."""
        return max([c.end for c in (self.top_drive_speed, self.W0) if c is not None] + [0.0])

    def check_limits(self, params) -> None:
        """Refuse a schedule that would ask what the simulator refuses (`check_command` limits).

        The channels are piecewise linear, so their extremes are the initial values and the
        segment targets; the message names the first value out of range.
        """
        for name, channel in (('top_drive_speed', self.top_drive_speed), ('W0', self.W0)):
            if channel is None:
                continue
            values = [('initial', channel.initial)] + [
                (f'segments[{i}]', seg.target) for i, seg in enumerate(channel.segments)
                if seg.target is not None]
            for where, value in values:
                try:
                    check_command(params, value if name == 'top_drive_speed' else 0.0,
                                  value if name == 'W0' else 0.0)
                except ConfigError as exc:
                    raise ConfigError(f'{name}.{where}', value, exc.allowed) from None

    def reset(self) -> None:
        """Nothing to forget: a schedule is a pure function of time."""

    def update(self, t: float, measurement: Optional[Measurement] = None) -> SurfaceCommand:
        """Return the command at simulated time `t` [s]; `measurement` is ignored (open loop)."""
        speed = None if self.top_drive_speed is None else self.top_drive_speed.value(t)
        weight = None if self.W0 is None else self.W0.value(t)
        return SurfaceCommand(speed, weight)

    def __repr__(self) -> str:
        return (f'Schedule(top_drive_speed={self.top_drive_speed!r}, W0={self.W0!r}, '
                f'description={self.description!r})')


def load_schedule(path: str | Path) -> Schedule:
    """Read and validate a schedule YAML file (format in the module docstring).

    Raises
    ------
    ConfigError
        The file is missing or not YAML, or a value is invalid (the message names the key).
    """
    path = Path(path)
    return Schedule.from_dict(read_yaml(path, 'schedule_file'), source=str(path))


# -- parsing ------------------------------------------------------------------------------------
def _channel(name: str, raw: Any) -> Channel:
    if not isinstance(raw, Mapping):
        return Channel(_value(name, name, raw))
    allowed = ('initial', 'segments') + (('initial_rpm',) if name == 'top_drive_speed' else ())
    for key in raw:
        if key not in allowed:
            raise ConfigError(f'{name}.{key}', raw[key], 'one of ' + ', '.join(allowed))
    initial = _pick(name, f'{name}.', raw, 'initial')
    if initial is None:
        raise ConfigError(f'{name}.initial', None, f'a value [{_UNITS[name]}] (required)')
    segs = raw.get('segments', [])
    if not isinstance(segs, Sequence) or isinstance(segs, (str, bytes)):
        raise ConfigError(f'{name}.segments', segs, 'a list of hold / ramp / step entries')
    out: list[Segment] = []
    t = 0.0
    for i, entry in enumerate(segs):
        seg = _segment(name, f'{name}.segments[{i}]', entry, t, last=i == len(segs) - 1)
        out.append(seg)
        t = seg.end
    return Channel(initial, tuple(out))


def _segment(name: str, where: str, entry: Any, t_prev: float, last: bool) -> Segment:
    if not isinstance(entry, Mapping) or len(entry) != 1:
        raise ConfigError(where, entry, 'a mapping with one key: ' + ' | '.join(KINDS))
    kind, opts = next(iter(entry.items()))
    if kind not in KINDS:
        raise ConfigError(where, kind, ' | '.join(KINDS))
    opts = {} if opts is None else opts
    if not isinstance(opts, Mapping):
        raise ConfigError(f'{where}.{kind}', opts, 'a mapping of at, duration, to')
    allowed = {'at', 'duration'} if kind == 'hold' else {'at', 'duration', 'to'}
    if kind == 'step':
        allowed.discard('duration')
    if kind != 'hold' and name == 'top_drive_speed':
        allowed.add('to_rpm')
    for key in opts:
        if key not in allowed:
            raise ConfigError(f'{where}.{key}', opts[key], f'a key of {kind}: '
                              + ', '.join(sorted(allowed)))
    start = t_prev
    if 'at' in opts:
        start = check_number(f'{where}.at', opts['at'], 's')
        if start < t_prev:
            raise ConfigError(f'{where}.at', start, f'>= {t_prev:g} s (the end of the previous '
                              'segment; segments must not overlap)')
    target = None
    if kind != 'hold':
        target = _pick(name, f'{where}.', opts, 'to')
        if target is None:
            raise ConfigError(f'{where}.to', None, f'a target value [{_UNITS[name]}] (required)')
    duration = 0.0
    if kind == 'ramp':
        duration = check_number(f'{where}.duration', opts.get('duration'), 's')
        if duration <= 0.0:
            raise ConfigError(f'{where}.duration', duration, 'a time > 0 s')
    elif kind == 'hold':
        if 'duration' not in opts:
            if not last:
                raise ConfigError(f'{where}.duration', None, 'a time >= 0 s (only the last hold '
                                  'may omit it and hold for ever)')
            duration = math.inf
        else:
            duration = check_number(f'{where}.duration', opts['duration'], 's')
            if duration < 0.0:
                raise ConfigError(f'{where}.duration', duration, 'a time >= 0 s')
    return Segment(kind, start, duration, target)


def _pick(name: str, prefix: str, raw: Mapping[str, Any], key: str) -> Optional[float]:
    """`key` [channel unit] or `key_rpm` [rpm] (converted to rad/s); both is an error."""
    rpm_key = key + '_rpm'
    if key in raw and rpm_key in raw:
        raise ConfigError(prefix + rpm_key, raw[rpm_key], f'either {key} or {rpm_key}, not both')
    if rpm_key in raw:
        return _value(name, prefix + rpm_key, raw[rpm_key], 'rpm') * RPM
    if key in raw:
        return _value(name, prefix + key, raw[key])
    return None


def _value(channel: str, key: str, value: Any, unit: Optional[str] = None) -> float:
    if channel == 'W0':
        return _weight(key, value)
    return check_number(key, value, unit or _UNITS[channel])


def _weight(key: str, value: Any) -> float:
    w = check_number(key, value, 'N')
    if w < 0.0:
        raise ConfigError(key, w, 'a weight >= 0 N')
    return w
