"""Metrics on synthetic signals with closed-form answers (drill_twin.analysis.metrics)."""
import math
import time

import numpy as np
import pytest

from drill_twin.analysis import (AnalysisError, RunMetrics, analysis_window, dominant_frequency,
                                 mechanical_specific_energy, regime_fractions, severity,
                                 sliding_severity, spectrum, summarize)
from drill_twin.errors import DrillTwinError

OMEGA0 = 14.42   # nominal bit speed [rad/s]
W0 = 172.0e3     # nominal weight on bit [N]
A_BIT = 0.108    # bit radius [m]


def _time(duration, dt):
    """Uniform samples k dt on [0, duration) [s] (k dt, not cumulative sums: exactly uniform)."""
    return np.arange(int(round(duration / dt))) * dt


def _arcsine_fraction(s):
    """Fraction of a period in which sin(theta) <= s (s in [-1, 1])."""
    return 0.5 + math.asin(s) / math.pi


# --- spectrum and dominant frequency ---------------------------------------------------------

@pytest.mark.parametrize('f1, a1, f2, a2', [
    (0.4534, 3.0, 7.4014, 1.0),   # first torsional mode dominates (M1-like, Fig. 8)
    (0.4534, 0.5, 7.4014, 2.0),   # sixth mode dominates (M2-like)
    (1.7108, 1.2, 3.1781, 0.9),   # two close modes of similar size
])
def test_dominant_frequency_of_a_sum_of_sines(f1, a1, f2, a2):
    t = _time(200.0, 1e-3)
    x = OMEGA0 + a1 * np.sin(2 * np.pi * f1 * t + 0.3) + a2 * np.sin(2 * np.pi * f2 * t + 1.1)
    peak = dominant_frequency(t, x, t_start=50.0)
    f_true, a_true = (f1, a1) if a1 > a2 else (f2, a2)
    n = np.count_nonzero(t > 50.0)
    assert peak.resolution == pytest.approx(1.0 / (n * 1e-3), rel=1e-12)
    # Bin offsets (resolution 1/150 Hz): 0.4534 Hz at 68.01 bins, 7.4014 Hz at 1110.20, 1.7108 Hz
    # at 256.62. The log-parabola bias of a Hann window is <= 0.016 bin: a tenth of a bin holds.
    assert abs(peak.frequency - f_true) <= peak.resolution / 10
    # Main-lobe power gives the line amplitude to < 0.03 % for an isolated line: 1 % is generous.
    assert peak.amplitude == pytest.approx(a_true, rel=0.01)
    assert peak.window == (pytest.approx(50.001), pytest.approx(199.999))


@pytest.mark.parametrize('offset_bins', [0.0, 0.25, 0.5])
def test_dominant_frequency_refinement_across_a_bin(offset_bins):
    """Worst case of the interpolation is half-way between bins; still within a tenth of a bin."""
    t = _time(100.0, 2e-3)
    res = 1.0 / (t.size * 2e-3)
    f = (40 + offset_bins) * res
    x = 2.0 * np.cos(2 * np.pi * f * t)
    peak = dominant_frequency(t, x, t_start=-math.inf)
    assert abs(peak.frequency - f) <= res / 10
    assert peak.amplitude == pytest.approx(2.0, rel=0.01)


def test_spectrum_amplitude_correction_and_grid():
    t = _time(100.0, 1e-3)
    f = 2.5  # on a bin of the 50 s second half (resolution 0.02 Hz)
    x = 5.0 + 1.5 * np.sin(2 * np.pi * f * t)
    spec = spectrum(t, x)  # default window: the second half
    assert spec.window == (pytest.approx(50.0), pytest.approx(99.999))
    assert spec.resolution == pytest.approx(0.02, rel=1e-12)
    assert spec.freq.shape == spec.amplitude.shape == (25001,)
    assert spec.freq[1] - spec.freq[0] == pytest.approx(spec.resolution)
    k = int(np.argmax(spec.amplitude))
    assert spec.freq[k] == pytest.approx(f)
    # Hann amplitude correction: an on-bin line reads its amplitude (symmetric window: O(1/n) off).
    assert spec.amplitude[k] == pytest.approx(1.5, rel=1e-3)
    assert spec.amplitude[0] < 1e-6  # the mean (5.0) is removed


def test_dominant_frequency_ignores_frequencies_below_f_min():
    t = _time(200.0, 1e-2)
    x = 3.0 * np.sin(2 * np.pi * 0.03 * t) + 1.0 * np.sin(2 * np.pi * 1.25 * t)
    assert dominant_frequency(t, x, f_min=0.05).frequency == pytest.approx(1.25, abs=1e-3)
    assert dominant_frequency(t, x, f_min=0.0).frequency == pytest.approx(0.03, abs=5e-3)


def test_dominant_frequency_of_a_constant_signal_is_nan():
    t = _time(20.0, 1e-2)
    peak = dominant_frequency(t, np.full(t.size, OMEGA0))
    assert math.isnan(peak.frequency)
    assert peak.amplitude < 1e-9


# --- analysis window -------------------------------------------------------------------------

def test_analysis_window_rules():
    t = _time(200.0, 1.0)                                  # 0 .. 199 s
    assert analysis_window(t, 50.0) == slice(51, 200)      # t > 50 s
    assert analysis_window(t, None) == slice(100, 200)     # second half
    assert analysis_window(t, 150.0) == slice(100, 200)    # would leave < half: second half
    assert analysis_window(t, -math.inf) == slice(0, 200)  # whole run
    with pytest.raises(AnalysisError, match='t_start'):
        analysis_window(t, math.nan)


# --- severity --------------------------------------------------------------------------------

@pytest.mark.parametrize('amp', [0.05, 0.4, 0.9])
def test_severity_of_a_sinusoid_is_its_relative_amplitude(amp):
    t = _time(20.0, 1e-3)  # ten whole periods of 0.5 Hz; the crests fall on samples
    omega = OMEGA0 * (1.0 + amp * np.sin(2 * np.pi * 0.5 * t))
    assert severity(omega) == pytest.approx(amp, rel=1e-9)


def test_severity_with_a_stick_phase_and_undefined_mean():
    t = _time(20.0, 1e-3)
    omega = np.maximum(OMEGA0 * (1.0 + 1.5 * np.sin(2 * np.pi * 0.5 * t)), 0.0)
    assert severity(omega) == pytest.approx(omega.max() / (2 * omega.mean()), rel=1e-12)
    assert math.isnan(severity(np.full(10, -1.0)))
    assert math.isnan(severity(np.zeros(10)))


def test_sliding_severity_nan_until_full_then_matches_brute_force():
    dt, window = 1e-2, 20.0
    t = _time(100.0, dt)
    rng = np.random.default_rng(7)
    omega = OMEGA0 * (1 + 0.3 * np.sin(2 * np.pi * 0.45 * t)) + rng.normal(0, 0.5, t.size)
    ssi = sliding_severity(t, omega, window)
    m = int(round(window / dt)) + 1  # samples in [t_i - window, t_i]
    assert ssi.shape == t.shape
    assert np.all(np.isnan(ssi[:m - 1]))
    assert np.all(np.isfinite(ssi[m - 1:]))
    for i in (m - 1, m, 4321, t.size - 1):
        seg = omega[i - m + 1:i + 1]
        assert ssi[i] == pytest.approx((seg.max() - seg.min()) / (2 * seg.mean()), rel=1e-10)


def test_sliding_severity_of_a_sinusoid_and_a_too_long_window():
    t = _time(60.0, 1e-3)
    omega = OMEGA0 * (1.0 + 0.25 * np.sin(2 * np.pi * 0.5 * t))
    ssi = sliding_severity(t, omega, 20.0)
    # Each full window holds ten periods plus one sample: the mean is OMEGA0 to O(dt / 20 s).
    assert np.nanmax(np.abs(ssi - 0.25)) < 1e-4
    assert np.all(np.isnan(sliding_severity(t, omega, 100.0)))


def test_sliding_severity_is_linear_time():
    t = _time(200.0, 1e-4)  # 2e6 samples, window of 2e5 samples: O(n m) would take hours
    omega = OMEGA0 * (1.0 + 0.2 * np.sin(2 * np.pi * 0.45 * t))
    start = time.perf_counter()
    sliding_severity(t, omega, 20.0)
    assert time.perf_counter() - start < 5.0


# --- regimes ---------------------------------------------------------------------------------

def test_stick_fraction_of_a_clipped_sine():
    mean, amp, stick = 10.0, 1.5, 0.5
    t = _time(10.0, 1e-4)  # ten whole periods of 1 Hz, 1e4 samples each
    omega = np.maximum(mean * (1.0 + amp * np.sin(2 * np.pi * t)), 0.0)
    frac = regime_fractions(t, omega, np.full(t.size, W0), omega_stick=stick, W0=W0, bounce_W=0.01)
    expected = _arcsine_fraction((stick / mean - 1.0) / amp)  # 0.2818
    # Counting samples misplaces at most two per period at the crossings: 2e-4.
    assert frac.stick == pytest.approx(expected, abs=3e-4)
    assert frac.backward == 0.0
    assert frac.bounce == 0.0


def test_backward_and_stick_fractions_of_an_unclipped_sine():
    mean, amp, stick = 10.0, 2.0, 0.5
    t = _time(10.0, 1e-4)
    omega = mean * (1.0 + amp * np.sin(2 * np.pi * t))
    frac = regime_fractions(t, omega, np.full(t.size, W0), omega_stick=stick, W0=W0, bounce_W=0.01)
    backward = _arcsine_fraction((-stick / mean - 1.0) / amp)           # 0.1584
    stuck = _arcsine_fraction((stick / mean - 1.0) / amp) - backward     # 0.0159
    assert frac.backward == pytest.approx(backward, abs=3e-4)
    assert frac.stick == pytest.approx(stuck, abs=3e-4)


def test_bounce_fraction_of_a_clipped_weight():
    t = _time(10.0, 1e-4)
    weight = np.maximum(W0 * (1.0 + 1.4 * np.sin(2 * np.pi * t)), 0.0)
    frac = regime_fractions(t, np.full(t.size, OMEGA0), weight, omega_stick=0.5, W0=W0,
                            bounce_W=0.01)
    assert frac.bounce == pytest.approx(_arcsine_fraction((0.01 - 1.0) / 1.4), abs=3e-4)
    assert frac.stick == frac.backward == 0.0


# --- mechanical specific energy --------------------------------------------------------------

def test_mse_of_constant_signals_is_teales_formula():
    n, W, T, omega, rop = 100, 172.0e3, 1.6e3, OMEGA0, 9.18e-3
    area = math.pi * A_BIT ** 2
    mse = mechanical_specific_energy(np.full(n, W), np.full(n, T), np.full(n, omega),
                                     np.full(n, rop), A_BIT)
    assert mse == pytest.approx(W / area + T * omega / (area * rop), rel=1e-12)


def test_mse_averages_rotary_power_and_is_nan_without_penetration():
    t = _time(10.0, 1e-3)  # ten whole periods of 1 Hz
    s = np.sin(2 * np.pi * t)
    W, T, omega, rop = 1.5e5, 1.6e3, 12.0, 8e-3
    area = math.pi * A_BIT ** 2
    # Torque and speed in phase: mean(T omega) = T omega (1 + 1/2), not mean(T) mean(omega).
    mse = mechanical_specific_energy(np.full(t.size, W), T * (1 + s), omega * (1 + s),
                                     rop * (1 + 0.5 * s), A_BIT)
    assert mse == pytest.approx(W / area + 1.5 * T * omega / (area * rop), rel=1e-9)
    ones = np.ones(t.size)
    assert math.isnan(mechanical_specific_energy(ones, ones, ones, 0 * ones, A_BIT))
    assert math.isnan(mechanical_specific_energy(ones, ones, ones, -ones, A_BIT))


# --- summarize -------------------------------------------------------------------------------

def _signals(t, amp=0.3):
    omega = OMEGA0 * (1.0 + amp * np.sin(2 * np.pi * 0.4534 * t))
    return {'omega': omega, 'T': np.full(t.size, 1.6e3), 'W': np.full(t.size, W0),
            'v': np.full(t.size, 9.18e-3), 'd': np.full(t.size, 1.0e-3),
            'extra': np.zeros(t.size)}


_KW = dict(omega_nominal=OMEGA0, W0=W0, a=A_BIT, omega_stick=0.5, bounce_W=0.01)


def test_summarize_on_a_synthetic_run():
    t = _time(200.0, 1e-3)
    m = summarize(t, _signals(t), **_KW, settle_time=50.0, severity_window=20.0)
    assert isinstance(m, RunMetrics)
    assert m.window == (pytest.approx(50.001), pytest.approx(199.999))
    assert abs(m.dominant_frequency_hz - 0.4534) <= m.frequency_resolution_hz / 10
    assert m.frequency_resolution_hz == pytest.approx(1 / 149.999, rel=1e-3)
    # Not whole periods in the window: the mean and extremes carry O(amp / periods) error.
    assert m.severity == pytest.approx(0.3, rel=5e-3)
    assert m.severity_sliding_mean == pytest.approx(0.3, rel=5e-3)
    assert m.omega_mean == pytest.approx(OMEGA0, rel=1e-3)
    assert m.omega_max == pytest.approx(1.3 * OMEGA0, rel=1e-6)
    assert m.omega_min == pytest.approx(0.7 * OMEGA0, rel=1e-6)
    assert m.stick_fraction == m.backward_fraction == m.bounce_fraction == 0.0
    assert m.rop_mean == pytest.approx(9.18e-3, rel=1e-12)
    area = math.pi * A_BIT ** 2
    expected_mse = W0 / area + 1.6e3 * m.omega_mean / (area * 9.18e-3)
    assert m.mse_mean == pytest.approx(expected_mse, rel=1e-12)
    assert (m.T_mean, m.W_mean) == (pytest.approx(1.6e3), pytest.approx(W0))
    assert m.d_mean == pytest.approx(1.0e-3)
    d = m.as_dict()
    assert d['window'] == m.window and d['mse_mean'] == m.mse_mean
    assert all(isinstance(v, float) for k, v in d.items() if k != 'window')
    text = m.format()
    for needle in ('Hz', 'rad/s', 'm/s', 'm/h', 'MPa', 'kN m', 'mm', '%', '33.048'):
        assert needle in text  # 33.048 m/h = 9.18e-3 m/s
    lines = text.splitlines()
    assert len({len(line.rstrip().rsplit('  ', 1)[0]) for line in lines}) == 1  # values aligned


def test_summarize_short_run_uses_second_half_and_flags_undefined_severity():
    t = _time(40.0, 1e-3)  # shorter than settle_time + half: the second half, 20 .. 40 s
    sig = _signals(t)
    sig['omega'] = sig['omega'] - 2 * OMEGA0  # mean < 0: severity undefined
    sig['v'] = np.zeros(t.size)
    m = summarize(t, sig, **_KW, settle_time=50.0, severity_window=30.0)
    assert m.window == (pytest.approx(20.0), pytest.approx(39.999))
    assert math.isnan(m.severity)
    assert math.isnan(m.severity_sliding_mean)  # the 30 s window never fills in 20 s
    assert math.isnan(m.mse_mean)
    assert m.backward_fraction == 1.0
    assert 'undefined (mean omega <= 0)' in m.format()


# --- bad inputs ------------------------------------------------------------------------------

T_OK = _time(10.0, 1e-2)
X_OK = np.ones(T_OK.size)


@pytest.mark.parametrize('call, match', [
    (lambda: spectrum(T_OK, X_OK[:-1]), 'lengths must match'),
    (lambda: spectrum(np.delete(T_OK, 500), X_OK[:-1]), 'not uniformly sampled'),
    (lambda: spectrum(T_OK[::-1], X_OK), 'not strictly increasing'),
    (lambda: spectrum(T_OK[:5], X_OK[:5]), 'at least 8'),
    (lambda: spectrum(T_OK, np.where(T_OK > 3.0, np.nan, 1.0)), r'non-finite.*t = 3\.01 s'),
    (lambda: spectrum(T_OK, np.ones((2, T_OK.size))), '1-D'),
    (lambda: spectrum(T_OK, ['a'] * T_OK.size), 'float64'),
    (lambda: dominant_frequency(T_OK, X_OK, f_min=1e3), 'Nyquist'),
    (lambda: sliding_severity(T_OK, X_OK, window=0.0), 'window'),
    (lambda: severity(np.array([1.0, np.inf])), 'non-finite'),
    (lambda: severity(np.array([])), 'empty'),
    (lambda: regime_fractions(T_OK, X_OK, X_OK, omega_stick=-1.0, W0=W0, bounce_W=0.01),
     'omega_stick'),
    (lambda: regime_fractions(T_OK, X_OK, X_OK, omega_stick=0.5, W0=W0, bounce_W=1.0),
     'bounce_W'),
    (lambda: mechanical_specific_energy(X_OK, X_OK, X_OK, X_OK, a=0.0), r'a: 0\.0 is invalid'),
    (lambda: mechanical_specific_energy(X_OK, X_OK[:3], X_OK, X_OK, a=A_BIT), 'T: has 3'),
    (lambda: summarize(T_OK, {'omega': X_OK, 'T': X_OK}, **_KW), 'missing W, v, d'),
    (lambda: summarize(T_OK, _signals(T_OK), **{**_KW, 'omega_nominal': math.nan}),
     'omega_nominal'),
])
def test_bad_inputs_raise_analysis_error(call, match):
    with pytest.raises(AnalysisError, match=match) as info:
        call()
    assert isinstance(info.value, ValueError) and isinstance(info.value, DrillTwinError)
