"""Surface control laws for Theta(t): pure objects with ``reset()`` and ``update(t, measurement)``.

The controller node wraps them; batch runs can call them directly. Closed-loop laws (PI,
SoftTorque, Z-Torque) join here by implementing `ControlLaw`.
"""
from drill_twin.control.base import ControlLaw, Measurement, SurfaceCommand
from drill_twin.control.schedule import RPM, Channel, Schedule, Segment, load_schedule

__all__ = ['ControlLaw', 'Measurement', 'SurfaceCommand', 'Schedule', 'Channel', 'Segment',
           'load_schedule', 'RPM']
