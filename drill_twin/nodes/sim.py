"""The simulator node (``ros2 run drill_twin sim``): the core's `Simulator` stepped in real time.

An adapter, no physics: a stepping thread (`_pacing.SteppingLoop`, absolute deadlines) advances
the model by one publish period per tick and publishes the state (`publishers.StatePublisher`,
topics of `drill_twin.interface.topics`) and /clock; the main thread spins for parameters,
services and the surface commands. The two share the simulator under a lock. With the inertia
drive (``top_drive: inertia``) a tick is one control period of the drive loop (`_drive_loop`):
a measurement out and a torque command in per period, lockstep or free-running, and the state
every few periods. With the ideal drive the measurement (``top_drive/measurement``) goes out every
``measurement_rate``, a whole number of ticks; in every mode it is read through the sensor model
of the ``measurement_*`` keys (`_measurement.SurfaceSensors`: noise, quantum, delay, seeded).

Parameters: every key of `Params` (declared once in `drill_twin.model.params`: range, unit,
live or at the next reset; defaults from ``config_file``) and the node's own timing keys
(`NODE_SPECS`). Their ROS descriptors derive from those declarations, so a parameter GUI offers
exactly the values the node accepts; a refusal names key, value and range. A failure of the
stepping thread (a model error, a bug) puts the node in the failed state: an ERROR diagnostic and
one error line; a reset starts it again.

The node composes pieces with one job each: `SteppingLoop` (deadlines), `DriveLoop` (the drive
loop), `StatePublisher` (topics out), `CommandInbox` (commands in: checks, queue, watchdog,
flood bound, a second publisher), `FlowControl` (a recorder's acknowledgements) and
`SimDiagnostics` (/diagnostics); the node itself steps, publishes, serves and takes parameters.
"""

from __future__ import annotations

if __name__ == '__main__':   # a signal during the imports below ends the process quietly
    from drill_twin.nodes import entry
    entry.quiet_start()

import math
import sys
import threading
from typing import Optional

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped, WrenchStamped
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from std_srvs.srv import SetBool, Trigger

from drill_twin.analysis.window import MetricsWindow
from drill_twin.errors import ConfigError, DrillTwinError
from drill_twin.interface import messages, qos, topics
from drill_twin.interface.sim_params import (SIM_NODE_SPECS, SIM_READ_ONLY_SPECS,
                                             measurement_sensors, measurement_stride,
                                             state_stride)
from drill_twin.model.params import LIVE_KEYS, SPECS, Params, load_params
from drill_twin.model.schemes import scheme_class
from drill_twin.model.simulator import Simulator
from drill_twin.nodes import runtime
from drill_twin.nodes._commands import CommandInbox
from drill_twin.nodes._descriptor import descriptor
from drill_twin.nodes._drive_loop import DriveLoop
from drill_twin.nodes._flow import FlowControl
from drill_twin.nodes._measurement import SurfaceSensors
from drill_twin.nodes._pacing import WAIT, SteppingLoop
from drill_twin.nodes._sim_diagnostics import SimDiagnostics
from drill_twin.nodes.publishers import StatePublisher

__all__ = ['SimNode', 'main', 'NODE_SPECS', 'descriptor']

_SWITCH_INTERVAL = 5e-4   # [s] the interpreter's GIL switch interval in the sim process

NODE_SPECS, _READ_ONLY = SIM_NODE_SPECS, SIM_READ_ONLY_SPECS
_LOOP_FAILED = 'failed: stepping thread: '
_TIMING = ('real_time_factor', 'publish_rate', 'max_catch_up')


class SimNode(Node):
    """Step the drill-string model in real time and publish its state; no physics here."""

    def __init__(self, **kwargs) -> None:
        super().__init__('sim', **kwargs)
        config = self.declare_parameter('config_file', '', ParameterDescriptor(
            description="parameter file; '' = config/paper.yaml", read_only=True)).value
        self._base = load_params(config or None)
        for name, spec in SPECS.items():
            self.declare_parameter(name, getattr(self._base, name), descriptor(spec))
        for name, (default, spec) in NODE_SPECS.items():
            self.declare_parameter(name, default, descriptor(spec))
        for name, (default, spec) in _READ_ONLY.items():
            self.declare_parameter(name, default, descriptor(spec, read_only=True))
        names = [*SPECS, *NODE_SPECS, *_READ_ONLY]
        self._cfg = {name: self.get_parameter(name).value for name in names}
        for name, (default, spec) in [*NODE_SPECS.items(), *_READ_ONLY.items()]:
            if not isinstance(default, bool):   # a bool: its type is the check
                self._cfg[name] = spec.check(name, self._cfg[name])
        params = self._model_params(self._cfg)
        self._sim = Simulator(params, start=self._cfg['start'])
        self._io = StatePublisher(self)
        self._drive = DriveLoop(self, self._io, self._cfg['lockstep'],
                                self._cfg['lockstep_timeout'])
        self._drive.configure(self._sim, self._cfg['control_period'])
        self._stride = 1            # control periods per published state
        self._measure_every = 1     # ideal drive: publish ticks per measurement
        self._next_measurement: Optional[float] = None   # [s] ideal drive; None: the next tick
        self._set_stride()
        self._configure_sensors()
        if self._cfg['lockstep'] and self._drive.run is None:
            self.get_logger().warning(
                'lockstep has no effect: the well runs its own drive (well.drive)'
                if self._sim.own_drive else f'lockstep has no effect with top_drive: '
                f'{params.top_drive} (no drive loop until a reset with top_drive: inertia)')
        self._sim_lock = threading.Lock()
        self._inbox = CommandInbox(self, lambda: self._sim.params)
        self._flow = FlowControl(self, self._cfg['ack_topic'], self._cfg['ack_ticks'],
                                 self._cfg['ack_timeout'])
        self._state = 'running'       # running | finished | failed: <reason>
        self._final_diagnostics = False   # publish /diagnostics now: the run finished
        self._next_profile: Optional[float] = None   # [s] next profile; None: next multiple
        self._metrics = MetricsWindow.of(params, self._cfg['metrics_period'])
        self._io.publish_params(self._sim.params)
        self.create_subscription(TwistStamped, topics.SPEED_COMMAND, self._speed_callback,
                                 qos.COMMAND_QOS)
        self.create_subscription(WrenchStamped, topics.WEIGHT_COMMAND, self._weight_callback,
                                 qos.COMMAND_QOS)
        self.create_subscription(WrenchStamped, topics.TORQUE_COMMAND, self._torque_callback,
                                 qos.COMMAND_QOS)
        if self._cfg['ack_topic']:
            self.create_subscription(ClockMsg, self._cfg['ack_topic'], self._ack_callback,
                                     qos.COMMAND_QOS)
        self.create_service(Trigger, '~/reset', self._reset_callback)
        self.create_service(SetBool, '~/pause', self._pause_callback)
        self._diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                               qos.DIAGNOSTICS_QOS)
        self._diagnostics = SimDiagnostics(self, lambda: dict(
            loop=self._loop, drive=self._drive, inbox=self._inbox, flow=self._flow,
            sim=self._sim, state=self.state, rtf=self._cfg['real_time_factor'],
            readers=self._io.readers()))
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self._cfg['stats_period'], self._stats_callback, clock=steady)
        self.create_timer(0.1, self._watchdog_callback, clock=steady)
        self.add_pre_set_parameters_callback(self._pre_set_callback)
        self.add_on_set_parameters_callback(self._on_set_callback)
        self.add_post_set_parameters_callback(self._post_set_callback)
        if self.get_parameter('use_sim_time').value:
            self.get_logger().warning('use_sim_time is true: the simulator owns /clock and paces '
                                      'itself on the wall clock; its timers ignore it')
        self._loop = SteppingLoop(self._advance, self._emit, self._tick_period(),
                                  self._cfg['real_time_factor'], self._cfg['max_catch_up'],
                                  on_error=self._loop_error)
        self._io.publish_clock(self._sim.t)
        self._loop.set_paused(bool(self._cfg['start_paused']))
        self._loop.start()
        self.get_logger().info(
            f'{self._describe(params)}; {self._cfg["publish_rate"]:g} Hz at real-time factor '
            f'{self._cfg["real_time_factor"]:g}' + (' (paused)' if self._loop.paused else '')
            + self._drive.describe(self._cfg['lockstep_timeout']))

    # -- helpers --------------------------------------------------------------------------------
    def _model_params(self, cfg: dict) -> Params:
        return self._base.replace(**{k: cfg[k] for k in SPECS})

    def _set_stride(self) -> None:
        run = self._drive.run
        self._stride = state_stride(self._cfg['publish_rate'], run.period) if run else 1
        self._measure_every = measurement_stride(self._cfg['publish_rate'],
                                                 self._cfg['measurement_rate'])

    def _measurement_period(self) -> float:
        """Return the simulated time between measurements [s] (a control period with a loop)."""
        run = self._drive.run
        return run.period if run else self._measure_every / self._cfg['publish_rate']

    def _configure_sensors(self) -> None:
        """Read the measurement through new sensors (at start and at every reset)."""
        period = self._measurement_period()
        self._io.sensors = SurfaceSensors(measurement_sensors(self._cfg, period))
        self._next_measurement = None
        if self._drive.run is None and abs(1.0 / period - self._cfg['measurement_rate']) > 1e-6:
            self.get_logger().warning(
                f'measurement_rate {self._cfg["measurement_rate"]:g} Hz -> {1.0 / period:g} Hz '
                f'(every {self._measure_every} publish ticks at publish_rate '
                f'{self._cfg["publish_rate"]:g} Hz)')

    def _measurement_due(self, t: float) -> bool:
        """Tell whether the ideal drive's state at `t` [s] is measured (every `_measure_every`)."""
        tick = 1.0 / self._cfg['publish_rate']
        if self._next_measurement is not None and t < self._next_measurement - 0.5 * tick:
            return False
        self._next_measurement = t + self._measure_every * tick
        return True

    def _tick_period(self) -> float:
        """Return the simulated time per tick [s]: a control period, else a publish period."""
        run = self._drive.run
        return run.period if run else 1.0 / self._cfg['publish_rate']

    def _publish_period(self) -> float:
        """Return the simulated time between published states [s]."""
        return self._tick_period() * self._stride

    def _describe(self, p: Params) -> str:
        torsion = f', {scheme_class(p).describe(p)}' if p.model == 'M2' else ''
        return (f'{p.model}{torsion}, alpha={p.alpha:g}, N2={p.N2}, start={self._sim.start}, '
                f'Omega0={p.Omega0:g} rad/s, W0={p.W0:g} N')

    def destroy_node(self) -> None:
        """Stop the stepping thread (`close`), then destroy the node."""
        self.close()
        super().destroy_node()

    def close(self) -> None:
        """Stop and join the stepping thread; log the totals (`destroy_node` calls it)."""
        if not self._loop.stop(timeout=3.0):
            self.get_logger().error('the stepping thread did not stop within 3 s')
        s = self._loop.stats()
        text = (f'stopped at t = {self._sim.t:.3f} s: {s.ticks_total} ticks, {s.overruns_total} '
                f'overruns, {s.slips_total} slips, achieved real-time factor '
                f'{s.achieved_rtf_total:.4f}, {self._inbox.rejected} commands rejected, '
                f'{self._inbox.dropped} dropped')
        text += self._drive.summary()
        if self.context.ok():
            self.get_logger().info(text)
        else:  # after a signal the context is gone, and with it /rosout: the console only
            print(f'[INFO] [{self.get_name()}]: {text}', file=sys.stderr, flush=True)

    # -- stepping thread ------------------------------------------------------------------------
    def _advance(self, period: float):
        with self._sim_lock:
            if self._state != 'running':
                return None
            pending = self._inbox.take()
            duration = self._cfg['duration']
            if duration > 0.0 and self._sim.t >= duration - 0.5 * period:
                self._state = 'finished'
                self._final_diagnostics = True   # sent from the watchdog's timer
                self.get_logger().info(f'duration {duration:g} s reached: stepping stops '
                                       '(reset to run again)')
                return None
            if self._flow.held_back(self._sim.t + period, max(self._publish_period(),
                                                              self._measurement_period())):
                self._inbox.put_back(pending)   # the commands wait for the step they belong to
                return None
            if pending:
                try:
                    self._sim.set_command(pending.get('speed'), pending.get('W0'))
                except ConfigError as exc:   # limits changed by a reset since it was checked
                    self.get_logger().warning(f'command rejected: {exc}')
            try:
                if self._drive.run is not None:
                    state = self._drive.step(self._sim)
                else:
                    state = self._sim.step(period)
                if state is None or state is WAIT:
                    return state
                # the string's messages are built now, before the tick's deadline: built after
                # it, they delayed the next tick (publish jitter p99 3.1 ms against 0.9 ms)
                return state, self._profile_messages(state)
            except (DrillTwinError, ValueError) as exc:   # ValueError: a non-finite profile
                self._state = f'failed: {exc}'
                self.get_logger().error(f'{exc}; stepping stops (reset to run again)')
                return None

    def _torque_callback(self, msg: WrenchStamped) -> None:
        refused = self._drive.receive(msg, self._sim.params, self._inbox.admit_torque)
        if refused is not None:
            self._inbox.heard()
            return self._inbox.reject(*refused)
        if self._drive.filed and self._drive.lockstep:   # the waiting step goes on at once
            self._loop.poke()

    def _ack_callback(self, msg: ClockMsg) -> None:
        self._flow.acknowledged(messages.seconds_of(msg.clock))
        # a tick held back goes on at once; a tick waiting for its deadline keeps to it (a wake
        # would emit it early and re-anchor: with acks coming every tick, far above real time)
        self._loop.poke()
        # a tick held back goes on at once; a tick waiting for its deadline keeps to it (a wake
        # would emit it early and re-anchor: with acks coming every tick, far above real time)
        self._loop.poke()

    def _emit(self, payload) -> None:
        state, profile = payload
        # Publish under the simulator's lock: a reset between `_advance` and here made this state
        # stale (it is ahead of the simulator's time), and it must not follow the reset's /clock.
        with self._sim_lock:
            if state.t > self._sim.t:
                return
            run, end = self._drive.run, self._cfg['duration']
            # every state with the ideal drive; with the drive loop every `stride` periods and the
            # last one of a run (so the bag and the state topics end at the duration too)
            full = (run is None or run.k % self._stride == 0
                    or (end > 0.0 and state.t >= end - 0.5 * run.period))
            try:
                if run is not None:   # the drive loop's measurement, every control period
                    self._drive.publish_measurement(state)
                elif self._measurement_due(state.t):
                    self._io.publish_measurement(state)
                if full:
                    self._io.publish(state, self._sim.params)
                if profile is not None:
                    self._io.publish_profile(profile)
            except ValueError as exc:   # a non-finite state is never published
                self._state = f'failed: {exc}'
                failed = exc
            else:
                failed = None
        if failed is not None:
            self.get_logger().error(str(failed))
            return
        if not full:
            return
        metrics = self._metrics.push(state)   # empties itself when time goes back (a reset)
        if metrics is not None:
            self._io.publish_metrics(metrics)

    def _profile_messages(self, state) -> Optional[tuple]:
        """Build the string (profile, markers) when `state` reaches the next profile time.

        Called under the simulator's lock right after the step, so the profile is the model's
        state of this tick. None when no profile is due.
        """
        rate = self._cfg['profile_rate']
        if rate <= 0.0:
            return None
        if self._next_profile is None:   # at the start: profiles at multiples of 1 / rate
            self._next_profile = math.ceil(state.t * rate - 1e-6) / rate
        if state.t < self._next_profile - 1e-9:
            return None
        self._next_profile = (math.floor(state.t * rate + 1e-6) + 1.0) / rate
        return self._io.profile_messages(messages.sampled_profile(self._sim), state,
                                         self._sim.params, self._sim.stuck())

    def _loop_error(self, exc: BaseException) -> None:
        """Fail the node until a reset: an exception escaped the stepping thread."""
        with self._sim_lock:
            self._state = f'{_LOOP_FAILED}{type(exc).__name__}: {exc}'
        if not self.context.ok():   # shutting down: publishing on a dead context fails
            return
        self.get_logger().error(f'stepping thread failed: {type(exc).__name__}: {exc}; '
                                'stepping stops (reset to run again)')

    # -- commands -------------------------------------------------------------------------------
    def _speed_callback(self, msg: TwistStamped) -> None:
        self._inbox.speed(msg.twist.angular.z)

    def _weight_callback(self, msg: WrenchStamped) -> None:
        self._inbox.weight(msg.wrench.force.z)

    def _watchdog_callback(self) -> None:
        self._inbox.check_graph()
        if self._final_diagnostics:   # the run's figures at its end, not up to a period later
            self._final_diagnostics = False
            self._stats_callback()

        def held() -> str:
            c, run = self._sim.command, self._drive.run
            what = (f'motor torque {run.applied:g} N m' if run is not None
                    else f'top-drive speed {c.top_drive_speed:g} rad/s')
            return f'{what}, W0 {c.W0:g} N'
        self._inbox.watch(self._cfg['command_timeout'],
                          self._state == 'running' and not self._loop.paused, held)

    # -- services -------------------------------------------------------------------------------
    def _reset_callback(self, request: Trigger.Request, response: Trigger.Response):
        try:
            params = self._model_params(self._cfg)
            with self._sim_lock:
                self._sim.reset(params, self._cfg['start'])
                self._drive.configure(self._sim, self._cfg['control_period'])
                self._set_stride()
                self._configure_sensors()
                loop_failed = self._state.startswith(_LOOP_FAILED)
                self._state = 'running'
                self._flow.reset()
                self._next_profile = None
            self._inbox.clear()
        except DrillTwinError as exc:
            response.success, response.message = False, str(exc)
            return response
        self._metrics.configure(params)
        self._loop.set_timing(period=self._tick_period())
        if loop_failed:   # the loop idled itself on the failure: step again
            self._loop.set_paused(False)
        self._io.publish_params(params)
        self._io.publish_clock(0.0)
        self._loop.wake()
        response.success, response.message = True, 'reset to t = 0: ' + self._describe(params)
        self.get_logger().info(response.message)
        return response

    def _pause_callback(self, request: SetBool.Request, response: SetBool.Response):
        self._loop.set_paused(bool(request.data))
        word = 'paused' if request.data else 'running'
        response.success, response.message = True, f'{word} at t = {self._sim.t:.6f} s'
        self.get_logger().info(response.message)
        return response

    # -- parameters (Jazzy's three hooks) -------------------------------------------------------
    def _pre_set_callback(self, parameters: list[Parameter]) -> list[Parameter]:
        """Accept integers for double parameters (``ros2 param set /sim publish_rate 200``)."""
        out = []
        for p in parameters:
            if (p.type_ == Parameter.Type.INTEGER and self.has_parameter(p.name)
                    and self.get_parameter(p.name).type_ == Parameter.Type.DOUBLE):
                p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
            out.append(p)
        return out

    def _on_set_callback(self, parameters: list[Parameter]) -> SetParametersResult:
        """Validate with the declared rules (`Params` for the model keys).

        The reason of a refusal names key, value and range.
        """
        cfg = dict(self._cfg, **{p.name: p.value for p in parameters})
        reason = ''
        try:
            for p in parameters:
                if p.name in NODE_SPECS:
                    cfg[p.name] = NODE_SPECS[p.name][1].check(p.name, p.value)
            if any(p.name in SPECS for p in parameters):
                self._model_params(cfg)
        except ConfigError as exc:
            reason = str(exc)
            self.get_logger().warning(f'parameters rejected: {reason}')
        return SetParametersResult(successful=not reason, reason=reason)

    def _post_set_callback(self, parameters: list[Parameter]) -> None:
        """Apply accepted values: timing and W0/Omega0 at once, the model at the next reset."""
        changed = {p.name: p.value for p in parameters if p.name in self._cfg}
        self._cfg.update(changed)
        if 'metrics_period' in changed:
            self._metrics.period = changed['metrics_period']
        if any(name in changed for name in _TIMING):
            with self._sim_lock:
                self._set_stride()
            self._loop.set_timing(period=self._tick_period(),
                                  rtf=self._cfg['real_time_factor'],
                                  max_catch_up=self._cfg['max_catch_up'])
        if 'Omega0' in changed:
            self._inbox.set('speed', changed['Omega0'])
        if 'W0' in changed:
            self._inbox.set('W0', changed['W0'])
        self._flow.ticks = self._cfg['ack_ticks']
        self._flow.timeout = self._cfg['ack_timeout']
        if 'duration' in changed:
            with self._sim_lock:
                if self._state == 'finished':
                    self._state = 'running'
            self._loop.wake()
        later = [f'{k}={v!r}' for k, v in changed.items()
                 if (k in SPECS and k not in LIVE_KEYS) or k in ('start', 'control_period')]
        if later:
            self.get_logger().info(', '.join(later) + ' will apply at the next reset')

    # -- diagnostics ----------------------------------------------------------------------------
    def _stats_callback(self) -> None:
        self._diag_pub.publish(self.diagnostics())

    @property
    def state(self) -> str:
        """'running', 'paused', 'finished' or 'failed: <reason>'."""
        paused = self._loop.paused and self._state == 'running'
        return 'paused' if paused else self._state

    def diagnostics(self) -> DiagnosticArray:
        """Build the /diagnostics message now (`SimDiagnostics`)."""
        return self._diagnostics.message()


def main(args: Optional[list[str]] = None) -> int:
    """Entry point ``sim``: run the simulator node (exit codes: `drill_twin.nodes.runtime`)."""
    # The stepping thread waits for the GIL when it wakes; by default the main thread keeps it
    # up to 5 ms. A shorter switch interval bounds that wait (the publish jitter) near 1 ms.
    sys.setswitchinterval(_SWITCH_INTERVAL)
    # rclpy's EventsExecutor takes a torque command in a third of the SingleThreadedExecutor's
    # time under the stepping thread's load: 0.3 % of 2 ms drive-loop periods missed, not 5 %
    return runtime.run('sim', SimNode, args, executor=EventsExecutor)


if __name__ == '__main__':
    sys.exit(main())
