"""The marching hindcast of a real well (estimation.well_march) against the twin's own well.

The march reads the twin's node relations sideways, so where it is defined it is the twin's bit
to round-off; where a stuck point hides the bit it must say so (NaN, `hidden`), never a number.
"""
import numpy as np
import pytest

from drill_twin.estimation.estimator import EstimatorConfig, estimate
from drill_twin.estimation.hindcast import hindcast
from drill_twin.estimation.stream import SurfaceStream
from drill_twin.estimation.streaming import StreamEstimator
from drill_twin.estimation.well_march import march_hindcast, well_grid
from drill_twin.model.params import load_params, read_yaml
from drill_twin.model.simulator import Simulator

WELL_B = 'config/well_b.yaml'


def _well_b(**well):
    raw = read_yaml(WELL_B, 'config')
    top = {k: well.pop(k) for k in list(well) if k in ('top_drive',)}
    raw['well'].update(well)
    raw.update(top)
    return load_params(overrides=raw)


def _lossless_three_sections():
    # the paper's bit on bottom under three sections of different impedance, no losses
    return load_params(overrides={'well': {
        'md': 2000.0, 'survey': [[0.0, 0.0], [2000.0, 45.0]],
        'sections': [{'name': 'BHA', 'length': 200.0, 'OD': 0.2, 'ID': 0.07, 'G': 79.6e9,
                      'rho': 8000.0},
                     {'name': 'HWDP', 'length': 300.0, 'OD': 0.14, 'ID': 0.08, 'G': 79.6e9,
                      'rho': 8000.0},
                     {'name': 'pipe', 'length': 1500.0, 'OD': 0.127, 'ID': 0.108, 'G': 79.6e9,
                      'rho': 8000.0}],
        'c_v': 0.0, 'mu_s': 0.0, 'bit': 'on_bottom', 'start': 'paper'}})


def test_lossless_three_section_well_equals_the_twin_to_round_off():
    p = _lossless_three_sections()
    g = well_grid(p)
    assert len(g.cells) == 3 and len(set(g.Z_down[:-1])) == 3
    truth = Simulator(p).run(4.0, g.dt)
    h = march_hindcast(truth.t, truth['theta_dot'], truth['surface_torque'], p)
    ok = np.isfinite(h['omega'])
    N = g.n
    # defined from the travel time on (no friction: nothing waits for a second step)
    assert np.flatnonzero(ok)[0] == N and ok[N:truth.t.size - N].all()
    np.testing.assert_allclose(h['t'][ok], truth.t[ok], rtol=0, atol=1e-9)
    assert np.abs(truth['omega']).max() > 1.5 * p.Omega0           # it stick-slips
    assert np.abs(h['omega'][ok] - truth['omega'][ok]).max() < 1e-9 * p.Omega0
    assert np.abs(h['T'][ok] - truth['T'][ok])[2:].max() < 1e-8 * p.derived.T0


def test_paper_string_written_as_a_well_equals_the_two_section_hindcast():
    p = load_params(overrides={'torsion_scheme': 'well'})
    g = well_grid(p)
    truth = Simulator(p).run(3.0, g.dt)
    h = march_hindcast(truth.t, truth['theta_dot'], truth['surface_torque'], p)
    _, two = hindcast(truth.t, truth['theta_dot'], truth['surface_torque'], load_params())
    assert two.first == g.n
    m = two.omega.size
    np.testing.assert_allclose(h['omega'][g.n:g.n + m], two.omega, rtol=0,
                               atol=1e-9 * p.Omega0)
    np.testing.assert_allclose(h['T'][g.n:g.n + m][2:], two.T[2:], rtol=0,
                               atol=1e-8 * p.derived.T0)


@pytest.mark.parametrize('case', ['own PI', 'ideal drive, speed step'])
def test_well_b_turning_with_damping_and_dynamic_friction_equals_the_twin(case):
    # Well B from 'nominal' (every node at Omega0 > omega_th): damping at every node, dynamic
    # friction over the inclined 2000 m, the set-point's drive or a step of the imposed speed
    if case == 'own PI':
        drive = read_yaml(WELL_B, 'config')['well']['drive']
        p = _well_b(start='nominal', drive={**drive, 'lag': 0.0})
    else:
        p = _well_b(start='nominal', top_drive='ideal')
    g = well_grid(p)
    assert (g.F_s > 0).sum() > 800 and (g.D > 0).all()
    sim = Simulator(p)
    first = sim.run(2.0, g.dt)
    if case != 'own PI':
        sim.set_command(top_drive_speed=1.5 * p.Omega0)
    rest = sim.run(4.0, g.dt)
    t = np.concatenate((first.t, rest.t))
    w = np.concatenate((first['theta_dot'], rest['theta_dot']))
    s = np.concatenate((first['surface_torque'], rest['surface_torque']))
    om = np.concatenate((first['omega'], rest['omega']))
    assert om.min() > 0.9 * p.Omega0 and np.ptp(om) > 0.05 * p.Omega0   # it moves, never slow
    h = march_hindcast(t, w, s, p)
    n = min(h['t'].size, t.size)
    ok = np.isfinite(h['omega'][:n])
    assert not h['hidden'].any()
    # valid from N steps plus one per node with friction (its limit needs the step before)
    assert np.flatnonzero(ok)[0] == g.n + int((g.F_s[1:-1] > 0).sum())
    assert ok[np.flatnonzero(ok)[0]:n - g.n].all()
    assert np.abs(h['omega'][:n][ok] - om[:n][ok]).max() < 1e-9 * p.Omega0
    # off bottom the bit-rock torque is zero: the bit node's balance leaves round-off (from its
    # second step: its friction limit needs the speed before)
    assert np.abs(h['T'][:n][ok][1:]).max() < 1e-4


def test_well_b_start_up_valid_where_nothing_above_sticks_and_flagged_elsewhere():
    p = load_params(WELL_B)
    g = well_grid(p)
    truth = Simulator(p).run(12.0, g.dt)
    om = truth['omega']
    h = march_hindcast(truth.t, truth['theta_dot'], truth['surface_torque'], p)
    n = min(h['t'].size, om.size)
    ok = np.isfinite(h['omega'][:n])
    hidden = h['hidden'][:n]
    # every sample is either exact, hidden by a stuck point, or in the start-up / at the end
    assert not (ok & hidden).any()
    assert (ok | hidden)[2 * g.n:n - g.n].all()
    # the bit is seen during the first slip (it breaks free at about 7.9 s) and nowhere it sits
    # behind a stuck point: 9.7 - 10.2 s here
    seen = truth.t[:n][ok]
    assert 0.3 < seen.max() - seen.min() < 1.0 and 9.0 < seen.min() < 10.5
    assert np.abs(h['omega'][:n][ok] - om[:n][ok]).max() < 1e-8 * p.Omega0
    assert om[:n][ok].max() > p.Omega0        # the slip itself, not a quiet stretch
    # the truth's stuck bit (the string held from rest) is never given as a number
    assert hidden[:n][om[:n] == 0.0].size and not ok[om[:n] == 0.0].any()
    # from a rig's 100 Hz samples: the same windows, within the interpolation's error
    ts = np.arange(0.0, 12.0, 0.01)
    w100 = np.interp(ts, truth.t, truth['theta_dot'])
    s100 = np.interp(ts, truth.t, truth['surface_torque'])
    h100 = march_hindcast(ts, w100, s100, p, tol=0.01 * p.Omega0)
    ok100 = np.isfinite(h100['omega'])
    err = h100['omega'][ok100] - np.interp(h100['t'][ok100], truth.t, om)
    assert ok100.mean() == pytest.approx(ok.mean(), abs=0.01)
    assert np.sqrt(np.mean(err ** 2)) < 0.05 * p.Omega0


def test_well_estimate_batch_equals_stream_and_is_honest():
    p = load_params(WELL_B)
    tr = Simulator(p).run(14.0, 0.01)
    stream = SurfaceStream(t=tr.t, theta_dot=tr['theta_dot'], surface_torque=tr['surface_torque'])
    cfg = EstimatorConfig()
    est = estimate(stream, p, cfg)
    assert est.lag == pytest.approx(well_grid(p).n * well_grid(p).dt)
    assert any('hidden by a stuck point' in line for line in est.notes)
    se = StreamEstimator(p, cfg)
    rows = [se.update(*x) for x in zip(tr.t, tr['theta_dot'], tr['surface_torque'])]
    for key in ('hind_omega', 'now_omega', 'now_std_omega', 'hind_T'):
        got = np.array([r[key] for r in rows])
        np.testing.assert_array_equal(np.isnan(got), np.isnan(getattr(est, key)))
        np.testing.assert_allclose(got, getattr(est, key), rtol=0, atol=1e-9, equal_nan=True)
    # the hindcast: a stuck point above the bit gives no number (most of a start-up)
    hind = np.isfinite(est.hind_omega)
    assert 0.0 < hind.mean() < 0.1
    # the nowcast (the twin replayed on the measured top speed) covers the rest after T
    # at the interpolation's error, within its std (the replay's residual to the hindcast)
    assert est.valid[est.t > est.lag + 0.02].all() and (est.regime[~est.valid] == -1).all()
    truth = np.interp(est.t[est.valid], tr.t, tr['omega'])
    err = est.now_omega[est.valid] - truth
    assert np.sqrt(np.mean(err ** 2)) < 0.05 * p.Omega0
    assert np.mean(np.abs(err) <= 2.0 * est.now_std_omega[est.valid]) > 0.95
    # the stuck bit of the start-up is read from the nowcast
    stuck = est.regime == 1
    assert stuck.mean() > 0.3 and (np.abs(truth[stuck[est.valid]]) < 0.5).mean() > 0.95


def _grid_rows(p, duration):
    """The twin's own output rows, one per grid step (no interpolation onto sample times)."""
    from drill_twin.model.schemes.base import TOP_INERTIA, TOP_SPEED
    from drill_twin.model.schemes.well_characteristics import WellCharacteristics
    from drill_twin.model.signals import COLUMNS, column
    scheme = WellCharacteristics(p)
    g = scheme.grid
    n = int(round(duration / g.dt))
    rows, last = np.empty((n, len(COLUMNS))), np.empty((1, len(COLUMNS)))
    mode = TOP_INERTIA if p.top_drive == 'inertia' else TOP_SPEED
    command = 0.0 if mode == TOP_INERTIA else p.Omega0
    assert scheme.advance(n, g.dt, mode, command, p.W0, rows, 1, last) == n
    return {k: rows[:, column(k)] for k in ('t', 'theta_dot', 'surface_torque', 'omega')}


@pytest.mark.parametrize('case', ['lossless three sections, bit on bottom', 'Well B start-up'])
def test_the_replay_nowcast_is_the_twin_on_its_grid(case):
    # the twin's well stepped from its start on the measured top speed: for the true model the
    # string itself (the top sends 2 omega_TD - a down whatever drives it), stuck points and all.
    # Fed the twin's own rows: its sampled table interpolates onto the sample times, 3e-12 rad/s
    # of round-off on the top speed, which a marginal stick decision turns into a different
    # stick-slip history after some seconds (0.18 rad/s at 6 s in Well B)
    p = _lossless_three_sections() if case.startswith('lossless') else load_params(WELL_B)
    g = well_grid(p)
    tr = _grid_rows(p, 4.0 if case.startswith('lossless') else 12.0)
    stream = SurfaceStream(t=tr['t'], theta_dot=tr['theta_dot'],
                           surface_torque=tr['surface_torque'])
    est = estimate(stream, p, EstimatorConfig())
    ok = est.valid
    assert ok[tr['t'] > g.n * g.dt + 1e-6].all()
    assert np.abs(est.now_omega[ok] - tr['omega'][ok]).max() < 1e-9 * p.Omega0
    if not case.startswith('lossless'):
        assert (tr['omega'][ok] == 0.0).mean() > 0.5   # through the stuck stretches


def test_the_marched_profile_is_the_twins_string():
    # Well B turning (ideal drive, a speed step): the whole string T behind the newest sample,
    # as the twin's `profile` gives it (tau at a node the mean of the cells beside it)
    from drill_twin.estimation.well_march import WellMarch
    p = _well_b(start='nominal', top_drive='ideal')
    g = well_grid(p)
    sim = Simulator(p)
    a = sim.run(1.0, g.dt)
    sim.set_command(top_drive_speed=1.5 * p.Omega0)
    b = sim.run(2.0, g.dt)
    x, om_true, tau_true = sim.profile()
    c = sim.run(1.0, g.dt)
    w = np.concatenate((a['theta_dot'], b['theta_dot'], c['theta_dot']))
    s = np.concatenate((a['surface_torque'], b['surface_torque'], c['surface_torque']))
    wm = WellMarch(p, 1e-9 * p.Omega0, profile=True)
    upto = a.t.size + b.t.size + g.n      # the profile at the end of `b`: N steps later
    wm.feed(w[:upto], s[:upto])
    step, xe, om, tau = wm.profile()
    assert step == a.t.size + b.t.size - 1
    np.testing.assert_allclose(xe, x)
    assert np.ptp(om_true) > 0.1 * p.Omega0                  # a wave on its way down
    assert np.abs(om - om_true).max() < 1e-9 * p.Omega0
    assert np.abs(tau - tau_true).max() < 1e-6 * np.abs(tau_true).max()
