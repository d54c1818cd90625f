"""What the non-ROS adapters expose, derived from the declared tables (nothing declared here twice).

Outputs are `SIGNALS` (name, unit, description); parameters are the schema's `SPECS` (kind, unit,
range, live or at reset); inputs are the surface commands, whose limits are the parameters that
`check_command` and `Simulator.set_motor_torque` read (top_drive_speed_max, W0_max, tau_min,
tau_max). SI units throughout.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from drill_twin.errors import ConfigError
from drill_twin.model.params import SPECS, Params, Spec, check_command
from drill_twin.model.signals import SIGNALS, Signal, signal

__all__ = ['Input', 'INPUTS', 'OUTPUTS', 'PARAMETERS', 'SPEED', 'WEIGHT', 'TORQUE',
           'check_input', 'input_spec']

SPEED, WEIGHT, TORQUE = 'top_drive_speed_setpoint', 'W0_setpoint', 'motor_torque_command'


@dataclass(frozen=True)
class Input:
    """One surface command an adapter accepts.

    Attributes
    ----------
    name : str
    unit : str
    description : str
    bounds : callable
        ``bounds(params) -> (low, high)`` in the unit: the limits the simulator enforces.
    start : callable
        ``start(params, start) -> value``: what the simulator holds at t = 0.
    """

    name: str
    unit: str
    description: str
    bounds: Callable[[Params], tuple[float, float]]
    start: Callable[[Params, str], float]


INPUTS: tuple[Input, ...] = (
    Input(SPEED, SPECS['Omega0'].unit, 'top-drive speed command (the ideal drive imposes it)',
          lambda p: (-p.top_drive_speed_max, p.top_drive_speed_max), lambda p, s: p.Omega0),
    Input(WEIGHT, SPECS['W0'].unit, 'weight-on-bit command',
          lambda p: (0.0, p.W0_max), lambda p, s: p.W0),
    Input(TORQUE, signal('motor_torque').unit, 'top-drive motor torque (inertia drive), held '
          'over each control period', lambda p: (p.tau_min, p.tau_max),
          lambda p, s: p.derived.T0 if s == 'nominal' else 0.0),
)
OUTPUTS: tuple[Signal, ...] = SIGNALS
PARAMETERS: dict[str, Spec] = SPECS
_BY_NAME = {i.name: i for i in INPUTS}


def input_spec(name: str, params: Params) -> Spec:
    """Return the `Spec` of input `name` under `params` (its range in the schema's words)."""
    low, high = _BY_NAME[name].bounds(params)
    return Spec('float', _BY_NAME[name].unit, _BY_NAME[name].description, low, high)


def check_input(name: str, value: object, params: Params) -> float:
    """Return `value` as a float if input `name` accepts it under `params`, else ConfigError.

    The set-points go through `check_command` (the simulator's own check); the motor torque must
    lie in [tau_min, tau_max] with the inertia drive (``top_drive: inertia``).
    """
    if name == TORQUE and params.top_drive != 'inertia':
        raise ConfigError('top_drive', params.top_drive, "inertia (a motor torque needs the "
                          "drive's inertia; the ideal drive imposes the speed)")
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(name, value, input_spec(name, params).allowed())
    if name == SPEED:
        return check_command(params, value, params.W0).top_drive_speed
    if name == WEIGHT:
        return check_command(params, 0.0, value).W0
    return input_spec(name, params).check(name, value)
