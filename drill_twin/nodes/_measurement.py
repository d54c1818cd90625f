"""The simulator's surface measurement as a rig's sensors read it: noise, quantum, delay, seeded.

`SurfaceSensors` turns the state at t_k into the ``top_drive/measurement`` stamped t_k through the
drive laws' sensor model (`control.drive.Sensors`: Gaussian noise, then quantisation, then a delay
of whole sample periods); the top-drive angle goes through the same delay line (no noise). One
reading per stamp: a measurement published again (the drive loop's lockstep re-publishes the one
it waits on) is the same message, and the noise and delay line do not move on.
"""
from __future__ import annotations

from collections import deque
from typing import Optional

from drill_twin.control.drive import SensorConfig, Sensors
from drill_twin.interface import messages

__all__ = ['SurfaceSensors']


class SurfaceSensors:
    """The measurement of each state, read through `config` (module docstring)."""

    def __init__(self, config: Optional[SensorConfig] = None) -> None:
        self.config = config or SensorConfig()
        self._sensors = Sensors(self.config)
        self.reset()

    def reset(self) -> None:
        """Start again (a simulator reset): the seed's noise, an empty delay line."""
        self._sensors.reset()
        self._angles: deque = deque(maxlen=self.config.delay_periods + 1)
        self._last: Optional[tuple[float, object]] = None

    def message(self, state):
        """Return the top_drive/measurement of `state` (a `BitState`) as read.

        ValueError if not finite.
        """
        if self._last is not None and self._last[0] == state.t:
            return self._last[1]
        msg = messages.drive_measurement_msg(state)   # checks the true values first
        if not self.config.ideal:
            read = self._sensors.measure({name: getattr(state, name) for name in
                                          ('theta_dot', 'motor_torque', 'surface_torque')})
            if not self._angles:
                self._angles.extend([state.theta] * self.config.delay_periods)
            self._angles.append(state.theta)
            msg = messages.drive_measurement_msg(state, dict(read, theta=self._angles[0]))
        self._last = (state.t, msg)
        return msg
