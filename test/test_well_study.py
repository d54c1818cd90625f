"""The start-up statistics of a trace (pipeline.well_study.trace_statistics) on a known trace."""
import math

import numpy as np
import pytest

from drill_twin.pipeline.well_study import trace_statistics


def approx(value, rel=1e-6):
    return pytest.approx(value, rel=rel, abs=2e-3)   # the trace's step is 1 ms


def _stick_slip(period=5.0, slip=2.0, t_end=60.0, dt=1e-3, wobble=False):
    """Bit speed [rad/s]: stuck at 0, then slips of `slip` s every `period` s from 6 s."""
    t = np.arange(0.0, t_end, dt)
    phase = (t - 6.0) % period
    om = np.where((t >= 6.0) & (phase < slip), 10.0 * np.sin(math.pi * phase / slip), 0.0)
    if wobble:   # a dip below the set-point and back inside each slip: no new onset
        om = np.where((t >= 6.0) & (np.abs(phase - slip / 2) < 0.05), 3.0, om)
    return t, om


def test_period_is_the_time_between_slip_onsets_after_a_stick():
    t, om = _stick_slip()
    stats = trace_statistics(t, om, 1e3 * om, omega_th=1.5, setpoint=4.0)
    assert stats['period_s'] == approx(5.0)
    assert stats['first_motion_s'] == approx(6.0, 2e-3)
    assert stats['bit_rpm_max'] == approx(10.0 * 30 / math.pi, 1e-3)


def test_a_rise_inside_a_slip_is_not_an_onset():
    # t_stats inside a slip, before its wobble: the wobble's rise follows no stick
    t, om = _stick_slip(wobble=True)
    stats = trace_statistics(t, om, om, omega_th=1.5, setpoint=4.0, t_stats=31.5)
    assert stats['period_s'] == approx(5.0)
