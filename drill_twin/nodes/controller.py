"""The surface-controller node (``ros2 run drill_twin controller``): commands Theta(t).

An adapter around a pure control law (`drill_twin.control`): a timer on the node's clock (the
simulator's /clock when ``use_sim_time`` is true, as the launcher sets it) calls
``law.update(t)`` and publishes the command when it changes; a wall-clock heartbeat repeats the
last command (every ``heartbeat_period``), so the simulator sees a live controller, also while
simulated time stands still (paused). When simulated time jumps back (the simulator was reset),
the law is reset and the command sent at once.
"""

from __future__ import annotations

if __name__ == '__main__':   # a signal during the imports below ends the process quietly
    from drill_twin.nodes import entry
    entry.quiet_start()

import sys
import time
from typing import Optional

from geometry_msgs.msg import TwistStamped, WrenchStamped
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter

from drill_twin.control import ControlLaw, Schedule, SurfaceCommand, load_schedule
from drill_twin.interface import messages, qos, topics
from drill_twin.model.params import load_params
from drill_twin.nodes import runtime

__all__ = ['ControllerNode', 'main']


class ControllerNode(Node):
    """Publish the surface command of a pure control law on simulated time; no physics here."""

    def __init__(self, **kwargs) -> None:
        super().__init__('controller', **kwargs)
        config = self.declare_parameter('config_file', '', ParameterDescriptor(
            description="parameter file for the default Omega0; '' = config/paper.yaml",
            read_only=True)).value
        schedule = self.declare_parameter('schedule_file', '', ParameterDescriptor(
            description="schedule YAML (config/schedule_*.yaml); '' = constant Omega0",
            read_only=True)).value
        self._limits = load_params(config or None)
        limit = self._limits.top_drive_speed_max
        omega0 = self.declare_parameter('Omega0', self._limits.Omega0, ParameterDescriptor(
            description='constant top-drive speed without a schedule [rad/s]; live',
            floating_point_range=[FloatingPointRange(from_value=-limit, to_value=limit)])).value
        self._period = self.declare_parameter('period', 0.01, ParameterDescriptor(
            description='command period [s of simulated time]', read_only=True,
            floating_point_range=[FloatingPointRange(from_value=1e-3, to_value=10.0)])).value
        heartbeat = self.declare_parameter('heartbeat_period', 0.2, ParameterDescriptor(
            description='repeat the last command at least this often [s wall]', read_only=True,
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=10.0)])).value
        self._law: ControlLaw = (load_schedule(schedule) if schedule
                                 else Schedule.constant(omega0))
        if schedule:
            self._law.check_limits(self._limits)
        self._schedule_file = schedule
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        self._t0: Optional[float] = None      # first wall time without use_sim_time [s]
        self._last_t = -float('inf')
        self._last: Optional[tuple[SurfaceCommand, float]] = None
        self._last_wall = 0.0
        self._speed_pub = self.create_publisher(TwistStamped, topics.SPEED_COMMAND,
                                                qos.COMMAND_QOS)
        self._weight_pub = self.create_publisher(WrenchStamped, topics.WEIGHT_COMMAND,
                                                 qos.COMMAND_QOS)
        self.create_timer(self._period, self._tick_callback)
        self.create_timer(heartbeat, self._heartbeat_callback,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._heartbeat = heartbeat
        self.add_on_set_parameters_callback(self._on_set_callback)
        self.add_post_set_parameters_callback(self._post_set_callback)
        clock = 'simulated time (/clock)' if self._sim_time else 'wall time from start'
        what = f'schedule {schedule}' if schedule else f'constant {omega0:g} rad/s'
        self.get_logger().info(f'{what}, every {self._period:g} s of {clock}')

    def _now(self) -> float:
        """Control time [s]: simulated time, or wall time since the first tick."""
        t = self.get_clock().now().nanoseconds * 1e-9
        if self._sim_time:
            return t
        if self._t0 is None:
            self._t0 = t
        return t - self._t0

    def _tick_callback(self) -> None:
        t = self._now()
        jumped = t < self._last_t
        if jumped:   # simulated time went back: the simulator was reset
            self._law.reset()
            self.get_logger().info(f'time went back to {t:.3f} s: control law reset')
        self._last_t = t
        command = self._law.update(t)
        # a setpoint that did not change is not sent again each tick: the heartbeat repeats it
        if jumped or self._last is None or command != self._last[0]:
            self._publish(command, t)

    def _heartbeat_callback(self) -> None:
        if time.monotonic() - self._last_wall < 0.5 * self._heartbeat:   # sent lately
            return
        if self._last is None:   # nothing sent yet (simulated time not running): send t = now
            t = max(self._now(), 0.0)
            self._publish(self._law.update(t), t)
        else:   # the same command, stamped now (simulated time): plotted by header stamp
            self._publish(self._last[0], max(self._now(), 0.0))

    def _publish(self, command: SurfaceCommand, t: float) -> None:
        if command.top_drive_speed is not None:
            self._speed_pub.publish(messages.speed_command_msg(command.top_drive_speed, t))
        if command.W0 is not None:
            self._weight_pub.publish(messages.weight_command_msg(command.W0, t))
        self._last, self._last_wall = (command, t), time.monotonic()

    def _on_set_callback(self, parameters: list[Parameter]) -> SetParametersResult:
        for p in parameters:
            if p.name == 'Omega0' and self._schedule_file:
                return SetParametersResult(successful=False, reason='Omega0 is unused while a '
                                           f'schedule runs ({self._schedule_file})')
        return SetParametersResult(successful=True)

    def _post_set_callback(self, parameters: list[Parameter]) -> None:
        for p in parameters:
            if p.name == 'Omega0':
                self._law = Schedule.constant(float(p.value))
                self.get_logger().info(f'constant {float(p.value):g} rad/s')


def main(args: Optional[list[str]] = None) -> int:
    """Entry point ``controller`` (exit codes: `drill_twin.nodes.runtime`)."""
    return runtime.run('controller', ControllerNode, args)


if __name__ == '__main__':
    sys.exit(main())
