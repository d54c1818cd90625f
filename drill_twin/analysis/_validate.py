"""Input checks shared by `metrics` and `plots` (private)."""
from __future__ import annotations

import math

import numpy as np

from drill_twin.analysis.errors import AnalysisError

MIN_SAMPLES = 8        # fewest samples any analysis accepts [-]
UNIFORM_RTOL = 1e-3    # allowed deviation of one time step from the mean step, relative [-]


def signal(name: str, x: object, n: int | None = None, t: np.ndarray | None = None) -> np.ndarray:
    """`x` as a finite 1-D float64 array (of length `n` when given); else `AnalysisError`."""
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise AnalysisError(name, f'not convertible to a float64 array ({exc})') from None
    if arr.ndim != 1:
        raise AnalysisError(name, f'expected a 1-D array, got shape {arr.shape}')
    if n is not None and arr.size != n:
        raise AnalysisError(name, f'has {arr.size} samples but t has {n} (lengths must match)')
    if arr.size == 0:
        raise AnalysisError(name, 'is empty')
    bad = ~np.isfinite(arr)
    if bad.any():
        i = int(np.argmax(bad))
        where = f' (t = {t[i]:.6g} s)' if t is not None else ''
        raise AnalysisError(name, f'{int(bad.sum())} non-finite value(s), first {arr[i]} at index '
                                  f'{i}{where}')
    return arr


def time(t: object) -> tuple[np.ndarray, float]:
    """Check that `t` [s] is finite, increasing, uniform and long enough; return it and its step."""
    arr = signal('t', t)
    n = arr.size
    if n < MIN_SAMPLES:
        raise AnalysisError('t', f'has {n} samples; at least {MIN_SAMPLES} are needed')
    steps = np.diff(arr)
    if np.any(steps <= 0.0):
        i = int(np.argmax(steps <= 0.0))
        raise AnalysisError('t', f'not strictly increasing at index {i + 1} '
                                 f'(t = {arr[i]:.9g} s then {arr[i + 1]:.9g} s)')
    dt = (arr[-1] - arr[0]) / (n - 1)
    dev = np.abs(steps - dt)
    if dev.max() > UNIFORM_RTOL * dt:
        i = int(np.argmax(dev))
        raise AnalysisError('t', f'not uniformly sampled: step {steps[i]:.9g} s at index {i + 1} '
                                 f'vs mean step {dt:.9g} s (allowed deviation {UNIFORM_RTOL:g} '
                                 'relative)')
    return arr, float(dt)


def scalar(name: str, value: object, *, low: float | None = None, high: float | None = None,
           low_open: bool = False, high_open: bool = False) -> float:
    """`value` as a finite float in the given range; else `AnalysisError` naming the range."""
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise AnalysisError(name, f'{value!r} is not a number') from None
    ok = math.isfinite(v)
    if ok and low is not None:
        ok = v > low if low_open else v >= low
    if ok and high is not None:
        ok = v < high if high_open else v <= high
    if not ok:
        lo = '' if low is None else f'{"(" if low_open else "["}{low:g}'
        hi = '' if high is None else f'{high:g}{")" if high_open else "]"}'
        allowed = f'{lo or "(-inf"}, {hi or "inf)"}'
        raise AnalysisError(name, f'{value!r} is invalid; allowed: a finite number in {allowed}')
    return v
