"""The simulator's stepping thread: ticks paced by absolute deadlines, with honest statistics.

No ROS here (testable alone). Each tick the loop calls ``advance(period)`` (steps the model by
exactly one publish period of simulated time and returns what to publish, or None when there is
nothing to step), waits until the tick's wall-clock deadline ``anchor + k * period / rtf`` and
calls ``emit(payload)``. Computing before waiting keeps the step cost out of the publish jitter.

Deadlines are absolute, so sleep errors never accumulate (ros2-mcap.md section 6). A tick emitted
more than one wall period after its deadline is an *overrun*: counted, never hidden. The loop then
catches up without sleeping, but only while the backlog is below ``max_catch_up`` [s of wall
time]; beyond that it drops the backlog (a *slip*: simulated time falls behind, and the achieved
real-time factor shows it). ``rtf = 0`` runs as fast as possible, with no deadlines.
"""
from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable, Optional

import numpy as np

__all__ = ['SteppingLoop', 'LoopStats', 'WAIT']

#: what ``advance`` returns to wait for an input (lockstep) with the deadlines kept: the loop
#: calls it again at once after `SteppingLoop.poke`, else after _WAIT_POLL (10 ms).
WAIT = object()

_RING = 1 << 13          # publish intervals kept for the window percentiles (8 s at 1 kHz)
_HIST_LOW, _HIST_PER_DECADE, _HIST_DECADES = 1e-7, 50, 8   # totals: log bins 1e-7 .. 10 s, 4.7 %
_IDLE_WAIT = 0.1         # [s] wall: how often an idle loop (paused, finished) re-checks
_WAIT_POLL = 0.01        # [s] wall: how often a waiting step (WAIT) retries without a poke


@dataclass(frozen=True)
class LoopStats:
    """Figures of the stepping loop over one window (between two `SteppingLoop.stats` calls).

    Attributes
    ----------
    ticks, overruns, slips : int
        Ticks emitted, ticks emitted > 1 wall period late, backlogs dropped (window counts).
    ticks_total, overruns_total, slips_total : int
        The same since the loop started.
    sim_time : float
        Simulated time advanced in the window [s].
    wall_time : float
        Wall time spent stepping in the window, pauses excluded [s].
    achieved_rtf : float
        sim_time / wall_time (NaN if nothing ran) [-].
    achieved_rtf_total : float
        The same since the loop started [-].
    jitter_p50, jitter_p99, jitter_max : float
        Percentiles of |publish interval - period / rtf| in the window (NaN at rtf 0) [s].
    jitter_p50_total, jitter_p99_total : float
        The same since the start, from a log histogram (bins 4.7 % wide; NaN at rtf 0) [s].
    late_max : float
        Largest lateness of an emit after its deadline in the window [s].
    """

    ticks: int
    overruns: int
    slips: int
    ticks_total: int
    overruns_total: int
    slips_total: int
    sim_time: float
    wall_time: float
    achieved_rtf: float
    achieved_rtf_total: float
    jitter_p50: float
    jitter_p99: float
    jitter_max: float
    jitter_p50_total: float
    jitter_p99_total: float
    late_max: float


class SteppingLoop:
    """One thread that advances and emits on absolute deadlines.

    Parameters
    ----------
    advance : callable
        ``advance(period) -> payload, None or WAIT``: step by `period` [s of simulated time]. None
        means nothing was stepped (finished, failed): the loop idles until `wake` and re-anchors
        its deadlines; WAIT that the step waits for an input (`poke`), deadlines kept.
    emit : callable
        ``emit(payload)``: publish; called from the loop thread at the tick's deadline.
    period : float
        Simulated time per tick [s].
    rtf : float
        Real-time factor: 1 real time, 2 twice as fast, 0 as fast as possible [-].
    max_catch_up : float
        Largest backlog caught up by ticking without sleeping [s of wall time].
    on_error : callable, optional
        ``on_error(exc)`` for an exception from `advance` or `emit`; the loop then idles.
    """

    def __init__(self, advance: Callable[[float], Any], emit: Callable[[Any], None],
                 period: float, rtf: float, max_catch_up: float = 0.1,
                 on_error: Optional[Callable[[BaseException], None]] = None) -> None:
        self._advance, self._emit, self._on_error = advance, emit, on_error
        self._period, self._rtf, self._max_catch_up = period, rtf, max_catch_up
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = False
        self._paused = False
        self._retime = True            # re-anchor the deadlines before the next tick
        self._thread: Optional[threading.Thread] = None
        self._jitter = np.zeros(_RING)
        self._hist = np.zeros(_HIST_PER_DECADE * _HIST_DECADES + 1, dtype=np.int64)
        self._n_jitter = 0             # intervals written to the ring since the start
        self._jitter_mark = 0          # ... up to the last stats window
        self._count = dict(ticks=0, overruns=0, slips=0)
        self._mark = dict(ticks=0, overruns=0, slips=0, sim=0.0, wall=0.0)
        self._sim_time = 0.0           # simulated time emitted [s]
        self._wall_time = 0.0          # wall time stepping, pauses excluded [s]
        self._late_max = 0.0

    # -- control (any thread) -------------------------------------------------------------------
    def start(self) -> None:
        """Start the thread (daemon, so a crash elsewhere never leaves the process hanging)."""
        self._thread = threading.Thread(target=self._run, name='stepping', daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 5.0) -> bool:
        """Stop and join the thread; True if it ended within `timeout` [s]."""
        with self._lock:
            self._stop = True
        self._wake.set()
        if self._thread is None:
            return True
        self._thread.join(timeout)
        return not self._thread.is_alive()

    def set_paused(self, paused: bool) -> None:
        """Pause (no ticks, simulated time stands still) or resume (deadlines re-anchored)."""
        with self._lock:
            self._paused = paused
            self._retime = True
        self._wake.set()

    @property
    def paused(self) -> bool:
        """True while paused."""
        return self._paused

    def set_timing(self, period: Optional[float] = None, rtf: Optional[float] = None,
                   max_catch_up: Optional[float] = None) -> None:
        """Change the tick period [s of simulated time], real-time factor or catch-up bound."""
        with self._lock:
            if period is not None:
                self._period = period
            if rtf is not None:
                self._rtf = rtf
            if max_catch_up is not None:
                self._max_catch_up = max_catch_up
            self._retime = True
        self._wake.set()

    def poke(self) -> None:
        """Retry a step that waits (``advance`` returned WAIT) at once; the deadlines stay."""
        self._wake.set()

    def wake(self) -> None:
        """Re-check at once (after a reset or any change that may let an idle loop step)."""
        with self._lock:
            self._retime = True
        self._wake.set()

    def stats(self) -> LoopStats:
        """Figures since the previous call (and totals); thread-safe, no growing allocation."""
        with self._lock:
            c, m = dict(self._count), self._mark
            sim, wall, late = self._sim_time, self._wall_time, self._late_max
            n = self._n_jitter
            k = min(n - self._jitter_mark, _RING)
            idx = np.arange(n - k, n) % _RING
            window = self._jitter[idx]
            hist = self._hist.copy()
            self._mark = dict(c, sim=sim, wall=wall)
            self._jitter_mark = n
            self._late_max = 0.0
        dsim, dwall = sim - m['sim'], wall - m['wall']
        p50, p99, pmax = (np.percentile(window, [50, 99, 100]) if k else (math.nan,) * 3)
        return LoopStats(
            ticks=c['ticks'] - m['ticks'], overruns=c['overruns'] - m['overruns'],
            slips=c['slips'] - m['slips'], ticks_total=c['ticks'], overruns_total=c['overruns'],
            slips_total=c['slips'], sim_time=dsim, wall_time=dwall,
            achieved_rtf=dsim / dwall if dwall > 0 else math.nan,
            achieved_rtf_total=sim / wall if wall > 0 else math.nan,
            jitter_p50=float(p50), jitter_p99=float(p99), jitter_max=float(pmax),
            jitter_p50_total=_hist_quantile(hist, 0.50),
            jitter_p99_total=_hist_quantile(hist, 0.99),
            late_max=late)

    # -- the thread -----------------------------------------------------------------------------
    def _run(self) -> None:
        anchor = last_emit = 0.0
        k = 0
        while True:
            with self._lock:
                if self._stop:
                    return
                paused, period, rtf = self._paused, self._period, self._rtf
                catch_up = self._max_catch_up
                if self._retime:
                    self._retime = False
                    self._wake.clear()
                    anchor = last_emit = time.monotonic()
                    k = 0
            if paused:   # every flag is read again above: a poke must not turn this into a spin
                self._wake.wait(_IDLE_WAIT)
                self._wake.clear()
                continue
            try:
                payload = self._advance(period)
                if payload is WAIT:
                    self._wake.wait(_WAIT_POLL)
                    self._wake.clear()   # before the retry, which sees any input that came
                    continue
                if payload is None:  # nothing stepped: idle until something changes
                    self._wake.wait(_IDLE_WAIT)
                    with self._lock:
                        self._retime = True
                    continue
                k += 1
                late = 0.0
                if rtf > 0.0:
                    wall_period = period / rtf
                    deadline = anchor + k * wall_period
                    wait = deadline - time.monotonic()
                    while wait > 0.0 and self._wake.wait(wait):   # woken early
                        with self._lock:
                            if self._stop:
                                return
                            if self._retime:   # pause or a change: emit, then re-anchor
                                break
                        self._wake.clear()     # a poke: keep to the deadline
                        wait = deadline - time.monotonic()
                    late = time.monotonic() - deadline
                self._emit(payload)
                now = time.monotonic()
                self._account(now, last_emit, period, rtf, late)
                last_emit = now
                if rtf > 0.0 and late > catch_up:  # drop the backlog: re-anchor at now
                    anchor, k = now, 0
                    with self._lock:
                        self._count['slips'] += 1
            except Exception as exc:  # noqa: BLE001 (reported to the owner; the loop idles)
                with self._lock:
                    self._paused = True
                if self._on_error is not None:
                    self._on_error(exc)

    def _account(self, now: float, last_emit: float, period: float, rtf: float,
                 late: float) -> None:
        with self._lock:
            self._count['ticks'] += 1
            self._sim_time += period
            self._wall_time += now - last_emit
            if rtf > 0.0:
                wall_period = period / rtf
                if late > wall_period:
                    self._count['overruns'] += 1
                self._late_max = max(self._late_max, late)
                jitter = abs((now - last_emit) - wall_period)
                self._jitter[self._n_jitter % _RING] = jitter
                self._n_jitter += 1
                self._hist[_hist_bin(jitter)] += 1


def _hist_bin(x: float) -> int:
    if x <= _HIST_LOW:
        return 0
    i = int((math.log10(x / _HIST_LOW)) * _HIST_PER_DECADE) + 1
    return min(i, _HIST_PER_DECADE * _HIST_DECADES)


def _hist_quantile(hist: np.ndarray, q: float) -> float:
    """Return the q-quantile [s] of the jitter histogram: the geometric centre of its bin."""
    total = int(hist.sum())
    if total == 0:
        return math.nan
    i = int(np.searchsorted(np.cumsum(hist), q * total))
    if i == 0:
        return _HIST_LOW
    return _HIST_LOW * 10.0 ** ((i - 0.5) / _HIST_PER_DECADE)
