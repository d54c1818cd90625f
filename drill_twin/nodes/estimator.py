"""The estimator node (``ros2 run drill_twin estimator``): the bit from the surface measurement.

An adapter, no estimation here: it subscribes to ``top_drive/measurement`` only, feeds each
sample to the pure core (`drill_twin.estimation.online.OnlineEstimator` over `StreamEstimator`)
and publishes what it returns (`topics.ESTIMATE_TOPICS`: ``estimate/bit`` with joints
bit_nowcast and bit_hindcast, ``estimate/std``, ``estimate/regime``, ``estimate/severity``,
``estimate/profile``) and /diagnostics (lag, cost per sample, health).

Parameters: the string is the simulator's (``config_file`` and every `Params` key, as the sim
node declares them); the latency and the noise figures follow from the same ``measurement_*``
keys the sim reads its sensors with; its own keys are `ESTIMATOR_SPECS`. A bad stream (a NaN, a
stamp repeated with other values or going back, a gap, a change of rate) restarts the estimate:
one warning line (at most one every few seconds, with the count of the others), the estimate NaN
and regime -1 for the two-way travel time after it; nothing stops.
"""

from __future__ import annotations

if __name__ == '__main__':   # a signal during the imports below ends the process quietly
    from drill_twin.nodes import entry
    entry.quiet_start()

import math
import os
import sys
import time
from typing import Optional

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState

from drill_twin.estimation.estimator import EstimatorConfig
from drill_twin.estimation.online import OnlineEstimator
from drill_twin.interface import messages, qos, topics
from drill_twin.interface.sim_params import ESTIMATOR_SPECS, MEASUREMENT_SPECS, measurement_noise
from drill_twin.model.params import SPECS, load_params
from drill_twin.nodes import runtime
from drill_twin.nodes._descriptor import descriptor

__all__ = ['EstimatorNode', 'main']

_WARN_EVERY = 5.0    # [s] wall: at most one bad-stream warning this often
_COSTS = 4096        # per-sample costs kept for the percentiles
_OK, _WARN = 0, 1    # DiagnosticStatus levels (diagnostics_msg takes ints)


class EstimatorNode(Node):
    """Estimate the bit from ``top_drive/measurement`` and publish it (module docstring)."""

    def __init__(self, **kwargs) -> None:
        super().__init__('estimator', **kwargs)
        config = self.declare_parameter('config_file', '', ParameterDescriptor(
            description="parameter file (the simulator's); '' = config/paper.yaml",
            read_only=True)).value
        base = load_params(config or None)
        for name, spec in SPECS.items():
            self.declare_parameter(name, getattr(base, name), descriptor(spec, read_only=True))
        cfg = {}
        for name, (default, spec) in {**MEASUREMENT_SPECS, **ESTIMATOR_SPECS}.items():
            value = self.declare_parameter(name, default, descriptor(spec, read_only=True)).value
            cfg[name] = spec.check(name, value)
        params = base.replace(**{k: self.get_parameter(k).value for k in SPECS})
        torque_noise, speed_noise = measurement_noise(cfg)
        est_cfg = EstimatorConfig(delay=cfg['measurement_delay'], members=int(cfg['members']),
                                  ensemble_every=int(cfg['ensemble_every']),
                                  torque_noise=torque_noise, speed_noise=speed_noise)
        self._est = OnlineEstimator(params, est_cfg, cfg['max_rate'])
        self._params, self._cfg = params, cfg
        _warm_up(params, est_cfg)   # compile (or load) the kernels before the first sample
        self._pubs = {name: self.create_publisher(messages.MESSAGE_CLASSES[t.type_name], name,
                                                  t.qos)
                      for name, t in topics.ESTIMATE_TOPICS.items()}
        self._diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                               qos.DIAGNOSTICS_QOS)
        self.create_subscription(JointState, topics.DRIVE_MEASUREMENT, self._callback,
                                 qos.ESTIMATOR_INPUT_QOS)
        self._costs = np.zeros(_COSTS)
        self._n_cost = 0
        self.received = 0          # measurements received
        self.published = 0         # estimates published (one per sample kept)
        self.restarts = 0
        self._valid = 0
        self._last: Optional[dict] = None
        self._steps: list[float] = []   # the first stamp steps kept (the feed's period)
        self._warned, self._unwarned = -math.inf, 0
        self._next_profile: Optional[float] = None
        self.create_timer(cfg['estimate_stats_period'], self._stats_callback,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f'{params.model}, alpha={params.alpha:g}: estimating the bit from '
            f'{self.resolve_topic_name(topics.DRIVE_MEASUREMENT)} (at most '
            f'{cfg["max_rate"]:g} Hz), hindcast lag {self._est.lag:.4f} s, {est_cfg.members} '
            f'ensemble members, torque noise {torque_noise:g} N m, speed noise '
            f'{speed_noise:g} rad/s')

    # -- samples --------------------------------------------------------------------------------
    def _callback(self, msg: JointState) -> None:
        self.received += 1
        index = {name: i for i, name in enumerate(msg.name)}
        motor, sub = (index.get(j) for j in topics.DRIVE_JOINTS)
        t = messages.seconds_of(msg.header.stamp)
        nan = math.nan

        def field(seq, i):
            return float(seq[i]) if i is not None and i < len(seq) else nan
        theta, speed = field(msg.position, motor), field(msg.velocity, motor)
        torque = field(msg.effort, sub)
        start = time.perf_counter()
        out = self._est.update(t, theta, speed, torque)
        if out is None:
            return
        for name, m in messages.estimate_messages(out):
            self._pubs[name].publish(m)
        self._profile(t)
        self._costs[self._n_cost % _COSTS] = time.perf_counter() - start
        self._n_cost += 1
        self.published += 1
        self._valid += bool(out['valid'])
        if self._last is not None and len(self._steps) < 20 and t > self._last['t']:
            self._steps.append(t - self._last['t'])
        self._last = out
        if out['note']:
            self.restarts += 1
            self._warn(out['note'])

    def _profile(self, t: float) -> None:
        rate, due = self._cfg['estimate_profile_rate'], self._next_profile
        if rate <= 0.0 or (due is not None and due - 2.0 / rate <= t < due - 1e-9):
            return   # not due (a stamp going back, a reset, is due at once)
        got = self._est.profile()
        if got is None:
            return
        self._next_profile = (math.floor(t * rate + 1e-6) + 1.0) / rate
        t_hind, x, omega, tau = got
        self._pubs[topics.ESTIMATE_PROFILE].publish(messages.profile_message(t_hind, x, omega,
                                                                             tau))

    def _warn(self, note: str) -> None:
        now = time.monotonic()
        if now - self._warned < _WARN_EVERY:
            self._unwarned += 1
            return
        more = f' ({self._unwarned} more since the last warning)' if self._unwarned else ''
        self._warned, self._unwarned = now, 0
        self.get_logger().warning(f'bad measurement stream: {note}{more}; the estimate is '
                                  'invalid until the string\'s history is measured again')

    # -- diagnostics ----------------------------------------------------------------------------
    def values(self) -> dict:
        """Return the node's figures now (the /diagnostics values)."""
        n = min(self._n_cost, _COSTS)
        costs = self._costs[:n]
        period = float(np.median(self._steps)) if self._steps else math.nan
        mean = float(costs.mean()) if n else math.nan
        last = self._last or {}
        return {'lag': self._est.lag, 'received': self.received, 'published': self.published,
                'skipped': self._est.skipped, 'repeats': self._est.repeats,
                'valid': self._valid, 'restarts': self.restarts,
                'sample_period': period,
                'cost_p50': float(np.percentile(costs, 50)) if n else math.nan,
                'cost_p99': float(np.percentile(costs, 99)) if n else math.nan,
                'realtime_margin': period / mean if n and mean > 0.0 else math.nan,
                'estimate_valid': bool(last.get('valid', False)),
                't': last.get('t', math.nan), 'node': self.get_fully_qualified_name(),
                'pid': os.getpid()}

    def _stats_callback(self) -> None:
        v = {**self.values(), **messages.writer_readers(self._pubs)}
        if not self.received:
            level, text = _WARN, 'no measurement yet'
        elif not v['estimate_valid']:
            level, text = _WARN, ('estimate invalid (the string\'s history not '
                                  'measured yet, or a bad sample)')
        elif v['realtime_margin'] < 1.0:
            level, text = _WARN, f'slower than real time: {v["realtime_margin"]:.2f} x'
        else:
            level, text = _OK, f'estimating, {v["realtime_margin"]:.0f} x real time'
        self._diag_pub.publish(messages.diagnostics_msg(
            f'{self.get_name()}: estimating', 'none', level, text, v,
            stamp=self.get_clock().now().to_msg()))

    def close(self) -> None:
        """Log the totals (`destroy_node` calls it)."""
        v = self.values()
        text = (f'stopped: {v["received"]} measurements, {v["published"]} estimates '
                f'({v["valid"]} valid, {v["restarts"]} restarts, {v["skipped"]} thinned, '
                f'{v["repeats"]} repeats), cost per sample p50 {1e3 * v["cost_p50"]:.3f} ms, '
                f'p99 {1e3 * v["cost_p99"]:.3f} ms')
        if self.context.ok():
            self.get_logger().info(text)
        else:
            print(f'[INFO] [{self.get_name()}]: {text}', file=sys.stderr, flush=True)

    def destroy_node(self) -> None:
        """Log the totals, then destroy the node."""
        self.close()
        super().destroy_node()


def _warm_up(params, config: EstimatorConfig) -> None:
    """Run a throw-away estimator over 2 T + 0.1 s of a still string (compiles the kernels)."""
    est = OnlineEstimator(params, config)
    n = int(math.ceil((2.0 * est.lag + 0.1) * 100.0))
    for k in range(n):
        est.update(0.01 * (k + 1), 0.0, 0.0, 0.0)


def main(args: Optional[list[str]] = None) -> int:
    """Entry point ``estimator`` (exit codes: `drill_twin.nodes.runtime`)."""
    return runtime.run('estimator', EstimatorNode, args)


if __name__ == '__main__':
    sys.exit(main())
