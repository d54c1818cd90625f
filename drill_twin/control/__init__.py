"""Surface control laws for Theta(t): pure objects with ``reset()`` and ``update(t, measurement)``.

The controller node wraps them; batch runs can call them directly. Open loop: `Schedule`. Closed
loop, the top-drive laws (`laws`: `StiffPI`, `SoftTorque`, `ZTorque`, `ImpedanceMatching`),
sampled every control period on surface measurements (`drive`: sensors, motor limits, the
zero-order hold) and their impedance view (`impedance`: Z_TD, reflection coefficients, the first
mode).
"""
from drill_twin.control.base import ControlLaw, Measurement, SurfaceCommand
from drill_twin.control.drive import (MOTOR_TORQUE, OMEGA, STRING_TORQUE, DriveCommand,
                                      ZeroOrderHold, MotorLimits, SensorChannel, SensorConfig,
                                      Sensors)
from drill_twin.control.impedance import (drive_impedance, held_top_first_mode, pipe_impedance,
                                          reflection_coefficient, string_first_mode,
                                          two_inertia_first_mode)
from drill_twin.control.laws import (LAWS, TORQUE_LAWS, DriveConfig, ImpedanceMatching,
                                     ImpedanceMatchingTuning, SoftTorque, SoftTorqueTuning,
                                     StiffPI, StiffPITuning, ZTorque, ZTorqueTuning,
                                     drive_law_from_dict)
from drill_twin.control.schedule import RPM, Channel, Schedule, Segment, load_schedule

__all__ = ['ControlLaw', 'Measurement', 'SurfaceCommand', 'Schedule', 'Channel', 'Segment',
           'load_schedule', 'RPM',
           'DriveCommand', 'ZeroOrderHold', 'MotorLimits', 'SensorChannel', 'SensorConfig',
           'Sensors',
           'OMEGA', 'MOTOR_TORQUE', 'STRING_TORQUE',
           'DriveConfig', 'StiffPI', 'SoftTorque', 'ZTorque', 'ImpedanceMatching',
           'StiffPITuning', 'SoftTorqueTuning', 'ZTorqueTuning', 'ImpedanceMatchingTuning',
           'LAWS', 'TORQUE_LAWS', 'drive_law_from_dict',
           'two_inertia_first_mode', 'held_top_first_mode', 'string_first_mode',
           'pipe_impedance', 'drive_impedance', 'reflection_coefficient']
