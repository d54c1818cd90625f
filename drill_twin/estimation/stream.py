"""The surface measurement stream the estimator reads, and its checks.

A rig or the twin gives, per sample, a stamp t [s], the top-drive speed theta_dot [rad/s], the
string torque at the top as a torque sub reads it, surface_torque [N m] (the torque the drive
delivers into the string), and optionally the motor torque [N m] and the top-drive angle [rad].
`check_stream` finds what the estimator must not trust and splits the stream into clean stretches
(increasing, evenly spaced stamps, finite values): each problem is one line naming what is wrong
and where; the estimate is invalid over it (and for the string's two-way history after it, which
the hindcast needs again).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from drill_twin.errors import ConfigError

__all__ = ['SurfaceStream', 'check_stream', 'RATE_TOLERANCE', 'GAP_FACTOR']

#: a step off the stretch's usual step by more than this fraction starts a new stretch [-]
RATE_TOLERANCE = 0.05
#: a step above this many usual steps is a gap (below it, a change of rate) [-]
GAP_FACTOR = 1.5


@dataclass(frozen=True, eq=False)
class SurfaceStream:
    """Surface samples in SI units (arrays of one length).

    Attributes
    ----------
    t : numpy.ndarray
        Stamps [s].
    theta_dot : numpy.ndarray
        Top-drive speed [rad/s].
    surface_torque : numpy.ndarray
        String torque at the top (torque sub), the torque the drive delivers [N m].
    motor_torque : numpy.ndarray or None
        Motor torque [N m].
    theta : numpy.ndarray or None
        Top-drive angle [rad].
    rop : numpy.ndarray or None
        Rate of penetration read at the surface (the block's speed) [m/s].
    source : str
        Where it was read from (for messages).
    """

    t: np.ndarray
    theta_dot: np.ndarray
    surface_torque: np.ndarray
    motor_torque: Optional[np.ndarray] = None
    theta: Optional[np.ndarray] = None
    rop: Optional[np.ndarray] = None
    source: str = 'stream'

    def __post_init__(self) -> None:
        n = np.asarray(self.t).size
        for name in ('t', 'theta_dot', 'surface_torque', 'motor_torque', 'theta', 'rop'):
            x = getattr(self, name)
            if x is None:
                continue
            x = np.asarray(x, dtype=np.float64).ravel()
            if x.size != n:
                raise ConfigError(name, f'{x.size} samples', f'{n} samples, as t')
            object.__setattr__(self, name, x)
        if n == 0:
            raise ConfigError('t', 'no samples', 'at least one surface sample')


def _span(t: np.ndarray, i: int, j: int) -> str:
    return f'{t[i]:.3f} .. {t[j]:.3f} s'


def check_stream(s: SurfaceStream, min_samples: int = 2
                 ) -> tuple[list[tuple[int, int]], list[str]]:
    """Split `s` into clean stretches: ([(first, stop) sample indices], one note per problem).

    Dropped samples: a stamp or a needed value that is not finite (NaN), a stamp repeated or
    going back. Breaks: any step off the stretch's usual one (the median of its first five) by
    more than `RATE_TOLERANCE`: a change of rate when the steps after it keep the new size or it
    is below `GAP_FACTOR` usual steps, else a gap.
    """
    t = s.t
    notes: list[str] = []
    finite = np.isfinite(t) & np.isfinite(s.theta_dot) & np.isfinite(s.surface_torque)
    bad = np.flatnonzero(~finite)
    if bad.size:
        notes.append(f'{s.source}: {bad.size} sample(s) with a NaN or infinite stamp, speed or '
                     f'torque (first at sample {bad[0]}, t = {t[bad[0]]:.3f} s): estimate '
                     'invalid there and for the string\'s two-way travel time after')
    keep = np.flatnonzero(finite)
    # stamps that repeat or go back: drop them (keep the first of each)
    order_bad = []
    good = []
    last = -np.inf
    for i in keep:
        if t[i] <= last:
            order_bad.append(i)
        else:
            good.append(i)
            last = t[i]
    if order_bad:
        i = order_bad[0]
        notes.append(f'{s.source}: {len(order_bad)} sample(s) stamped at or before the one '
                     f'before (repeated or out of order; first at sample {i}, t = {t[i]:.6f} s): '
                     'dropped, estimate invalid after them')
    good = np.asarray(good, dtype=np.int64)
    if good.size < min_samples:
        return [], notes + [f'{s.source}: {good.size} usable sample(s): too few to estimate']
    steps = np.diff(t[good])
    contiguous = np.diff(good) == 1
    segments, gaps, changes = [], [], []
    a = 0                      # the stretch starts at good[a]
    usual = None
    for j, dt in enumerate(steps):
        if usual is None:
            usual = float(np.median(steps[j:j + 5]))
        if contiguous[j] and abs(dt - usual) <= RATE_TOLERANCE * usual:
            continue
        if contiguous[j]:
            after = steps[j + 1:j + 6]
            lasting = after.size > 0 and abs(float(np.median(after)) - dt) <= RATE_TOLERANCE * dt
            (changes if lasting or dt < GAP_FACTOR * usual else gaps).append((j, usual))
        if j + 1 - a >= min_samples:
            segments.append((int(good[a]), int(good[j]) + 1))
        a, usual = j + 1, None
    if good.size - a >= min_samples:
        segments.append((int(good[a]), int(good[-1]) + 1))
    if gaps:
        j, usual = gaps[0]
        notes.append(f'{s.source}: {len(gaps)} gap(s) in the stamps (first {steps[j]:.4f} s '
                     f'after t = {t[good[j]]:.3f} s, usual step {usual:.4f} s): estimate invalid '
                     'over each and for the two-way travel time after')
    if changes:
        j, usual = changes[0]
        notes.append(f'{s.source}: the sampling step changes from {usual:.4f} s to '
                     f'{steps[j]:.4f} s at t = {t[good[j]]:.3f} s: estimate restarted there')
    return segments, notes
