"""The drive-controller node (``ros2 run drill_twin drive_controller``): a law in the loop.

The shape of a rig, where the drive controller is a box of its own: it sees only the surface
measurements the simulator publishes (``top_drive/measurement``: top-drive speed, motor torque,
string torque), runs a drive law of `drill_twin.control.laws` (stiff PI, SoftTorque, Z-Torque)
and answers each measurement stamped t_k with a torque command stamped t_k
(``top_drive/torque_command``). An adapter, no physics: the law is the one `drill-twin
controllers` runs in batch, at the same control period (the simulator's wave grid: both derive
it from the parameter file with `top_drive.control_period`), so a simulator in lockstep gives
the batch run to round-off.

A measurement seen again (the simulator re-sends the one it waits on) is answered with the same
command, without running the law again; a stamp earlier than the last (the simulator was reset)
resets the law. Period k is read from the stamp as round(t / Ts), so the law sees k Ts exactly.
"""

from __future__ import annotations

if __name__ == '__main__':   # a signal during the imports below ends the process quietly
    from drill_twin.nodes import entry
    entry.quiet_start()

import sys
from typing import Optional

from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState

from drill_twin.control.laws import TORQUE_LAWS, drive_law_from_dict
from drill_twin.errors import ConfigError
from drill_twin.interface import messages, qos, topics
from drill_twin.interface.sim_params import SIM_NODE_SPECS
from drill_twin.model.params import load_params, read_yaml
from drill_twin.model.top_drive import control_period
from drill_twin.nodes import runtime
from drill_twin.nodes._descriptor import descriptor

__all__ = ['DriveControllerNode', 'build_law', 'main']

_STAMP_TOL = 1e-6   # [s] a stamp this far from k Ts is not on the law's period


def build_law(drive: Optional[dict], params, period: float):
    """Build the law of mapping `drive` (`drive_law_from_dict`; None: the stiff PI) for `params`.

    Its period is `period` [s] (or the mapping's) moved to the nearest whole number of wave steps
    (`control_period`). Impedance matching is refused: it is an implicit boundary a solver
    applies at each of its steps, not a torque a separate controller can send.
    """
    raw = dict(drive or {'law': TORQUE_LAWS[0]})
    asked = SIM_NODE_SPECS['control_period'][1].check('period', raw.get('period', period))
    raw['period'] = control_period(params, asked)
    law = drive_law_from_dict(raw, params)
    if law.name not in TORQUE_LAWS:
        raise ConfigError('law', law.name, ' | '.join(TORQUE_LAWS) + ' '
                          '(impedance matching is the solver\'s implicit boundary, an upper '
                          'bound, not a torque command; `drill-twin controllers` runs it)')
    return law


class DriveControllerNode(Node):
    """Answer each surface measurement with the torque of a drive law; no physics here."""

    def __init__(self, **kwargs) -> None:
        super().__init__('drive_controller', **kwargs)
        config = self.declare_parameter('config_file', '', ParameterDescriptor(
            description="parameter file of the simulated string (Z_p, Omega0, the wave grid); "
                        "'' = config/paper.yaml", read_only=True)).value
        drive_file = self.declare_parameter('drive_file', '', ParameterDescriptor(
            description="drive law YAML (a drive_law_from_dict mapping, e.g. law: soft_torque); "
                        "'' = the stiff PI speed loop", read_only=True)).value
        default, spec = SIM_NODE_SPECS['control_period']   # the simulator's, declared once
        period = self.declare_parameter('control_period', default,
                                        descriptor(spec, read_only=True)).value
        params = load_params(config or None)
        drive = read_yaml(drive_file, 'drive_file') if drive_file else None
        if drive is not None and not isinstance(drive, dict):
            raise ConfigError('drive_file', drive_file, 'a YAML mapping (law: ..., tuning: ...)')
        self.law = build_law(drive, params, period)
        self.period = self.law.period
        self._k: Optional[int] = None      # the period answered last
        self._last: Optional[WrenchStamped] = None
        self._off_grid_warned = False
        self.answered = self.repeated = self.skipped = 0
        self._pub = self.create_publisher(WrenchStamped, topics.TORQUE_COMMAND, qos.COMMAND_QOS)
        self.create_subscription(JointState, topics.DRIVE_MEASUREMENT, self._measurement_callback,
                                 qos.COMMAND_QOS)
        self.get_logger().info(
            f'{self.law.name} every {self.period * 1e3:.6g} ms: '
            f'{self.resolve_topic_name(topics.DRIVE_MEASUREMENT)} -> '
            f'{self.resolve_topic_name(topics.TORQUE_COMMAND)}')

    def _measurement_callback(self, msg: JointState) -> None:
        reading = messages.drive_measurement_values(msg)
        if reading is None:
            self.get_logger().warning('measurement without a top_drive speed: ignored')
            return
        t, measurement = reading
        k = int(round(t / self.period))
        if not self._off_grid_warned and abs(t - k * self.period) > _STAMP_TOL:
            self._off_grid_warned = True
            self.get_logger().warning(
                f'measurement stamped {t:.9f} s is not on the law\'s period {self.period:.9g} s: '
                'is the simulator\'s control_period (and parameter file) the same?')
        if self._k is not None:
            if k == self._k:            # sent again while the simulator waits: same answer
                self.repeated += 1
                self._pub.publish(self._last)
                return
            if k < self._k:             # the simulator was reset: time starts again
                self.law.reset()
                self.get_logger().info(f'time went back to {t:.3f} s: drive law reset')
            elif k > self._k + 1:
                self.skipped += k - self._k - 1
        cmd = self.law.update(k * self.period, measurement)
        self._last = messages.torque_command_msg(cmd.motor_torque, t, cmd.W0)
        self._k = k
        self.answered += 1
        self._pub.publish(self._last)

    def destroy_node(self) -> None:
        """Log the totals, then destroy the node."""
        text = (f'{self.answered} periods answered, {self.repeated} repeated measurements, '
                f'{self.skipped} periods never seen, {self.law.rejected} readings rejected')
        if self.context.ok():
            self.get_logger().info(text)
        else:
            print(f'[INFO] [{self.get_name()}]: {text}', file=sys.stderr, flush=True)
        super().destroy_node()


def main(args: Optional[list[str]] = None) -> int:
    """Entry point ``drive_controller`` (exit codes: `drill_twin.nodes.runtime`)."""
    return runtime.run('drive_controller', DriveControllerNode, args, executor=EventsExecutor)


if __name__ == '__main__':
    sys.exit(main())
