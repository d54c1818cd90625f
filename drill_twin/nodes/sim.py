"""The simulator node (``ros2 run drill_twin sim``): the core's `Simulator` stepped in real time.

An adapter, no physics: a stepping thread (`_pacing.SteppingLoop`, absolute deadlines) advances
the model by one publish period per tick and publishes the state (`_ros_io.StatePublisher`) and
/clock; the main thread spins a SingleThreadedExecutor for parameters, services and the surface
command. The two share the simulator under a lock. Topics, parameters and services: README.

Besides the state (definitions and message builders: `_ros_io`), every ``metrics_period`` [s]
of simulated time the stick-slip metrics over the last ``severity_window`` seconds (`Params`):
``bit/severity``, ``bit/stick_fraction``, ``bit/backward_fraction``, ``bit/bounce_fraction`` [-],
``bit/angular_speed_mean`` [rad/s], ``bit/rop_mean`` [m/s] (Float64; the stepping thread keeps the
window, `_ros_io.MetricsWindow`: O(1) per tick); and, latched (TRANSIENT_LOCAL, depth 1), the
running `Params.as_dict()` as YAML on ``params`` (String), at start-up and after every reset.
"""
from __future__ import annotations

import math
import sys
import threading
import time
from typing import Optional

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64
from std_srvs.srv import SetBool, Trigger

from drill_twin.errors import ConfigError, ModelError
from drill_twin.model.params import Params, load_params
from drill_twin.model.simulator import STARTS, Simulator, check_command
from drill_twin.nodes import _ros_io as io
from drill_twin.nodes._pacing import SteppingLoop

__all__ = ['SimNode', 'main', 'REAL_TIME_FACTOR_RANGE', 'PUBLISH_RATE_RANGE']

STRUCTURAL = ('model', 'alpha', 'N1', 'N2', 'start', 'top_drive_speed_max', 'W0_max')  # at reset
_MODEL_KEYS = ('model', 'alpha', 'N1', 'N2', 'Omega0', 'W0', 'top_drive_speed_max',
               'W0_max')   # validated by Params
_TIMING = ('real_time_factor', 'publish_rate', 'max_catch_up')
_WARN_EVERY = 1.0   # [s] wall: rejected commands are logged at most this often
_SWITCH_INTERVAL = 5e-4   # [s] the interpreter's GIL switch interval in the sim process


REAL_TIME_FACTOR_RANGE = (0.0, 1000.0)   # [-]; 0 = as fast as possible
PUBLISH_RATE_RANGE = (1.0, 1000.0)       # [Hz] of simulated time


def _float(text: str, low: float, high: float) -> ParameterDescriptor:
    return ParameterDescriptor(description=text, floating_point_range=[
        FloatingPointRange(from_value=low, to_value=high, step=0.0)])


def _descriptors(base: Params) -> dict[str, tuple[object, ParameterDescriptor]]:
    """Every parameter: (default, descriptor). Model defaults come from the config file."""
    return {
        'model': (base.model, ParameterDescriptor(
            description='M1 (2-DOF) | M2 (torsional wave equation); applies at the next reset')),
        'alpha': (base.alpha, _float('M2 wave-speed parameter in (0, 1] [-]; next reset',
                                     0.0, 1.0)),
        'N1': (base.N1, ParameterDescriptor(
            description='M2 torsional elements [-]; next reset',
            integer_range=[IntegerRange(from_value=2, to_value=4096, step=1)])),
        'N2': (base.N2, ParameterDescriptor(
            description='depth-of-cut grid nodes per blade sector [-]; next reset',
            integer_range=[IntegerRange(from_value=2, to_value=4096, step=1)])),
        'start': ('paper', ParameterDescriptor(
            description='paper (eqs 17-19) | nominal (steady solution); next reset')),
        'Omega0': (base.Omega0, _float('top-drive speed held while no command arrives [rad/s]; '
                                       'live', 0.0, 1000.0)),
        'W0': (base.W0, _float('weight on bit held while no command arrives [N]; live',
                               0.0, 1.0e8)),
        'real_time_factor': (1.0, _float('1 real time, 2 twice as fast, 0 as fast as possible '
                                         '[-]; live', *REAL_TIME_FACTOR_RANGE)),
        'publish_rate': (100.0, _float('state topics and /clock, per simulated second [Hz]; '
                                       'live', *PUBLISH_RATE_RANGE)),
        'duration': (0.0, _float('stop stepping at this simulated time, 0 = never [s]; live',
                                 0.0, 1.0e9)),
        'command_timeout': (1.0, _float('warn once when no command arrived for this long [s '
                                        'wall]; live', 0.01, 3600.0)),
        'top_drive_speed_max': (base.top_drive_speed_max, _float(
            'speed commands beyond +-this are rejected [rad/s]; next reset', 0.0, 1000.0)),
        'W0_max': (base.W0_max, _float('weight commands above this are rejected [N]; next reset',
                                       0.0, 1.0e8)),
        'max_catch_up': (0.1, _float('largest backlog caught up without sleeping [s wall]; '
                                     'live', 0.0, 60.0)),
        'start_paused': (False, ParameterDescriptor(
            description='start paused (resume with the pause service)', read_only=True)),
        'metrics_period': (1.0, _float('windowed stick-slip metrics (bit/severity ...), every '
                                       'this much simulated time [s]; live', 0.01, 3600.0)),
        'stats_period': (1.0, ParameterDescriptor(
            description='/diagnostics period [s wall]', read_only=True,
            floating_point_range=[FloatingPointRange(from_value=0.1, to_value=3600.0, step=0.0)])),
    }


class SimNode(Node):
    """Step the drill-string model in real time and publish its state; no physics here."""

    def __init__(self, **kwargs) -> None:
        super().__init__('sim', **kwargs)
        config = self.declare_parameter('config_file', '', ParameterDescriptor(
            description="parameter file; '' = config/paper.yaml", read_only=True)).value
        self._base = load_params(config or None)
        for name, (default, descriptor) in _descriptors(self._base).items():
            self.declare_parameter(name, default, descriptor)
        self._cfg = {name: self.get_parameter(name).value for name in _descriptors(self._base)}
        params = self._model_params(self._cfg)
        if self._cfg['start'] not in STARTS:
            raise ConfigError('start', self._cfg['start'], ' | '.join(STARTS))
        self._sim = Simulator(params, start=self._cfg['start'])
        self._sim_lock = threading.Lock()
        self._cmd_lock = threading.Lock()
        self._pending: dict[str, float] = {}
        self._last_command: Optional[float] = None   # monotonic time of the last command
        self._silence_warned = False
        self._rejected = 0
        self._warned: dict[str, tuple[float, int]] = {}   # kind -> (last warning, suppressed)
        self._state = 'running'       # running | finished | failed: <reason>
        self._io = io.StatePublisher(self)
        self._metrics = io.MetricsWindow(params.severity_window, self._cfg['metrics_period'])
        self._io.publish_params(self._sim.params)
        self.create_subscription(TwistStamped, io.SPEED_COMMAND, self._speed_callback,
                                 io.COMMAND_QOS)
        self.create_subscription(Float64, io.WEIGHT_COMMAND, self._weight_callback,
                                 io.COMMAND_QOS)
        self.create_service(Trigger, '~/reset', self._reset_callback)
        self.create_service(SetBool, '~/pause', self._pause_callback)
        self._diag_pub = self.create_publisher(DiagnosticArray, io.DIAGNOSTICS, 10)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._stats_mark = (time.monotonic(), time.process_time())
        self.create_timer(self._cfg['stats_period'], self._stats_callback, clock=steady)
        self.create_timer(0.1, self._watchdog_callback, clock=steady)
        self.add_pre_set_parameters_callback(self._pre_set_callback)
        self.add_on_set_parameters_callback(self._on_set_callback)
        self.add_post_set_parameters_callback(self._post_set_callback)
        if self.get_parameter('use_sim_time').value:
            self.get_logger().warning('use_sim_time is true: the simulator owns /clock and paces '
                                      'itself on the wall clock; its timers ignore it')
        self._loop = SteppingLoop(self._advance, self._emit, 1.0 / self._cfg['publish_rate'],
                                  self._cfg['real_time_factor'], self._cfg['max_catch_up'],
                                  on_error=self._loop_error)
        self._io.publish_clock(self._sim.t)
        self._loop.set_paused(bool(self._cfg['start_paused']))
        self._loop.start()
        self.get_logger().info(
            f'{self._describe(params)}; {self._cfg["publish_rate"]:g} Hz at real-time factor '
            f'{self._cfg["real_time_factor"]:g}' + (' (paused)' if self._loop.paused else ''))

    # -- helpers --------------------------------------------------------------------------------
    def _model_params(self, cfg: dict) -> Params:
        return self._base.replace(**{k: cfg[k] for k in _MODEL_KEYS})

    def _describe(self, p: Params) -> str:
        return (f'{p.model}, alpha={p.alpha:g}, N1={p.N1}, N2={p.N2}, start={self._sim.start}, '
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
                f'{s.achieved_rtf_total:.4f}, {self._rejected} commands rejected')
        if self.context.ok():
            self.get_logger().info(text)
        else:  # after a signal the context is gone, and with it /rosout: the console only
            print(f'[INFO] [{self.get_name()}]: {text}', file=sys.stderr, flush=True)

    # -- stepping thread ------------------------------------------------------------------------
    def _advance(self, period: float):
        with self._sim_lock:
            if self._state != 'running':
                return None
            with self._cmd_lock:
                pending, self._pending = self._pending, {}
            duration = self._cfg['duration']
            if duration > 0.0 and self._sim.t >= duration - 0.5 * period:
                self._state = 'finished'
                self.get_logger().info(f'duration {duration:g} s reached: stepping stops '
                                       '(reset to run again)')
                return None
            if pending:
                try:
                    self._sim.set_command(pending.get('speed'), pending.get('W0'))
                except ConfigError as exc:   # limits changed by a reset since it was checked
                    self.get_logger().warning(f'command rejected: {exc}')
            try:
                return self._sim.step(period)
            except (ModelError, ConfigError) as exc:
                self._state = f'failed: {exc}'
                self.get_logger().error(f'{exc}; stepping stops (reset to run again)')
                return None

    def _emit(self, state) -> None:
        # Publish under the simulator's lock: a reset between `_advance` and here made this state
        # stale (it is ahead of the simulator's time), and it must not follow the reset's /clock.
        with self._sim_lock:
            if state.t > self._sim.t:
                return
            try:
                self._io.publish(state)
            except ValueError as exc:   # a non-finite state is never published
                self._state = f'failed: {exc}'
                failed = exc
            else:
                failed = None
        if failed is not None:
            self.get_logger().error(str(failed))
            return
        metrics = self._metrics.push(state)   # empties itself when time goes back (a reset)
        if metrics is not None:
            self._io.publish_metrics(metrics)

    def _loop_error(self, exc: BaseException) -> None:
        if not self.context.ok():   # shutting down: publishing on a dead context fails
            return
        self.get_logger().error(f'stepping thread: {type(exc).__name__}: {exc}; paused')

    # -- commands -------------------------------------------------------------------------------
    def _speed_callback(self, msg: TwistStamped) -> None:
        speed = msg.twist.angular.z
        try:
            check_command(self._sim.params, speed, 0.0)
        except ConfigError as exc:
            return self._reject('top-drive speed', speed, exc.allowed)
        self._accept('speed', speed)

    def _weight_callback(self, msg: Float64) -> None:
        weight = msg.data
        try:
            check_command(self._sim.params, 0.0, weight)
        except ConfigError as exc:
            return self._reject('weight on bit', weight, exc.allowed)
        self._accept('W0', weight)

    def _reject(self, what: str, value: float, allowed: str) -> None:
        self._rejected += 1
        now = time.monotonic()
        last, quiet = self._warned.get(what, (-math.inf, 0))
        if now - last < _WARN_EVERY:   # at most one warning per second and kind
            self._warned[what] = (last, quiet + 1)
            return
        self._warned[what] = (now, 0)
        more = f' ({quiet} more since the last warning)' if quiet else ''
        self.get_logger().warning(f'{what} command {value!r} rejected: allowed {allowed}; '
                                  f'keeping the last command{more}')

    def _accept(self, key: str, value: float) -> None:
        with self._cmd_lock:
            self._pending[key] = value
        self._last_command = time.monotonic()
        if self._silence_warned:
            self._silence_warned = False
            self.get_logger().info('commands arrive again')

    def _watchdog_callback(self) -> None:
        last = self._last_command
        if last is None or self._silence_warned or self._loop.paused:
            return
        silence = time.monotonic() - last
        if silence > self._cfg['command_timeout'] and self._state == 'running':
            self._silence_warned = True
            c = self._sim.command
            self.get_logger().warning(
                f'no command for {silence:.2f} s: holding the last one (top-drive speed '
                f'{c.top_drive_speed:g} rad/s, W0 {c.W0:g} N)')

    # -- services -------------------------------------------------------------------------------
    def _reset_callback(self, request: Trigger.Request, response: Trigger.Response):
        try:
            params = self._model_params(self._cfg)
            with self._sim_lock:
                self._sim.reset(params, self._cfg['start'])
                self._state = 'running'
            with self._cmd_lock:
                self._pending = {}
        except (ConfigError, ModelError) as exc:
            response.success, response.message = False, str(exc)
            return response
        self._metrics.window = params.severity_window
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
        """Validate against the core's `Params` rules; the reason names key, value and range."""
        cfg = dict(self._cfg, **{p.name: p.value for p in parameters})
        reason = ''
        try:
            if any(p.name in _MODEL_KEYS for p in parameters):
                self._model_params(cfg)
            if cfg['start'] not in STARTS:
                raise ConfigError('start', cfg['start'], ' | '.join(STARTS))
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
            self._loop.set_timing(period=1.0 / self._cfg['publish_rate'],
                                  rtf=self._cfg['real_time_factor'],
                                  max_catch_up=self._cfg['max_catch_up'])
        with self._cmd_lock:
            if 'Omega0' in changed:
                self._pending['speed'] = changed['Omega0']
            if 'W0' in changed:
                self._pending['W0'] = changed['W0']
        if 'duration' in changed:
            with self._sim_lock:
                if self._state == 'finished':
                    self._state = 'running'
            self._loop.wake()
        later = [f'{k}={changed[k]!r}' for k in STRUCTURAL if k in changed]
        if later:
            self.get_logger().info(', '.join(later) + ' will apply at the next reset')

    # -- diagnostics ----------------------------------------------------------------------------
    def _stats_callback(self) -> None:
        s = self._loop.stats()
        wall, cpu = time.monotonic(), time.process_time()
        dwall, dcpu = wall - self._stats_mark[0], cpu - self._stats_mark[1]
        self._stats_mark = (wall, cpu)
        state = 'paused' if self._loop.paused and self._state == 'running' else self._state
        level = 2 if state.startswith('failed') else 1 if (s.overruns or s.slips) else 0
        values = {
            'sim_time': self._sim.t, 'real_time_factor': self._cfg['real_time_factor'],
            'achieved_rtf': s.achieved_rtf, 'achieved_rtf_total': s.achieved_rtf_total,
            'ticks': s.ticks, 'ticks_total': s.ticks_total, 'overruns': s.overruns,
            'overruns_total': s.overruns_total, 'slips_total': s.slips_total,
            'jitter_p50': s.jitter_p50, 'jitter_p99': s.jitter_p99, 'jitter_max': s.jitter_max,
            'jitter_p50_total': s.jitter_p50_total, 'jitter_p99_total': s.jitter_p99_total,
            'late_max': s.late_max, 'cpu_percent': 100.0 * dcpu / dwall if dwall > 0 else 0.0,
            'rss_mb': _rss_mb(), 'commands_rejected': self._rejected,
        }
        self._diag_pub.publish(io.diagnostics_msg(
            f'{self.get_fully_qualified_name()}: stepping', self._sim.params.model, level, state,
            values, io.stamp_of(self._sim.t)))
        if s.overruns or s.slips:
            self.get_logger().warning(
                f'{s.overruns} overruns, {s.slips} slips in the last {dwall:.1f} s (late by up '
                f'to {1e3 * s.late_max:.1f} ms); achieved real-time factor {s.achieved_rtf:.4f}')


def _rss_mb() -> float:
    """Resident set size of this process [MB] (Linux /proc; NaN elsewhere)."""
    try:
        with open('/proc/self/statm') as f:
            pages = int(f.read().split()[1])
        import resource
        return pages * resource.getpagesize() / 1e6
    except (OSError, ValueError, IndexError):
        return math.nan


def main(args: Optional[list[str]] = None) -> None:
    """Entry point ``sim``: run the simulator node until SIGINT or SIGTERM (exit code 0)."""
    # The stepping thread waits for the GIL when it wakes; by default the main thread keeps it
    # up to 5 ms. A shorter switch interval bounds that wait (the publish jitter) near 1 ms.
    sys.setswitchinterval(_SWITCH_INTERVAL)
    io.run_node('sim', SimNode, args)


if __name__ == '__main__':
    main()
