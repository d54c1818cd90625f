"""Run metrics of a drill-string simulation: spectrum, stick-slip severity, regimes, MSE.

Pure functions on uniformly sampled float64 arrays in SI units (time `t` [s], bit speed [rad/s],
torque [N m], weight [N], axial speed [m/s], depth of cut [m]). They return result dataclasses,
raise `AnalysisError` (a `ValueError`) on bad input and never print.

Severity follows drilling-anchors.md section 3: SSI = (max - min) / (2 mean) of the bit speed,
NORCE's definition, which is half the peak-to-peak-over-mean index of Jansen & van den Steen.
"""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from drill_twin.analysis import _validate as check
from drill_twin.analysis.errors import AnalysisError
from drill_twin.analysis.results import DominantFrequency, RegimeFractions, RunMetrics, Spectrum
from drill_twin.analysis.regimes import regime_flags

__all__ = ['AnalysisError', 'Spectrum', 'DominantFrequency', 'RegimeFractions', 'RunMetrics',
           'analysis_window', 'spectrum', 'dominant_frequency', 'severity', 'sliding_severity',
           'regime_fractions', 'mechanical_specific_energy', 'summarize', 'summarize_run']

_SIGNALS = ('omega', 'T', 'W', 'v', 'd')   # needed by `summarize` ('W0' optional)
_FLAT_PEAK = 1e-10  # a peak below this fraction of max|x| is numerical noise: no dominant frequency


def analysis_window(t: np.ndarray, t_start: float | None) -> slice:
    """Select samples with t > `t_start`; the second half of the run if that leaves less than half.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times, validated and increasing [s].
    t_start : float or None
        Start of the window (exclusive) [s]; None picks the second half, -inf the whole run.

    Returns
    -------
    slice
        The selected samples.
    """
    n = t.size
    half = n // 2
    if t_start is None:
        return slice(half, n)
    try:
        start = float(t_start)
    except (TypeError, ValueError):
        raise AnalysisError('t_start', f'{t_start!r} is not a number') from None
    if math.isnan(start):
        raise AnalysisError('t_start', 'is NaN; pass a time [s], -inf for the whole run, or None')
    i0 = int(np.searchsorted(t, start, side='right'))
    return slice(half, n) if n - i0 < n / 2 else slice(i0, n)


def _windowed(t: object, x: object, t_start: float | None, name: str = 'x'
              ) -> tuple[np.ndarray, np.ndarray, float]:
    tt, dt = check.time(t)
    xx = check.signal(name, x, tt.size, tt)
    sel = analysis_window(tt, t_start)
    return tt[sel], xx[sel], dt


def _spectrum(tw: np.ndarray, xw: np.ndarray, dt: float) -> tuple[Spectrum, np.ndarray, float]:
    n = xw.size
    w = np.hanning(n)
    coeffs = np.fft.rfft((xw - xw.mean()) * w)
    amplitude = 2.0 * np.abs(coeffs) / w.sum()
    amplitude[0] *= 0.5
    if n % 2 == 0:
        amplitude[-1] *= 0.5  # the Nyquist bin has no mirror either
    resolution = 1.0 / (n * dt)
    spec = Spectrum(freq=np.arange(amplitude.size) * resolution, amplitude=amplitude,
                    window=(float(tw[0]), float(tw[-1])), resolution=resolution)
    return spec, coeffs, float(np.sum(w * w))


def spectrum(t: np.ndarray, x: np.ndarray, t_start: float | None = None) -> Spectrum:
    """Single-sided Hann-windowed amplitude spectrum of `x` over the analysis window.

    Parameters
    ----------
    t : numpy.ndarray
        Uniform sample times [s].
    x : numpy.ndarray
        Signal, same length as `t` [any unit].
    t_start : float, optional
        Use t > t_start; None, or a start leaving less than half the run, uses the second half [s].
        Pass ``-inf`` for the whole record.

    Returns
    -------
    Spectrum
        Frequencies [Hz], amplitudes [unit of x], window [s] and resolution [Hz].

    Raises
    ------
    AnalysisError
        Mismatched lengths, non-uniform or short `t`, non-finite values.
    """
    tw, xw, dt = _windowed(t, x, t_start)
    if xw.size < check.MIN_SAMPLES:
        raise AnalysisError('t_start', f'leaves {xw.size} samples; at least {check.MIN_SAMPLES} '
                                       'are needed')
    return _spectrum(tw, xw, dt)[0]


def dominant_frequency(t: np.ndarray, x: np.ndarray, t_start: float | None = None,
                       f_min: float = 0.05) -> DominantFrequency:
    """Frequency and amplitude of the strongest spectral line at or above `f_min`.

    Parameters
    ----------
    t : numpy.ndarray
        Uniform sample times [s].
    x : numpy.ndarray
        Signal, same length as `t` [any unit].
    t_start : float, optional
        Window start as in `spectrum` [s].
    f_min : float
        Lowest frequency searched (keeps the mean and the window's DC leakage out) [Hz].

    Returns
    -------
    DominantFrequency
        Refined frequency [Hz] (NaN when the signal is constant), line amplitude [unit of x],
        window [s], resolution [Hz].

    Raises
    ------
    AnalysisError
        Bad inputs, or no spectral bin in [f_min, Nyquist].
    """
    f_min = check.scalar('f_min', f_min, low=0.0)
    tw, xw, dt = _windowed(t, x, t_start)
    if xw.size < check.MIN_SAMPLES:
        raise AnalysisError('t_start', f'leaves {xw.size} samples; at least {check.MIN_SAMPLES} '
                                       'are needed')
    spec, coeffs, sum_w2 = _spectrum(tw, xw, dt)
    amp = spec.amplitude
    candidates = np.flatnonzero(spec.freq >= max(f_min, spec.resolution * 0.5))
    if candidates.size == 0:
        raise AnalysisError('f_min', f'{f_min:g} Hz leaves no bin below the Nyquist frequency '
                                     f'{spec.freq[-1]:g} Hz')
    k = int(candidates[np.argmax(amp[candidates])])
    scale = float(np.max(np.abs(xw))) or 1.0
    if amp[k] <= _FLAT_PEAK * scale:
        return DominantFrequency(math.nan, float(amp[k]), spec.window, spec.resolution)
    shift = 0.0
    if 0 < k < amp.size - 1:
        tiny = _FLAT_PEAK * scale * 1e-6
        a, b, c = np.log(np.maximum(amp[k - 1:k + 2], tiny))
        curvature = a - 2.0 * b + c
        if curvature < 0.0:
            shift = float(np.clip(0.5 * (a - c) / curvature, -0.5, 0.5))
    lobe = coeffs[max(k - 2, 0):k + 3]
    # Parseval: a line A cos(2 pi f t) puts n sum(w^2) A^2 / 4 into its positive-frequency lobe.
    line_amp = math.sqrt(4.0 * float(np.sum(np.abs(lobe) ** 2)) / (xw.size * sum_w2))
    return DominantFrequency(float((k + shift) * spec.resolution), line_amp, spec.window,
                             spec.resolution)


def severity(omega: np.ndarray) -> float:
    """Stick-slip severity SSI = (max - min) / (2 mean) of the bit speed.

    Parameters
    ----------
    omega : numpy.ndarray
        Bit speed over the window of interest [rad/s].

    Returns
    -------
    float
        SSI [-]: A for omega_bar (1 + A sin), omega_max / (2 omega_bar) with a stick phase,
        above 1 with backward rotation; NaN when mean <= 0 (undefined).
    """
    w = check.signal('omega', omega)
    mean = float(w.mean())
    if mean <= 0.0:
        return math.nan
    return float((w.max() - w.min()) / (2.0 * mean))


def sliding_severity(t: np.ndarray, omega: np.ndarray, window: float = 20.0) -> np.ndarray:
    """SSI over a trailing window of `window` seconds at every sample, in O(n).

    Parameters
    ----------
    t : numpy.ndarray
        Uniform sample times [s].
    omega : numpy.ndarray
        Bit speed [rad/s].
    window : float
        Window length; sample i uses the samples in [t_i - window, t_i] [s].

    Returns
    -------
    numpy.ndarray
        SSI per sample [-]; NaN until the window is full (t_i - t_0 < window) and where the window
        mean is <= 0.
    """
    tt, dt = check.time(t)
    w = check.signal('omega', omega, tt.size, tt)
    window = check.scalar('window', window, low=0.0, low_open=True)
    m = int(round(window / dt)) + 1
    out = np.full(w.size, np.nan)
    if m > w.size:
        return out
    hi, lo = _sliding(w, m, np.maximum), _sliding(w, m, np.minimum)
    total = np.concatenate(([0.0], np.cumsum(w)))
    mean = (total[m:] - total[:-m]) / m
    with np.errstate(divide='ignore', invalid='ignore'):
        out[m - 1:] = np.where(mean > 0.0, (hi - lo) / (2.0 * mean), np.nan)
    return out


def _sliding(x: np.ndarray, m: int, ufunc: np.ufunc) -> np.ndarray:
    """Apply `ufunc` (maximum or minimum) over every window x[j : j + m], j = 0 .. n - m, in O(n).

    van Herk / Gil-Werman: in blocks of m, the running extreme from each block's start (g) and
    to its end (h); a window spans at most two blocks, so its extreme is ufunc(h[j], g[j+m-1]).
    """
    n = x.size
    blocks = np.concatenate((x, np.full((-n) % m, x[-1]))).reshape(-1, m)
    g = ufunc.accumulate(blocks, axis=1).ravel()
    h = ufunc.accumulate(blocks[:, ::-1], axis=1)[:, ::-1].ravel()
    j = np.arange(n - m + 1)
    return ufunc(h[j], g[j + m - 1])


def regime_fractions(t: np.ndarray, omega: np.ndarray, W: np.ndarray, *, omega_stick: float,
                     W0: float | np.ndarray, bounce_W: float) -> RegimeFractions:
    """Fractions of time the bit is stuck, rotating backward and off bottom.

    Parameters
    ----------
    t : numpy.ndarray
        Uniform sample times (checked; each sample stands for one step) [s].
    omega : numpy.ndarray
        Bit speed [rad/s].
    W : numpy.ndarray
        Weight on bit [N].
    omega_stick : float
        Stuck while |omega| <= omega_stick; backward while omega < -omega_stick [rad/s].
    W0 : float or numpy.ndarray
        Weight-on-bit set-point in force, one value or one per sample [N].
    bounce_W : float
        Off bottom while W < bounce_W * W0 [-].

    Returns
    -------
    RegimeFractions
        stick, backward, bounce in [0, 1] [-].
    """
    tt, _ = check.time(t)
    w = check.signal('omega', omega, tt.size, tt)
    weight = check.signal('W', W, tt.size, tt)
    omega_stick = check.scalar('omega_stick', omega_stick, low=0.0)
    W0 = (check.signal('W0', W0, tt.size, tt) if np.ndim(W0)
          else check.scalar('W0', W0, low=0.0))
    bounce_W = check.scalar('bounce_W', bounce_W, low=0.0, high=1.0, high_open=True)
    stick, backward, bounce = regime_flags(w, weight, omega_stick=omega_stick, W0=W0,
                                           bounce_W=bounce_W)
    return RegimeFractions(stick=float(np.mean(stick)), backward=float(np.mean(backward)),
                           bounce=float(np.mean(bounce)))


def mechanical_specific_energy(W: np.ndarray, T: np.ndarray, omega: np.ndarray, rop: np.ndarray,
                               a: float) -> float:
    """Teale's mechanical specific energy over a window, MSE = W/A + T omega / (A ROP).

    Averaged as energy per drilled volume: mean(W)/A + mean(T omega)/(A mean(ROP)), A = pi a^2,
    i.e. rotary work over the window divided by the volume drilled (instantaneous ROP is zero or
    negative during stick-slip and bounce). Constant signals give Teale's formula exactly.

    Parameters
    ----------
    W : numpy.ndarray
        Weight on bit [N].
    T : numpy.ndarray
        Torque on bit [N m].
    omega : numpy.ndarray
        Bit speed [rad/s].
    rop : numpy.ndarray
        Rate of penetration (bit axial speed, downward positive) [m/s].
    a : float
        Bit radius [m].

    Returns
    -------
    float
        MSE [Pa]; NaN when mean ROP <= 0.
    """
    weight = check.signal('W', W)
    n = weight.size
    torque = check.signal('T', T, n)
    w = check.signal('omega', omega, n)
    v = check.signal('rop', rop, n)
    a = check.scalar('a', a, low=0.0, low_open=True)
    area = math.pi * a * a
    rop_mean = float(v.mean())
    if rop_mean <= 0.0:
        return math.nan
    return float(weight.mean() / area + np.mean(torque * w) / (area * rop_mean))


def summarize(t: np.ndarray, signals: Mapping[str, np.ndarray], *, omega_nominal: float, W0: float,
              a: float, omega_stick: float, bounce_W: float, settle_time: float = 50.0,
              severity_window: float = 20.0) -> RunMetrics:
    """All run metrics over the settled window (t > settle_time, else the second half).

    Parameters
    ----------
    t : numpy.ndarray
        Uniform sample times [s].
    signals : Mapping[str, numpy.ndarray]
        'omega' bit speed [rad/s], 'T' torque on bit [N m], 'W' weight on bit [N], 'v' bit axial
        speed [m/s], 'd' depth of cut [m]; other keys are ignored.
    omega_nominal : float
        Nominal (imposed) speed Omega0, kept for reference [rad/s].
    W0 : float
        Weight-on-bit set-point, used where `signals` has no 'W0' (the set-point in force) [N].
    a : float
        Bit radius [m].
    omega_stick : float
        Stick threshold on |omega| [rad/s].
    bounce_W : float
        Bounce threshold as a fraction of W0 [-].
    settle_time : float
        End of the transient [s].
    severity_window : float
        Sliding severity window [s].

    Returns
    -------
    RunMetrics
        Floats in SI units.

    Raises
    ------
    AnalysisError
        A missing signal, mismatched lengths, bad time base, non-finite values or parameters.
    """
    tt, _ = check.time(t)
    missing = [key for key in _SIGNALS if key not in signals]
    if missing:
        raise AnalysisError('signals', f'missing {", ".join(missing)}; '
                                       f'needed: {", ".join(_SIGNALS)}')
    sig = {key: check.signal(key, signals[key], tt.size, tt) for key in _SIGNALS}
    omega_nominal = check.scalar('omega_nominal', omega_nominal, low=0.0, low_open=True)
    settle_time = check.scalar('settle_time', settle_time)
    sel = analysis_window(tt, settle_time)
    tw = tt[sel]
    if tw.size < check.MIN_SAMPLES:
        raise AnalysisError('t', f'the analysis window holds {tw.size} samples; at least '
                                 f'{check.MIN_SAMPLES} needed')
    w = {key: x[sel] for key, x in sig.items()}
    om = w['omega']
    peak = dominant_frequency(tw, om, t_start=-math.inf)
    if 'W0' in signals:
        W0 = check.signal('W0', signals['W0'], tt.size, tt)[sel]
    regimes = regime_fractions(tw, om, w['W'], omega_stick=omega_stick, W0=W0, bounce_W=bounce_W)
    sliding = sliding_severity(tw, om, severity_window)
    finite = sliding[np.isfinite(sliding)]
    return RunMetrics(
        window=(float(tw[0]), float(tw[-1])),
        dominant_frequency_hz=peak.frequency,
        frequency_resolution_hz=peak.resolution,
        omega_nominal=omega_nominal,
        omega_min=float(om.min()), omega_max=float(om.max()), omega_mean=float(om.mean()),
        severity=severity(om),
        severity_sliding_mean=float(finite.mean()) if finite.size else math.nan,
        stick_fraction=regimes.stick, backward_fraction=regimes.backward,
        bounce_fraction=regimes.bounce,
        rop_mean=float(w['v'].mean()),
        mse_mean=mechanical_specific_energy(w['W'], w['T'], om, w['v'], a),
        T_mean=float(w['T'].mean()), W_mean=float(w['W'].mean()), d_mean=float(w['d'].mean()))


def summarize_run(t: np.ndarray, signals: Mapping[str, np.ndarray], params) -> RunMetrics:
    """`summarize` with the thresholds and windows of a `Params` (the one call apps make).

    `signals` holds the simulator's outputs by name (`drill_twin.model.signals`); its 'W0' column,
    the set-point in force, defines bit bounce (else `params.W0`).
    """
    p = params
    return summarize(t, signals, omega_nominal=p.Omega0, W0=p.W0, a=p.a,
                     omega_stick=p.omega_stick, bounce_W=p.bounce_W, settle_time=p.settle_time,
                     severity_window=p.severity_window)
