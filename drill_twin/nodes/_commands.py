"""The simulator node's commands in: checked, queued for the next step, watched, bounded.

`CommandInbox` takes the surface commands (speed and weight set-points; torque commands go on to
the drive loop), refuses out-of-range ones with one warning per second and kind, queues the good
ones for the step they belong to, says when commands stop and start again (the watchdog), bounds
what a flood of commands can cost (at most `PER_PERIOD` torque commands per control period are
filed, the rest dropped and counted) and watches the graph for a second publisher of a command
topic or a second simulator in the namespace (warned once each, and on /diagnostics).
"""
from __future__ import annotations

import math
import threading
import time
from typing import Any, Callable, Optional

from drill_twin.errors import ConfigError
from drill_twin.interface import topics
from drill_twin.model.params import check_command

__all__ = ['CommandInbox', 'PER_PERIOD']

PER_PERIOD = 4        # torque commands filed per control period at most (the rest are dropped)
_WARN_EVERY = 1.0     # [s] wall: rejected commands are logged at most this often
_GRAPH_EVERY = 1.0    # [s] wall: how often the graph is checked for a second publisher
_COMMAND_TOPICS = (topics.SPEED_COMMAND, topics.WEIGHT_COMMAND, topics.TORQUE_COMMAND)


class CommandInbox:
    """Commands into one simulator node (module docstring).

    Parameters
    ----------
    node : rclpy.node.Node
        For the logger and the graph.
    params : callable
        ``params()`` -> the simulator's `Params` now (the command limits).
    """

    def __init__(self, node: Any, params: Callable[[], Any]) -> None:
        self._node, self._params = node, params
        self._lock = threading.Lock()
        self._pending: dict[str, float] = {}
        self.last_command: Optional[float] = None   # monotonic time of the last command
        self._silence_warned = False
        self.rejected = 0
        self.accepted = 0                # speed and weight commands filed (the callbacks')
        #: the last speed command filed [rad/s] (None: none yet); on /diagnostics, so a client
        #: sees what the simulator holds for its next step, also while it is paused
        self.last_speed: Optional[float] = None
        self.dropped = 0                 # torque commands beyond PER_PERIOD in one period
        self._period_key: Optional[int] = None
        self._in_period = 0
        self._warned: dict[str, tuple[float, int]] = {}   # kind -> (last warning, suppressed)
        self._graph_checked = 0.0
        self.publishers: dict[str, int] = {}   # command topic / joint_states -> publishers
        self._graph_warned: set[str] = set()

    # -- the queue ---------------------------------------------------------------------------
    def take(self) -> dict[str, float]:
        """Return the commands queued since the last call and empty the queue."""
        with self._lock:
            pending, self._pending = self._pending, {}
        return pending

    def put_back(self, pending: dict[str, float]) -> None:
        """Queue `pending` again, under any newer command (a step held back)."""
        with self._lock:
            self._pending = {**pending, **self._pending}

    def clear(self) -> None:
        """Forget the queued commands (a reset)."""
        with self._lock:
            self._pending = {}
            self._period_key, self._in_period = None, 0

    def set(self, key: str, value: float) -> None:
        """Queue `key` ('speed' [rad/s] or 'W0' [N]) without the checks (a parameter change)."""
        with self._lock:
            self._pending[key] = value

    # -- the callbacks -----------------------------------------------------------------------
    def speed(self, speed: float) -> None:
        """File a top-drive speed command [rad/s] (refused out of range)."""
        try:
            check_command(self._params(), speed, 0.0)
        except ConfigError as exc:
            return self.reject('top-drive speed', speed, exc.allowed)
        self.last_speed = speed
        self._accept('speed', speed)

    def weight(self, weight: float) -> None:
        """File a weight-on-bit command [N] (refused out of range)."""
        try:
            check_command(self._params(), 0.0, weight)
        except ConfigError as exc:
            return self.reject('weight on bit', weight, exc.allowed)
        self._accept('W0', weight)

    def admit_torque(self, t: float, period: float) -> bool:
        """Tell whether a torque command stamped `t` [s] may be filed (PER_PERIOD per period).

        Counts it as heard; a refused one is counted in `dropped`.
        """
        self.heard()
        key = int(round(t / period)) if period > 0 and math.isfinite(t) else None
        if key != self._period_key:
            self._period_key, self._in_period = key, 0
        self._in_period += 1
        if self._in_period > PER_PERIOD:
            self.dropped += 1
            return False
        return True

    def reject(self, what: str, value: float, allowed: str) -> None:
        """Count a refused command; warn at most once per second and kind."""
        self.rejected += 1
        now = time.monotonic()
        last, quiet = self._warned.get(what, (-math.inf, 0))
        if now - last < _WARN_EVERY:
            self._warned[what] = (last, quiet + 1)
            return
        self._warned[what] = (now, 0)
        more = f' ({quiet} more since the last warning)' if quiet else ''
        self._node.get_logger().warning(f'{what} command {value!r} rejected: allowed {allowed}; '
                                        f'keeping the last command{more}')

    def _accept(self, key: str, value: float) -> None:
        self.set(key, value)
        self.accepted += 1
        self.heard()

    def heard(self) -> None:
        """Note that a command came now (the watchdog's clock; it says when they come again)."""
        self.last_command = time.monotonic()
        if self._silence_warned:
            self._silence_warned = False
            self._node.get_logger().info('commands arrive again')

    # -- the watchdog ------------------------------------------------------------------------
    def watch(self, timeout: float, running: bool, held: Callable[[], str]) -> None:
        """Warn once when no command came for `timeout` [s] while `running`; `held()` names it."""
        last = self.last_command
        if last is None or self._silence_warned or not running:
            return
        silence = time.monotonic() - last
        if silence > timeout:
            self._silence_warned = True
            self._node.get_logger().warning(f'no command for {silence:.2f} s: holding the last '
                                            f'one ({held()})')

    def check_graph(self, force: bool = False) -> None:
        """Count the publishers of the command topics and of the state (at most once a second).

        A second publisher of a command topic (two controllers answer the same periods) or of
        ``joint_states`` (a second simulator in this namespace) is warned once.
        """
        now = time.monotonic()
        if not force and now - self._graph_checked < _GRAPH_EVERY:
            return
        self._graph_checked = now
        node = self._node
        for topic in (*_COMMAND_TOPICS, topics.JOINT_STATES):
            name = node.resolve_topic_name(topic)
            n = node.count_publishers(name)
            self.publishers[topic] = n
            if n > 1 and topic not in self._graph_warned:
                self._graph_warned.add(topic)
                what = ('a second simulator publishes' if topic == topics.JOINT_STATES
                        else 'more than one node publishes')
                node.get_logger().warning(
                    f'{what} on {name} ({n} publishers): its samples mix with ours; stop the '
                    'other one or use another namespace or ROS_DOMAIN_ID')
            elif n <= 1:
                self._graph_warned.discard(topic)

    def conflicts(self) -> list[str]:
        """Topics with more publishers than one (a second controller or simulator)."""
        return [t for t, n in self.publishers.items() if n > 1]

    def values(self) -> dict[str, object]:
        """Figures for /diagnostics."""
        out: dict[str, object] = {
            'commands_accepted': self.accepted, 'commands_rejected': self.rejected,
            'commands_dropped': self.dropped,
            'speed_command_last': 'none' if self.last_speed is None else self.last_speed}
        for topic, n in self.publishers.items():
            out[f'publishers {topic}'] = n
        return out
