"""The virtual downhole sensor (drill_twin.estimation): exactness, stick detection, bad input."""
import math

import numpy as np
import pytest

from drill_twin.estimation.estimator import EstimatorConfig, classify, estimate
from drill_twin.estimation.hindcast import hindcast, profile_at, string_grid, surface_invariants
from drill_twin.estimation.rig import RigSensors, rig_data
from drill_twin.estimation.score import score, stick_onsets
from drill_twin.estimation.stream import SurfaceStream, check_stream
from drill_twin.model.params import load_params
from drill_twin.model.simulator import Simulator


@pytest.mark.parametrize('alpha', [1.0, 0.05])
def test_hindcast_equals_the_twin_on_a_lossless_string(alpha):
    # Samples on the wave grid, no noise: the bit T = (L1 + L2) / c behind the newest sample is
    # the twin's own, to round-off (the invariants are shifted, never approximated), through
    # the paper start's transient and the stick-slip after it.
    p = load_params(overrides={'alpha': alpha})
    g = string_grid(p)
    truth = Simulator(p).run(6.0, g.dt)
    t, h = hindcast(truth.t, truth['theta_dot'], truth['surface_torque'], p)
    assert h.first == g.n_pipe + g.n_bha
    i = h.first + np.arange(h.omega.size)
    np.testing.assert_allclose(t[i], truth.t[i], rtol=0, atol=1e-12)
    assert np.abs(truth['omega'][i]).max() > 2.0 * p.Omega0          # it stick-slips
    assert np.abs(h.omega - truth['omega'][i]).max() < 1e-7 * p.Omega0
    # torque: Z_c (down - up) / 2 - I2 omega' (BDF2's derivative at alpha < 1, as the twin)
    T0 = p.derived.T0
    assert np.abs(h.T - truth['T'][i])[2:].max() < 1e-6 * T0


def test_hindcast_profile_equals_the_twins_string():
    p = load_params()
    g = string_grid(p)
    sim = Simulator(p)
    first = sim.run(3.0, g.dt)
    x, om_true, tau_true = sim.profile()
    rest = sim.run(1.0, g.dt)
    t = np.concatenate((first.t, rest.t))
    up0, down0 = surface_invariants(np.concatenate((first['theta_dot'], rest['theta_dot'])),
                                    np.concatenate((first['surface_torque'],
                                                    rest['surface_torque'])), g.Z_pipe)
    step = first.t.size - 1
    assert abs(t[step] - first.t[-1]) < 1e-12
    xe, om, tau = profile_at(np.concatenate(([up0[0]], up0)), np.concatenate(([down0[0]],
                                                                              down0)), g,
                             step + 1)
    np.testing.assert_allclose(xe, x)
    assert np.abs(om - om_true).max() < 1e-7 * p.Omega0
    assert np.abs(tau - tau_true).max() < 1e-6 * p.derived.T0


def test_classify_uses_the_twins_regimes():
    p = load_params()
    w = np.array([-1.0, -0.5, 0.0, 0.49, 0.5, 0.51, 14.0, np.nan])
    assert classify(w, p).tolist() == [2, 1, 1, 1, 1, 0, 0, -1]


def test_stick_detector_on_a_known_trajectory():
    # A square stick-slip at 1 Hz: stuck 0.3 s of each second from t = k + 0.5; the "estimate"
    # is the truth seen 0.2 s late (a hindcast's lag) with 0.1 rad/s of noise.
    t = np.arange(0.0, 30.0, 0.001)
    phase = np.mod(t, 1.0)
    truth = np.where((phase >= 0.5) & (phase < 0.8), 0.0, 20.0)
    tp = np.arange(0.0, 30.0, 0.01)
    about = tp - 0.2
    est = np.interp(about, t, truth) + 0.1 * np.random.default_rng(1).standard_normal(tp.size)
    s = score(tp, about, est, t, truth, omega_nominal=14.42, omega_stick=0.5, settle=2.0,
              window=5.0)
    onsets = stick_onsets(t, np.abs(truth) <= 0.5, 0.02)
    np.testing.assert_allclose(onsets, np.arange(0, 30) + 0.5, atol=1e-9)
    assert s.onsets == 27 and s.missed == 0   # onsets in (settle, end - 1 s)
    assert s.onset_median == pytest.approx(0.2, abs=0.011)   # the lag, to one sample
    assert s.precision > 0.97 and s.recall > 0.97            # but the edges' interpolation
    # SSI = 20 / (2 mean) = 0.714; the noise's extremes add about 3.5 sigma at each end of each
    # 5 s window: 7 x 0.1 / (2 x 14) = 0.025
    assert s.severity_error < 0.03


def test_nowcast_detects_first_mode_stick_onsets_at_once():
    # The twin as truth (M2 alpha = 0.05, first-mode stick-slip), the rig's 100 Hz without
    # noise, the true model: the nowcast flags each stick within a few samples of its onset,
    # where the hindcast cannot before T + delay.
    p = load_params(overrides={'alpha': 0.05})
    sensors = RigSensors(torque_noise=0.0, speed_quantum_rpm=0.0)
    truth, stream = rig_data(p, 25.0, sensors)
    est = estimate(stream, p, EstimatorConfig(delay=sensors.delay, members=0))
    kw = dict(omega_nominal=p.Omega0, omega_stick=p.omega_stick, settle=8.0, window=10.0)
    now = score(stream.t, stream.t, est.now_omega, truth.t, truth['omega'], **kw)
    hind = score(stream.t, est.t_hind, est.hind_omega, truth.t, truth['omega'], **kw)
    assert now.onsets >= 6 and now.missed == 0
    assert now.precision >= 0.95 and now.recall >= 0.95
    assert now.onset_median < 0.03
    assert hind.onset_median >= est.lag - 0.011
    assert now.rms_pct < 5.0 and hind.rms_pct < 1.0


def _stream(n=400, step=0.01, p=None):
    t = np.arange(1, n + 1) * step
    T0 = (p or load_params()).derived.T0
    return t, np.full(n, 14.42), np.full(n, T0)


def test_bad_input_is_one_line_each_and_invalid_there():
    p = load_params(overrides={'alpha': 0.05})
    lag2 = 2 * (string_grid(p).n_pipe + string_grid(p).n_bha) * string_grid(p).dt
    t, w, q = _stream(1200, p=p)
    w[300] = np.nan                       # a NaN
    t[500] = t[499]                       # a repeated stamp
    t[700] = t[698]                       # out of order
    t[900:] += 0.5                        # a gap of 0.5 s
    t = np.concatenate((t[:1000], t[999] + 0.02 * np.arange(1, 201)))   # rate 100 -> 50 Hz
    s = SurfaceStream(t, w, q, source='test')
    segments, notes = check_stream(s)
    assert len(notes) == 4, notes
    assert any('NaN' in n for n in notes) and any('out of order' in n for n in notes)
    assert any('gap' in n for n in notes) and any('changes from 0.0100 s to 0.0200 s' in n
                                                  for n in notes)
    est = estimate(s, p, EstimatorConfig(members=0))
    assert not est.valid[300] and est.regime[300] == -1
    # invalid for the hindcast's history after each break, valid again later
    after = (t > t[300]) & (t < t[300] + lag2 - 0.01)
    assert not est.valid[after].any()
    assert est.valid[(t > t[300] + lag2 + 0.05) & (t < t[499])].all()
    assert not est.valid[(t > t[899]) & (t < t[900] + lag2 - 0.01)].any()
    assert est.valid[t > t[1000] + lag2 + 0.1].all()
    # the constant nominal surface: the hindcast is the nominal bit where valid
    assert np.allclose(est.hind_omega[est.valid], 14.42, rtol=0, atol=1e-9)
    assert np.allclose(est.hind_T[est.valid], p.derived.T0, rtol=1e-12)


def test_too_short_or_empty_input_gives_a_note_not_a_crash():
    p = load_params()
    t, w, q = _stream(30)
    est = estimate(SurfaceStream(t, w, q, source='short'), p, EstimatorConfig(members=0))
    assert not est.valid.any()
    assert any('two-way travel time' in n for n in est.notes)
    t, w, q = _stream(10)
    w[:] = np.nan
    est = estimate(SurfaceStream(t, w, q, source='nan'), p, EstimatorConfig(members=0))
    assert not est.valid.any() and len(est.notes) >= 2


def test_ensemble_std_covers_the_nowcast_error_under_mismatch():
    p = load_params(overrides={'alpha': 0.05})
    truth_p = p.replace(eps1=p.eps1 * 1.1, W0=p.W0 * 0.95)
    sensors = RigSensors()
    truth, stream = rig_data(truth_p, 15.0, sensors)
    tn, wn = sensors.noise(p)
    est = estimate(stream, p, EstimatorConfig(delay=sensors.delay, members=4,
                                              torque_noise=tn, speed_noise=wn))
    ok = est.valid & (stream.t > 8.0)
    err = np.abs(est.now_omega[ok] - np.interp(stream.t[ok], truth.t, truth['omega']))
    assert np.all(est.now_std_omega[ok] > 0)
    assert np.mean(err <= 2 * est.now_std_omega[ok]) > 0.9
    g = string_grid(p)
    expected = 0.5 * math.hypot(wn, tn / g.Z_pipe) * math.hypot(1.0, g.Z_pipe / g.Z_bha)
    assert math.isclose(est.hind_std_omega[ok][0], expected, rel_tol=1e-12)


@pytest.mark.parametrize('alpha', [1.0, 0.05])
def test_the_estimator_sample_by_sample_equals_the_batch_one(alpha):
    from drill_twin.estimation.streaming import StreamEstimator
    p = load_params(overrides={'alpha': alpha})
    sensors = RigSensors()
    truth, stream = rig_data(p, 4.0, sensors)
    tn, wn = sensors.noise(p)
    cfg = EstimatorConfig(delay=sensors.delay, members=2, ensemble_every=3, torque_noise=tn,
                          speed_noise=wn)
    batch = estimate(stream, p, cfg)
    live = StreamEstimator(p, cfg)
    rows = [live.update(t, w, q) for t, w, q in zip(stream.t, stream.theta_dot,
                                                    stream.surface_torque)]
    assert [r['valid'] for r in rows] == batch.valid.tolist()
    for key in ('t_hind', 'hind_omega', 'hind_T', 'now_omega', 'now_T', 'now_std_omega'):
        got = np.array([r[key] for r in rows])
        np.testing.assert_allclose(got[batch.valid], getattr(batch, key)[batch.valid],
                                   rtol=1e-9, atol=1e-9 * (1.0 if 'omega' in key else 1e4))
    assert [r['regime'] for r in rows] == batch.regime.tolist()
