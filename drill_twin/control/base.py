"""What every surface control law shares: the command it returns and the interface it keeps.

A control law is a pure object: ``reset()`` forgets its history, ``update(t, measurement)`` gives
the surface command for simulated time ``t`` [s]. It holds no ROS, no clock and no I/O, so the
same object drives the controller node and batch runs (``Simulator.set_command``, then ``step``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Optional, Protocol, runtime_checkable

__all__ = ['SurfaceCommand', 'ControlLaw', 'Measurement']

#: What a closed-loop law may read: named signals in SI units, e.g. 'omega' [rad/s], 'T' [N m],
#: 'surface_torque' [N m], 'W' [N] (the names of `drill_twin.model.simulator.BitState`).
Measurement = Mapping[str, float]


@dataclass(frozen=True)
class SurfaceCommand:
    """The surface command of one instant; None leaves that input as it is.

    Attributes
    ----------
    top_drive_speed : float or None
        Top-drive speed setpoint [rad/s].
    W0 : float or None
        Weight-on-bit setpoint [N].
    """

    top_drive_speed: Optional[float]
    W0: Optional[float] = None


@runtime_checkable
class ControlLaw(Protocol):
    """The interface of a surface control law (open loop or closed loop)."""

    def reset(self) -> None:
        """Forget all history: the next `update` is the first one (time may restart at 0)."""

    def update(self, t: float, measurement: Optional[Measurement] = None) -> SurfaceCommand:
        """Return the command at simulated time `t` [s] given the latest `measurement`."""
