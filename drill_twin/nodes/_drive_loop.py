"""The simulator node's drive loop: the inertia drive stepped one control period per tick.

Out: ``top_drive/measurement`` stamped t_k; in: ``top_drive/torque_command`` stamped t_k (the
protocol, lockstep and free-running: `_drive_link`). Each period is stepped by the batch loop's
own code, `ControlledRun.command_step`, so an external controller in lockstep gives the batch run
of its law bit for bit. The node calls `step` from its stepping thread under its simulator lock,
`receive` from its spin thread; this class keeps the commands under a lock of its own.
"""
from __future__ import annotations

import math
import threading
import time
from typing import Any, Optional

from drill_twin.control.drive import DriveCommand
from drill_twin.errors import ConfigError
from drill_twin.interface import messages, topics
from drill_twin.model.params import check_command
from drill_twin.model.top_drive import ControlledRun, grid_period
from drill_twin.nodes._drive_link import DriveLink
from drill_twin.nodes._pacing import WAIT

__all__ = ['DriveLoop']

_REPUBLISH = 0.2   # [s] wall: lockstep re-publishes the measurement it waits on this often
_QUIET_START = 2.0  # [s] wall: lockstep waits this long for a first command before it warns


class DriveLoop:
    """The drive loop of one simulator node (module docstring).

    Parameters
    ----------
    node : rclpy.node.Node
        For the logger and the resolved topic names.
    io : StatePublisher
        Publishes the measurements.
    lockstep : bool
    timeout : float
        Lockstep: the longest wait for a period's command [s wall].
    """

    def __init__(self, node: Any, io: Any, lockstep: bool, timeout: float) -> None:
        self._node, self._io = node, io
        self._lock = threading.Lock()
        self.link = DriveLink(1.0, lockstep, timeout)
        self.run: Optional[ControlledRun] = None    # None: no drive loop (not the inertia drive)
        self._held = None               # the command held (`_drive_link.Received`)
        self._warned = 0.0              # monotonic time of the last warning
        self._published = 0.0           # monotonic time of the last measurement
        self._missed_mark = 0           # missed periods up to the last `missed_since`
        self.filed = False              # the last `receive` filed its command
        self._waiting_since: Optional[float] = None   # lockstep: waiting for a first command
        self._stuck_since: Optional[tuple[float, float]] = None   # (t_k, wall) of a wait

    @property
    def lockstep(self) -> bool:
        """True in lockstep mode."""
        return self.link.lockstep

    def configure(self, sim, control_period: float) -> None:
        """Set up the loop for `sim` (at start and at every reset).

        None without the inertia drive or when the model runs its own drive law
        (`Simulator.own_drive`: a well's ``drive:``).

        The period is `control_period` [s] moved to a whole number of wave steps (`grid_period`).
        """
        with self._lock:
            self.link.reset()
            self._held = None
            self._waiting_since = self._stuck_since = None
            if sim.params.top_drive != 'inertia' or sim.own_drive:   # own_drive: a well's PI
                self.run = None
                return
            period = grid_period(sim, control_period)
            if abs(period - control_period) > 1e-12:
                self._node.get_logger().info(
                    f'control period {control_period:g} s -> {period:.9g} s (a whole number of '
                    f'wave steps of {sim.max_step:.6g} s)')
            self.run = ControlledRun(sim, period=period)
            self.link.set_period(period)

    def describe(self, timeout: float) -> str:
        """One clause for the start-up line ('' without a loop)."""
        if self.run is None:
            return ''
        mode = f'lockstep (timeout {timeout:g} s)' if self.lockstep else 'free-running'
        name = self._node.resolve_topic_name
        return (f'; drive loop every {self.run.period * 1e3:.6g} ms, {mode}: measurements on '
                f'{name(topics.DRIVE_MEASUREMENT)}, torque commands on '
                f'{name(topics.TORQUE_COMMAND)}')

    # -- the stepping thread ----------------------------------------------------------------
    def step(self, sim):
        """Step one control period from t_k; the state reached, WAIT or None (lockstep).

        WAIT: the command of t_k is due (the deadlines stay); None: no command has come since the
        start or the reset (the loop idles and starts its deadlines afresh once one comes).
        Publishes the first measurement of a run (t = 0, after a reset) itself; the others go out
        with the ticks (`measured`, `publish_measurement`).
        """
        drive, t_k = self.run, sim.t
        with self._lock:
            first = self.link.published_at(t_k) is None
        if first:
            self.publish_measurement(sim.state())
        with self._lock:
            action, cmd = self.link.decide(t_k)
        if action in ('wait', 'no_controller'):
            now = time.monotonic()
            if self._stuck_since is None:
                self._stuck_since = (t_k, now)
            if now - self._published > _REPUBLISH:   # lost, or sent before anyone listened
                self.publish_measurement(sim.state())
            if action == 'wait':
                return WAIT
            if self._waiting_since is None:
                self._waiting_since = now
            elif now - self._waiting_since > _QUIET_START:
                self._warn(f'lockstep: waiting at t = {t_k:.6f} s for the first torque command on '
                           f'{self._node.resolve_topic_name(topics.TORQUE_COMMAND)} (is a drive '
                           'controller running?)', 5.0)
            return None
        self._waiting_since = self._stuck_since = None
        if action == 'timeout':
            self._warn(f'lockstep: no torque command for t = {t_k:.6f} s within '
                       f'{self.link.timeout:g} s: holding {drive.applied:.6g} N m and stepping on '
                       f'({self.link.missed_total} periods missed)', 1.0)
        if cmd is None:
            tau, W0 = drive.applied, None
        else:
            new = cmd is not self._held
            self._held = cmd
            tau, W0 = cmd.torque, (cmd.W0 if new else None)
        state, _, _ = drive.command_step(DriveCommand(None, W0, motor_torque=tau))
        return state

    def measured(self, state) -> None:
        """Note that the measurement of `state` goes out now (with the state topics)."""
        with self._lock:
            self.link.measured(state.t)
        self._published = time.monotonic()

    def publish_measurement(self, state) -> None:
        """Publish the measurement of `state` alone (a control period between states)."""
        self.measured(state)
        self._io.publish_measurement(state)

    def _warn(self, text: str, every: float) -> None:
        now = time.monotonic()
        if now - self._warned >= every:
            self._warned = now
            self._node.get_logger().warning(text)

    # -- the spin thread --------------------------------------------------------------------
    def stuck(self, after: float) -> Optional[tuple[float, float]]:
        """(t_k [s], wall seconds) of a step waiting for its command longer than `after` [s]."""
        since = self._stuck_since
        if since is None or self.run is None:
            return None
        waited = time.monotonic() - since[1]
        return (since[0], waited) if waited > after else None

    def receive(self, msg, params, admit=None) -> Optional[tuple[str, float, str]]:
        """File a torque command; None, or (what, value, allowed) of a refusal.

        `admit(t, period)`, when given, may refuse it quietly (False: not filed, no refusal);
        `filed` then tells whether the last call filed its command.
        """
        self.filed = False
        t, tau, W0 = messages.torque_command_values(msg)
        if self.run is None:
            return ('motor torque', tau, 'only with the inertia drive (top_drive: inertia; now '
                    f'{params.top_drive})')
        if not math.isfinite(tau):
            return 'motor torque', tau, 'a finite torque [N m]'
        if W0 is not None:
            try:
                check_command(params, 0.0, W0)
            except ConfigError as exc:
                return 'weight on bit', W0, exc.allowed
        if admit is not None and not admit(t, self.run.period):
            return None
        with self._lock:
            self.filed = self.link.received(t, tau, W0)
        return None

    # -- figures ----------------------------------------------------------------------------
    def missed_since(self) -> int:
        """Periods missed since the previous call (the diagnostics' window)."""
        missed = self.link.missed_total - self._missed_mark
        self._missed_mark = self.link.missed_total
        return missed

    def values(self) -> dict[str, object]:
        """Return the loop's figures for /diagnostics ({'drive_loop': 'off'} without a loop)."""
        if self.run is None:
            return {'drive_loop': 'off'}
        p50, p99, n = self.link.latency()
        return {'drive_loop': 'lockstep' if self.lockstep else 'free-running',
                'control_period': self.run.period, 'control_periods': self.run.k,
                'missed_periods_total': self.link.missed_total,
                'torque_commands': self.link.received_total, 'latency_samples': n,
                'control_latency_p50': p50, 'control_latency_p99': p99}

    def summary(self) -> str:
        """One clause for the node's last line ('' without a loop)."""
        if self.run is None:
            return ''
        p50, p99, _ = self.link.latency()
        return (f'; drive loop: {self.run.k} control periods, {self.link.received_total} torque '
                f'commands, {self.link.missed_total} missed, latency p50 {1e3 * p50:.3f} ms, '
                f'p99 {1e3 * p99:.3f} ms')
