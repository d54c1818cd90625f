"""The simulator's side of an external drive controller: commands by stamp, lockstep, latency.

No ROS here (testable alone). The simulator publishes a measurement stamped t_k at each control
period and tells `measured(t_k)`; a controller answers with a torque command stamped t_k, which
`received` files. Before stepping from t_k, `decide(t_k)` says what to do:

* lockstep: step with the command stamped t_k once it is here (``'step'``); wait (``'wait'``)
  until it arrives, at most `timeout` [s wall] from the measurement's first publication, then
  hold the last command and step (``'timeout'``, a missed period). Until the first command after
  a reset there is no timeout (``'no_controller'``: the controller may still be starting).
* free-running: step at once with the newest command (``'step'``); a period whose newest command
  is older than t_(k-1) (one period of transport delay is the loop's normal state) is missed.

Latency is the wall time from a measurement's first publication to the command stamped for it.
"""
from __future__ import annotations

import math
import time
from collections import OrderedDict
from dataclasses import dataclass
from typing import Optional

import numpy as np

__all__ = ['DriveLink', 'Received']

_KEEP = 64          # publication times kept (stamps a late command may still answer)
_RING = 1 << 14     # latencies kept for the percentiles


@dataclass(frozen=True)
class Received:
    """One torque command: its stamp t [s], torque [N m], W0 [N] or None, arrival [s wall]."""

    t: float
    torque: float
    W0: Optional[float]
    wall: float


class DriveLink:
    """Bookkeeping of the control loop over ROS (module docstring).

    Parameters
    ----------
    period : float
        Control period [s of simulated time].
    lockstep : bool
    timeout : float
        Lockstep: the longest wait for a period's command [s wall].
    """

    def __init__(self, period: float, lockstep: bool, timeout: float) -> None:
        self.lockstep, self.timeout = bool(lockstep), float(timeout)
        self.set_period(period)
        self._latency = np.zeros(_RING)
        self._n_latency = 0
        self.missed_total = 0
        self.received_total = 0   # commands filed since the start
        self.reset()

    def set_period(self, period: float) -> None:
        """Set the control period [s] (stamps within a quarter of it match)."""
        self.period = float(period)
        self._tol = 0.25 * self.period

    def reset(self) -> None:
        """Forget the commands and publications (a simulator reset: time starts again)."""
        self.newest: Optional[Received] = None
        self.heard = False                 # a command arrived since the reset
        self._published: OrderedDict[float, float] = OrderedDict()   # stamp -> first wall time

    def measured(self, t: float, wall: Optional[float] = None) -> None:
        """Note that the measurement stamped `t` [s] is published (the first time counts)."""
        if t not in self._published:
            self._published[t] = time.monotonic() if wall is None else wall
            while len(self._published) > _KEEP:
                self._published.popitem(last=False)

    def published_at(self, t: float) -> Optional[float]:
        """Wall time [s] the measurement stamped `t` was first published, or None."""
        return self._published.get(t)

    def received(self, t: float, torque: float, W0: Optional[float],
                 wall: Optional[float] = None) -> bool:
        """File a torque command stamped `t` [s]; True if filed.

        Ignored: a command older than the newest, and one that answers no measurement published
        since the last `reset` (one in flight across a reset is stamped with the old time line:
        filed, it would shadow every fresh command until time caught up with it). A command seen
        again for the same stamp replaces the first but adds no latency sample.
        """
        wall = time.monotonic() if wall is None else wall
        sent = self._match(t)
        if sent is None or (self.newest is not None and t < self.newest.t - self._tol):
            return False
        again = self.newest is not None and abs(self.newest.t - t) <= self._tol
        self.newest = Received(float(t), float(torque), W0, wall)
        self.heard = True
        self.received_total += 1
        if not again:
            self._latency[self._n_latency % _RING] = wall - sent
            self._n_latency += 1
        return True

    def _match(self, t: float) -> Optional[float]:
        for stamp in reversed(self._published):
            if abs(stamp - t) <= self._tol:
                return self._published[stamp]
        return None

    def for_period(self, t_k: float) -> Optional[Received]:
        """Return the command stamped t_k (within a quarter period), or None."""
        c = self.newest
        return c if c is not None and abs(c.t - t_k) <= self._tol else None

    def decide(self, t_k: float, now: Optional[float] = None) -> tuple[str, Optional[Received]]:
        """Decide what to do before stepping from t_k: (action, command to hold or None = keep).

        Actions: 'step', 'wait', 'no_controller' (lockstep, nothing heard yet: wait) and
        'timeout' (lockstep: step holding the last command; counted as missed).
        """
        if not self.lockstep:
            c = self.newest
            if self.heard and (c is None or c.t < t_k - self.period - self._tol):
                self.missed_total += 1
            return 'step', c
        c = self.for_period(t_k)
        if c is not None:
            return 'step', c
        if not self.heard:
            return 'no_controller', None
        sent = self.published_at(t_k)
        now = time.monotonic() if now is None else now
        if sent is not None and now - sent > self.timeout:
            self.missed_total += 1
            return 'timeout', None
        return 'wait', None

    def latency(self) -> tuple[float, float, int]:
        """(p50, p99 [s wall], count) of the latencies since the start (NaN without any)."""
        k = min(self._n_latency, _RING)
        if k == 0:
            return math.nan, math.nan, 0
        p50, p99 = np.percentile(self._latency[:k], [50, 99])
        return float(p50), float(p99), self._n_latency
