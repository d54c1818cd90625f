"""The estimator on a live stream (for the node): `StreamEstimator` and what a live feed needs.

`OnlineEstimator.update(t, theta, theta_dot, surface_torque)` takes each measurement as it
arrives and returns the estimate of the samples it keeps (None for the others):

* **rate**: samples closer than 1 / `max_rate` to the last one kept are skipped, so a 500 Hz drive
  loop feeds the estimator every fifth sample, evenly (`StreamEstimator`'s cost is per sample);
* **republication**: a sample with the stamp and values of the one before (a lockstep drive loop
  sends the measurement it waits on again) is skipped quietly; anything else that does not move
  the stamps on (a repeat with other values, a stamp going back: a simulator reset), a NaN, a gap
  or a change of rate restarts the estimate (`StreamEstimator`: invalid for 2 T after), and
  `note` is its one line;
* **bit angle**: the estimated speed integrated (trapezoid), started at the quasi-static angle
  of the bit, the top-drive angle less the string's twist under the surface torque,
  theta - tau_s (L1 / G J1 + L2 / G J2), at the time the estimate describes;
* **severity**: (max - min) / (2 mean) of the nowcast bit speed over the last `severity_window`
  of valid estimates (`analysis.metrics.sliding_severity`'s definition), NaN until it is full;
* `profile`: the string at the hindcast's time (`StreamEstimator.profile`).

SI units; times [s].
"""
from __future__ import annotations

import math
from collections import deque
from typing import Optional

import numpy as np

from drill_twin.estimation.estimator import EstimatorConfig
from drill_twin.estimation.streaming import StreamEstimator
from drill_twin.model.params import Params

__all__ = ['OnlineEstimator']


class _Angle:
    """A bit angle [rad] integrated from speeds, started from an anchor."""

    def __init__(self) -> None:
        self.last: Optional[tuple[float, float, float]] = None   # (t, omega, phi)

    def update(self, t: float, omega: float, anchor) -> float:
        if not (math.isfinite(t) and math.isfinite(omega)):
            self.last = None
            return math.nan
        if self.last is None or t <= self.last[0]:
            phi = anchor()
        else:
            t0, w0, phi0 = self.last
            phi = phi0 + 0.5 * (w0 + omega) * (t - t0)
        self.last = (t, omega, phi)
        return phi


class OnlineEstimator:
    """The bit, sample by sample, from a live surface feed (module docstring).

    Parameters
    ----------
    p : Params
        The string and bit (the simulator's parameters).
    config : EstimatorConfig
    max_rate : float
        The most samples per second the estimator takes [Hz].
    """

    def __init__(self, p: Params, config: EstimatorConfig = EstimatorConfig(),
                 max_rate: float = 100.0) -> None:
        self.stream = StreamEstimator(p, config)
        self.params, self.config = p, config
        #: the string's compliance [rad / N m]: sum dx / G J over the sections
        self.compliance = self.stream.compliance
        self.lag = self.stream.lag                  # [s] the hindcast's lag behind the stamp
        self.min_step = 1.0 / max_rate
        self.kept = self.skipped = self.repeats = 0
        self._raw: Optional[tuple[float, float, float, float]] = None   # the last sample seen
        self._kept_t: Optional[float] = None
        self._notes = 0
        self._surface: deque = deque()          # (t - delay, theta, tau_s) over the lag
        self._now, self._hind = _Angle(), _Angle()
        self._window: deque = deque()           # (t, nowcast omega) of valid estimates
        self._sums = 0.0

    def update(self, t: float, theta: float, theta_dot: float, surface_torque: float
               ) -> Optional[dict]:
        """Take one measurement (stamp [s], angle [rad], speed [rad/s], string torque [N m]).

        Returns the estimate (`StreamEstimator.update`'s keys, plus ``now_phi``, ``hind_phi``
        [rad], ``severity`` [-] and ``note``: the line of a restart, or '') of a kept sample,
        None for a skipped one.
        """
        sample = (t, theta, theta_dot, surface_torque)
        raw, self._raw = self._raw, sample
        if raw is not None and raw[0] == t:
            if raw[1:] == sample[1:] or all(map(math.isnan, (*raw[1:], *sample[1:]))):
                self.repeats += 1     # a republication: the same reading again
                return None
        elif (self._kept_t is not None and t > self._kept_t
              and t - self._kept_t < self.min_step - 0.5 * (t - raw[0])):
            self.skipped += 1
            return None
        self._kept_t = t
        self.kept += 1
        out = self.stream.update(t, theta_dot, surface_torque)
        notes = self.stream.notes
        out['note'] = notes[-1] if len(notes) > self._notes else ''
        self._notes = len(notes)
        if out['note']:
            self._surface.clear()
        self._surface.append((t - self.config.delay, theta, surface_torque))
        while len(self._surface) > 2 and self._surface[1][0] < t - 2.0 * self.lag:
            self._surface.popleft()
        if out['valid']:
            out['now_phi'] = self._now.update(t, out['now_omega'], lambda: self._anchor(
                t - self.config.delay) + out['now_omega'] * self.config.delay)
            out['hind_phi'] = self._hind.update(out['t_hind'], out['hind_omega'],
                                                lambda: self._anchor(out['t_hind']))
        else:
            out['now_phi'] = self._now.update(math.nan, math.nan, None)
            out['hind_phi'] = self._hind.update(math.nan, math.nan, None)
        out['severity'] = self._severity(t, out['now_omega'] if out['valid'] else math.nan)
        return out

    def _anchor(self, t: float) -> float:
        """Return the quasi-static bit angle [rad] at `t` [s]: theta - compliance tau_s."""
        rows = np.array(self._surface)
        i = rows[:, 0].argsort()
        theta = np.interp(t, rows[i, 0], rows[i, 1])
        tau = np.interp(t, rows[i, 0], rows[i, 2])
        return float(theta - self.compliance * tau)

    def _severity(self, t: float, omega: float) -> float:
        w = self._window
        if not math.isfinite(omega):
            w.clear()
            return math.nan
        w.append((t, omega))
        window = self.params.severity_window
        while len(w) > 1 and t - w[1][0] >= window:
            w.popleft()
        if t - w[0][0] < window - 1e-9:
            return math.nan
        x = np.fromiter((v for _, v in w), float, len(w))
        mean = float(x.mean())
        return float((x.max() - x.min()) / (2.0 * mean)) if mean > 0.0 else math.nan

    def profile(self):
        """Return (t [s], x [m], omega [rad/s], tau [N m]) of the string at the hindcast's time.

        None before the first hindcast.
        """
        return self.stream.profile()
