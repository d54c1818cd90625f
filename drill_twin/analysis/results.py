"""Result dataclasses of the analysis layer (floats in SI units; `RunMetrics.format` for people)."""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

__all__ = ['Spectrum', 'DominantFrequency', 'RegimeFractions', 'RunMetrics']


@dataclass(frozen=True, eq=False)
class Spectrum:
    """Single-sided amplitude spectrum of a windowed signal.

    Attributes
    ----------
    freq : numpy.ndarray
        Frequencies k / (n dt), k = 0 .. n // 2 [Hz].
    amplitude : numpy.ndarray
        Single-sided amplitude of the mean-removed signal, Hann window with amplitude correction
        (a sinusoid of amplitude A on a bin reads A) [unit of the signal].
    window : tuple of float
        First and last sample time of the analysed window (t0, t1) [s].
    resolution : float
        Bin spacing 1 / (n dt) [Hz].
    """

    freq: np.ndarray
    amplitude: np.ndarray
    window: tuple[float, float]
    resolution: float


@dataclass(frozen=True)
class DominantFrequency:
    """The strongest spectral line above `f_min`.

    Attributes
    ----------
    frequency : float
        Peak frequency refined by parabolic interpolation of the log amplitude (NaN for a signal
        without oscillation) [Hz].
    amplitude : float
        Amplitude of that line from the power in its Hann main lobe (+-2 bins), free of the
        scalloping loss between bins [unit of the signal].
    window : tuple of float
        Analysed window (t0, t1) [s].
    resolution : float
        Bin spacing of the underlying spectrum [Hz].
    """

    frequency: float
    amplitude: float
    window: tuple[float, float]
    resolution: float


@dataclass(frozen=True)
class RegimeFractions:
    """Fractions of samples (of time, for uniform sampling) in each bit regime [-].

    Attributes
    ----------
    stick : float
        |omega| <= omega_stick.
    backward : float
        omega < -omega_stick.
    bounce : float
        W < bounce_W * W0 (bit off bottom).
    """

    stick: float
    backward: float
    bounce: float


@dataclass(frozen=True)
class RunMetrics:
    """Metrics of one run over its settled window; every float in SI units (see `format`).

    Attributes
    ----------
    window : tuple of float
        Analysed window (t0, t1) [s].
    dominant_frequency_hz : float
        Dominant frequency of the bit speed, refined (NaN without oscillation) [Hz].
    frequency_resolution_hz : float
        Spectral bin spacing [Hz].
    omega_nominal : float
        Nominal speed Omega0 (reference) [rad/s].
    omega_min, omega_max, omega_mean : float
        Bit speed extremes and mean [rad/s].
    severity : float
        SSI = (max - min) / (2 mean) over the window (NaN if mean <= 0) [-].
    severity_sliding_mean : float
        Mean of the sliding SSI inside the window (NaN if the window is shorter) [-].
    stick_fraction, backward_fraction, bounce_fraction : float
        Fractions of time stuck, rotating backward, off bottom [-].
    rop_mean : float
        Mean rate of penetration [m/s].
    mse_mean : float
        Mechanical specific energy over the window (NaN if mean ROP <= 0) [Pa].
    T_mean : float
        Mean torque on bit [N m].
    W_mean : float
        Mean weight on bit [N].
    d_mean : float
        Mean depth of cut [m].
    """

    window: tuple[float, float]
    dominant_frequency_hz: float
    frequency_resolution_hz: float
    omega_nominal: float
    omega_min: float
    omega_max: float
    omega_mean: float
    severity: float
    severity_sliding_mean: float
    stick_fraction: float
    backward_fraction: float
    bounce_fraction: float
    rop_mean: float
    mse_mean: float
    T_mean: float
    W_mean: float
    d_mean: float

    def as_dict(self) -> dict[str, Any]:
        """Field names to values (SI units; `window` as a (t0, t1) tuple [s])."""
        return asdict(self)

    def format(self) -> str:
        """Format an aligned, human-readable table: quantity, value, unit (no trailing newline)."""
        undefined = 'undefined (mean omega <= 0)'
        rows = [
            ('analysis window', f'{self.window[0]:.3f} .. {self.window[1]:.3f}', 's'),
            ('dominant frequency', _num(self.dominant_frequency_hz, '.4f', 'none'), 'Hz'),
            ('frequency resolution', f'{self.frequency_resolution_hz:.4f}', 'Hz'),
            ('omega nominal', f'{self.omega_nominal:.3f}', 'rad/s'),
            ('omega min', f'{self.omega_min:.3f}', 'rad/s'),
            ('omega mean', f'{self.omega_mean:.3f}', 'rad/s'),
            ('omega max', f'{self.omega_max:.3f}', 'rad/s'),
            ('severity (max-min)/(2 mean)', _num(self.severity, '.4f', undefined), '-'),
            ('severity, sliding mean', _num(self.severity_sliding_mean, '.4f', 'undefined'), '-'),
            ('stick fraction', f'{100 * self.stick_fraction:.2f}', '%'),
            ('backward fraction', f'{100 * self.backward_fraction:.2f}', '%'),
            ('bounce fraction', f'{100 * self.bounce_fraction:.2f}', '%'),
            ('ROP mean', f'{self.rop_mean:.4e}', 'm/s'),
            ('ROP mean', f'{3600 * self.rop_mean:.3f}', 'm/h'),
            ('MSE mean', _num(self.mse_mean * 1e-6, '.3f', 'undefined (mean ROP <= 0)'), 'MPa'),
            ('torque on bit mean', f'{self.T_mean * 1e-3:.4f}', 'kN m'),
            ('weight on bit mean', f'{self.W_mean * 1e-3:.3f}', 'kN'),
            ('depth of cut mean', f'{self.d_mean * 1e3:.4f}', 'mm'),
        ]
        wq = max(len(r[0]) for r in rows)
        wv = max(len(r[1]) for r in rows)
        return '\n'.join(f'{q:<{wq}}  {v:>{wv}}  {u}' for q, v, u in rows)


#: the SI unit of every `RunMetrics` field (tables and files carry these; plots may rescale)
METRIC_UNITS: dict[str, str] = {
    'window': 's', 'dominant_frequency_hz': 'Hz', 'frequency_resolution_hz': 'Hz',
    'omega_nominal': 'rad/s', 'omega_min': 'rad/s', 'omega_max': 'rad/s', 'omega_mean': 'rad/s',
    'severity': '-', 'severity_sliding_mean': '-', 'stick_fraction': '-',
    'backward_fraction': '-', 'bounce_fraction': '-', 'rop_mean': 'm/s', 'mse_mean': 'Pa',
    'T_mean': 'N m', 'W_mean': 'N', 'd_mean': 'm',
}
assert set(METRIC_UNITS) == set(RunMetrics.__dataclass_fields__)


def _num(value: float, spec: str, nan_text: str) -> str:
    return nan_text if math.isnan(value) else format(value, spec)
