"""The simulator's windowed stick-slip metrics (analysis.window.MetricsWindow), without ROS.

They must equal the analysis functions on the same samples (one definition of SSI and of the
regimes), fill before they publish, restart after a reset and never give a non-finite value.
"""
import math
from dataclasses import replace

import numpy as np
import pytest

from drill_twin.analysis.metrics import regime_fractions, sliding_severity
from drill_twin.analysis.window import MetricsWindow
from drill_twin.interface.messages import metrics_messages
from drill_twin.interface.topics import METRICS_TOPICS
from drill_twin.model.params import load_params
from drill_twin.model.signals import BitState
from drill_twin.model.simulator import Simulator

WINDOW, PERIOD, DT = 2.0, 0.5, 0.01   # [s]


@pytest.fixture(scope='module')
def trajectory():
    """12 s of M1 from the paper start: stick-slip within the first seconds."""
    return Simulator(load_params(overrides={'model': 'M1'})).run(12.0, DT)


def _states(traj):
    for row in traj.data:
        yield BitState(*(float(x) for x in row))


def test_window_equals_the_analysis_functions(trajectory):
    window = MetricsWindow.of(trajectory.params.replace(severity_window=WINDOW), PERIOD)
    got = [m for m in map(window.push, _states(trajectory)) if m is not None]
    # full at t = 2.01 s (201 samples [t - 2, t]); due on the 0.5 s grid: 2.5, 3.0 ... 12.0
    np.testing.assert_allclose([m.t for m in got], np.arange(2.5, 12.01, PERIOD), atol=1e-9)
    assert {m.samples for m in got} == {201}
    t, p = trajectory.t, trajectory.params
    ssi = sliding_severity(t, trajectory['omega'], WINDOW)
    for m in got:
        k = int(np.argmin(np.abs(t - m.t)))
        sel = slice(k - 200, k + 1)
        assert m.severity == pytest.approx(ssi[k], rel=1e-12)
        regimes = regime_fractions(t[sel], trajectory['omega'][sel], trajectory['W'][sel],
                                   omega_stick=p.omega_stick, W0=p.W0, bounce_W=p.bounce_W)
        assert (m.stick_fraction, m.backward_fraction, m.bounce_fraction) == pytest.approx(
            (regimes.stick, regimes.backward, regimes.bounce), abs=1e-12)
        assert m.omega_mean == pytest.approx(trajectory['omega'][sel].mean(), rel=1e-12)
        assert m.rop_mean == pytest.approx(trajectory['v'][sel].mean(), rel=1e-12)
    assert max(m.stick_fraction for m in got) > 0.1   # the run does stick: a real check
    msgs = metrics_messages(got[-1])
    assert [topic for topic, _ in msgs] == list(METRICS_TOPICS)
    assert msgs[0][1].data == got[-1].severity


def test_reset_restarts_the_window_and_an_undefined_severity_is_not_published(trajectory):
    states = list(_states(trajectory))[:400]   # 0.01 .. 4.00 s
    window = MetricsWindow.of(trajectory.params.replace(severity_window=WINDOW), PERIOD)
    first = [m for m in map(window.push, states) if m is not None]
    assert len(first) == 4   # 2.5, 3.0, 3.5, 4.0
    # time goes back (a reset): nothing until the new window is full again
    again = [m for m in map(window.push, states[:250]) if m is not None]
    assert [round(m.t, 6) for m in again] == [2.5]
    assert again[0] == first[0]
    # a bit at rest or turning backward on average: SSI undefined, so it is not published; the
    # other metrics are (a bit stuck for a whole window is what the stick fraction is for)
    still = [replace(s, omega=-abs(s.omega) - 1.0) for s in states]
    window.clear()
    held = [m for m in map(window.push, still) if m is not None]
    assert len(held) == 4 and all(math.isnan(m.severity) for m in held)
    assert all(m.backward_fraction == 1.0 and m.omega_mean < 0.0 for m in held)
    assert [topic for topic, _ in metrics_messages(held[-1])] == [
        topic for topic, (field, _) in METRICS_TOPICS.items() if field != 'severity']
    assert math.isnan(sliding_severity(trajectory.t[:400], [s.omega for s in still], WINDOW)[-1])
