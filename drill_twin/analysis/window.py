"""Stick-slip metrics over a sliding window of states, pushed one at a time (the live twin's view).

`MetricsWindow` keeps the states of the last `window` seconds and, every `period` seconds of
simulated time, returns their `WindowMetrics`: the same definitions as the batch metrics
(`metrics.severity`, `regimes.regime_flags`), over the window [t - window, t].
"""
from __future__ import annotations

import collections
import math
from dataclasses import dataclass, fields
from typing import Optional

import numpy as np

from drill_twin.analysis.metrics import severity
from drill_twin.analysis.regimes import regime_flags

__all__ = ['WindowMetrics', 'MetricsWindow']

_TIME_TOL = 1e-6   # [s] simulated-time tolerance of window edges and the metrics grid


@dataclass(frozen=True)
class WindowMetrics:
    """Stick-slip metrics over the window [t - window, t] of simulated time (SI, all finite).

    Attributes
    ----------
    t : float
        End of the window: the time of the newest state [s].
    window : float
        Time covered, newest minus oldest state [s].
    samples : int
        States in the window [-].
    severity : float
        SSI = (max - min) / (2 mean) of omega [-].
    stick_fraction, backward_fraction, bounce_fraction : float
        Fractions of the states with each regime flag [-].
    omega_mean : float
        Mean bit speed [rad/s].
    rop_mean : float
        Mean rate of penetration [m/s].
    """

    t: float
    window: float
    samples: int
    severity: float
    stick_fraction: float
    backward_fraction: float
    bounce_fraction: float
    omega_mean: float
    rop_mean: float


class MetricsWindow:
    """The states of the last `window` seconds, and their stick-slip metrics every `period`.

    `push` costs O(1) per state (a deque append, plus dropping what left the window); the metrics
    cost O(samples in the window) once per period. Time going backwards (a reset) empties the
    window. Not thread-safe: one thread pushes.

    Parameters
    ----------
    window : float
        Window length [s] of simulated time (`Params.severity_window`); > 0.
    period : float
        Metrics period [s] of simulated time; due at the multiples of `period`; > 0.
    omega_stick, bounce_W : float
        Regime thresholds (`Params`) [rad/s], [-].
    """

    def __init__(self, window: float, period: float = 1.0, *, omega_stick: float,
                 bounce_W: float) -> None:
        self.window, self.period = float(window), float(period)
        self.omega_stick, self.bounce_W = float(omega_stick), float(bounce_W)
        self._rows: collections.deque = collections.deque()
        self._next = -math.inf

    @classmethod
    def of(cls, params, period: float = 1.0) -> MetricsWindow:
        """Build the window of a `Params` (severity_window, omega_stick, bounce_W)."""
        return cls(params.severity_window, period, omega_stick=params.omega_stick,
                   bounce_W=params.bounce_W)

    def configure(self, params) -> None:
        """Take the window and thresholds of new `Params` (after a reset); forget the states."""
        self.window = float(params.severity_window)
        self.omega_stick, self.bounce_W = float(params.omega_stick), float(params.bounce_W)
        self.clear()

    def clear(self) -> None:
        """Forget every state (the next one starts a new window)."""
        self._rows.clear()
        self._next = -math.inf

    def push(self, state) -> Optional[WindowMetrics]:
        """Add one `BitState`; return the window's metrics when they are due and defined.

        Returns None until the window is full (newest minus oldest state >= `window`), between
        the multiples of `period`, and when a state is not finite. The severity is NaN (undefined)
        while the window's mean speed is <= 0 (the bit held still all the window long); the
        other metrics say so (stick fraction 1).
        """
        rows, t = self._rows, state.t
        if rows and t <= rows[-1][0]:
            self.clear()
        rows.append((t, state.omega, state.v, state.W, state.W0))
        while t - rows[0][0] > self.window + _TIME_TOL:
            rows.popleft()
        if t < self._next - _TIME_TOL:
            return None
        self._next = (math.floor((t + _TIME_TOL) / self.period) + 1) * self.period
        span = t - rows[0][0]
        if span < self.window - _TIME_TOL:
            return None
        table = np.array(rows, dtype=np.float64)
        omega = table[:, 1]
        flags = regime_flags(omega, table[:, 3], table[:, 4], omega_stick=self.omega_stick,
                             bounce_W=self.bounce_W)
        stick, backward, bounce = (float(np.mean(f)) for f in flags)
        out = WindowMetrics(t=t, window=span, samples=len(rows), severity=severity(omega),
                            stick_fraction=stick, backward_fraction=backward,
                            bounce_fraction=bounce, omega_mean=float(omega.mean()),
                            rop_mean=float(table[:, 2].mean()))
        if not all(math.isfinite(getattr(out, f.name)) for f in fields(out)
                   if f.name != 'severity'):
            return None
        return out
