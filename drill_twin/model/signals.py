"""The twin's output signals, declared once: name, unit, description, and where each one goes.

Every consumer derives from `SIGNALS`: the kernel's output columns (`COLUMNS`, `column`), the
units (`UNITS`), the CSV header (`csv_header`), the `sensor_msgs/JointState` packing and its
inverse (`JOINTS`), the std_msgs/Float64 convenience topics (`SCALAR_TOPICS`) and the README's
topic table. Adding an output is one row here plus the kernel line that computes it.

SI units throughout (REP 103). x is positive downward, into the rock.
"""
from __future__ import annotations

from dataclasses import dataclass, make_dataclass
from typing import Optional

__all__ = ['Signal', 'SIGNALS', 'BitState', 'COLUMNS', 'UNITS', 'JOINT_NAMES', 'JOINTS',
           'SCALAR_TOPICS',
           'column', 'csv_header', 'signal']


@dataclass(frozen=True)
class Signal:
    """One output of the simulator.

    Attributes
    ----------
    name : str
        Column name, `BitState` field and CSV column.
    unit : str
        SI unit ('-' for none).
    description : str
        One line for docs and plots.
    joint : (str, str) or None
        (joint name, 'position' | 'velocity' | 'effort') in the ``joint_states`` message.
    topic : str or None
        Relative std_msgs/Float64 convenience topic (unstamped).
    """

    name: str
    unit: str
    description: str
    joint: Optional[tuple[str, str]] = None
    topic: Optional[str] = None


SIGNALS: tuple[Signal, ...] = (
    Signal('t', 's', 'simulated time'),
    Signal('omega', 'rad/s', 'bit angular speed', ('bit', 'velocity'), 'bit/angular_speed'),
    Signal('T', 'N m', 'torque on bit (the rock on the bit)', ('bit', 'effort'), 'bit/torque'),
    Signal('d', 'm', 'depth of cut per blade', None, 'bit/depth_of_cut'),
    Signal('W', 'N', 'weight on bit (the rock on the bit)', ('bit_axial', 'effort'),
           'bit/weight'),
    Signal('v', 'm/s', 'bit axial speed, rate of penetration', ('bit_axial', 'velocity'),
           'bit/rop'),
    Signal('U', 'm', 'bit position, positive into the rock', ('bit_axial', 'position'),
           'bit/position'),
    Signal('phi', 'rad', 'bit angle', ('bit', 'position')),
    Signal('theta', 'rad', 'top-drive angle', ('top_drive', 'position'), 'top_drive/angle'),
    Signal('theta_dot', 'rad/s', 'top-drive speed', ('top_drive', 'velocity'), 'top_drive/speed'),
    Signal('surface_torque', 'N m', 'torque the top drive applies to the string',
           ('top_drive', 'effort'), 'top_drive/torque'),
    Signal('W0', 'N', 'weight-on-bit set-point in force (commanded)', None, 'bit/weight_setpoint'),
    Signal('motor_torque', 'N m', 'top-drive motor torque, held over each control period (ideal '
           'drive: the torque that keeps the imposed speed, = surface_torque)', None,
           'top_drive/motor_torque'),
)

COLUMNS: tuple[str, ...] = tuple(s.name for s in SIGNALS)
UNITS: dict[str, str] = {s.name: s.unit for s in SIGNALS}
#: joint names of ``joint_states``, top to bottom: the revolute top drive and bit, then the bit's
#: prismatic axial joint.
JOINT_NAMES: tuple[str, ...] = ('top_drive', 'bit', 'bit_axial')
#: (joint, field) -> signal name, the JointState packing (its inverse is the same table).
JOINTS: dict[tuple[str, str], str] = {s.joint: s.name for s in SIGNALS if s.joint}
#: relative Float64 topic -> signal name.
SCALAR_TOPICS: dict[str, str] = {s.topic: s.name for s in SIGNALS if s.topic}
_BY_NAME = {s.name: s for s in SIGNALS}
assert {s.joint[0] for s in SIGNALS if s.joint} == set(JOINT_NAMES)

BitState = make_dataclass('BitState', [(s.name, float) for s in SIGNALS], frozen=True)
BitState.__module__ = __name__
BitState.__doc__ = ('The outputs at one instant of simulated time, one float field per signal of '
                    '`SIGNALS` (SI units): ' + ', '.join(f'{s.name} [{s.unit}]' for s in SIGNALS))


def column(name: str) -> int:
    """Index of signal `name` in the kernel's output rows."""
    return COLUMNS.index(name)


def signal(name: str) -> Signal:
    """Return the `Signal` called `name` (KeyError naming the known ones otherwise)."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise KeyError(f'{name!r} is no signal; known: {", ".join(COLUMNS)}') from None


def csv_header() -> str:
    """Return the CSV header line: ``name [unit]`` per column."""
    return ','.join(f'{s.name} [{s.unit}]' for s in SIGNALS)
