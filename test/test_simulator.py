"""The stepping core: the nominal fixed point and its instability, alpha -> 0, the paper scenario,
and the stepping API (step equals run, commands, non-finite states), for M1 and for M2 by both
torsion schemes (characteristics, the default, and elements)."""
import math

import numpy as np
import pytest

from drill_twin.pipeline.batch import run_batch
from drill_twin.errors import ConfigError, ModelError
from drill_twin.model.schemes.characteristics import WaveRun
from drill_twin.model.modal import natural_frequencies
from drill_twin.model.params import load_params
from drill_twin.model.signals import COLUMNS, column
from drill_twin.model.simulator import Command, Simulator
from drill_twin.model.stability import axial_chatter_root, measured_growth_rate

PAPER = load_params()
MODELS = ('M1', 'M2', 'M2e')   # M2e: M2 by elements
CASES = [(model, scheme) for model in MODELS for scheme in ('characteristic', 'upwind')]


def params(model, scheme='characteristic', **extra):
    """The paper's parameters for `model` (M1, M2 by characteristics, or M2e: M2 by elements)."""
    torsion = 'elements' if model == 'M2e' else 'characteristics'
    return PAPER.replace(model=model[:2], cutting_scheme=scheme, torsion_scheme=torsion, **extra)


@pytest.mark.parametrize('model, scheme', CASES)
def test_nominal_state_is_a_fixed_point(model, scheme):
    p = params(model, scheme)
    sim = Simulator(p, start='nominal')
    r = sim.rates()
    mass = sim.node_inertia
    # every second time derivative vanishes to round-off, relative to the forces that balance
    assert np.max(np.abs(r['omega_dot'] * mass)) < 1e-13 * p.derived.T0
    assert abs(r['v_dot'] * p.M) < 1e-13 * p.W0
    assert abs(r['d_dot']) < 1e-12 * p.derived.V0


@pytest.mark.parametrize('model, scheme', CASES)
def test_run_from_nominal_stays_there_for_one_second(model, scheme):
    p = params(model, scheme)
    traj = Simulator(p, start='nominal').run(1.0, 1e-3)
    d = p.derived
    for name, nominal in (('omega', p.Omega0), ('v', d.V0), ('d', d.d0), ('T', d.T0), ('W', p.W0),
                          ('theta_dot', p.Omega0)):
        assert np.max(np.abs(traj[name] / nominal - 1)) < 1e-6, name
    np.testing.assert_allclose(traj['U'], d.V0 * traj.t, rtol=1e-6)


def test_axial_chatter_root_is_the_known_delay_root():
    s = axial_chatter_root(PAPER)
    K, tau = PAPER.eps1 * PAPER.zeta * PAPER.a * PAPER.nb, PAPER.derived.t_n0
    assert abs(PAPER.M * s * s + K * (1 - np.exp(-s * tau))) < 1e-6 * K
    assert s.real > 0                    # the nominal state is linearly unstable


def _zeros_inside(f, re0, re1, im0, im1, n=4000):
    """Count the zeros of f in a rectangle by the argument principle (winding of f round it)."""
    t = np.linspace(0.0, 1.0, n, endpoint=False)
    edge = np.concatenate([re0 + (re1 - re0) * t + 1j * im0, re1 + 1j * (im0 + (im1 - im0) * t),
                           re1 - (re1 - re0) * t + 1j * im1, re0 + 1j * (im1 - (im1 - im0) * t)])
    values = f(np.append(edge, edge[0]))
    return int(round(np.sum(np.angle(values[1:] / values[:-1])) / (2 * np.pi)))


@pytest.mark.parametrize('omega0', [2.0, 14.42, 25.0, 39.5, 60.0])
def test_axial_chatter_root_is_the_rightmost_root_at_every_speed(omega0):
    p = PAPER.replace(Omega0=omega0)
    M, K, tau = p.M, p.eps1 * p.zeta * p.a * p.nb, p.derived.t_n0
    f = lambda z: M * z * z + K * (1 - np.exp(-z * tau))  # noqa: E731
    s = axial_chatter_root(p)
    assert abs(f(s)) < 1e-9 * K and s.imag > 0
    # no root right of it in the upper half plane (a root with Re >= 0 has |s| <= sqrt(2 K / M))
    w0 = np.sqrt(K / M)
    assert _zeros_inside(f, s.real + 0.05 * w0, 2 * w0, 1e-3 * w0, 2 * w0) == 0
    assert _zeros_inside(f, s.real - 0.05 * w0, s.real + 0.05 * w0, s.imag - 0.05 * w0,
                         s.imag + 0.05 * w0) == 1   # and the winding count does see a root
    # slow drilling: unstable (the chatter that selects M2's mode); fast: the delay damps it
    assert (s.real > 0) == (omega0 < 29.0)   # the rate crosses 0 at 28.99 rad/s (nb = 4)


@pytest.mark.parametrize('model', MODELS)
def test_tiny_perturbation_of_nominal_grows_at_the_chatter_rate(model):
    p = params(model)
    traj = Simulator(p, start='nominal', perturbation=1e-9).run(4.0, 1e-3)
    rate = measured_growth_rate(traj.t, traj['v'] / p.derived.V0 - 1)
    expected = axial_chatter_root(p).real
    if model == 'M1':
        # M1's torsion (0.32 Hz) is far below the 6.8 Hz axial chatter: the axial root rules.
        assert rate == pytest.approx(expected, rel=0.1)
    else:
        # M2's fifth and sixth torsional modes (6.1, 7.4 Hz) couple to it and speed it up: the
        # coupled delay root is 9.243 /s (test_characteristics), the elements at N1 = 64 9.2 /s.
        assert expected < rate < 2 * expected
        assert rate == pytest.approx(9.243, rel=0.02)


def statistics(result):
    m = result.metrics
    return np.array([m.dominant_frequency_hz, m.omega_max, m.stick_fraction])


def test_m2_tends_to_m1_with_series_stiffness_as_alpha_tends_to_zero():
    m2 = run_batch(params('M2', alpha=0.01), 100.0)
    m1 = run_batch(params('M1', M1_stiffness='series'), 100.0)
    np.testing.assert_allclose(statistics(m2), statistics(m1), rtol=0.02)


@pytest.fixture(scope='module')
def paper_runs():
    return {model: run_batch(params(model), 100.0) for model in MODELS}


def test_paper_scenario_reaches_stick_slip(paper_runs):
    for result in paper_runs.values():
        m = result.metrics
        assert m.stick_fraction > 0.1 and m.severity > 0.8 and m.omega_min < PAPER.omega_stick


def test_m1_stick_slip_is_slower_than_its_natural_frequency(paper_runs):
    f_dom = paper_runs['M1'].metrics.dominant_frequency_hz
    f_nat = natural_frequencies(params('M1'))[0]
    assert 0.8 * f_nat < f_dom < f_nat   # a period is a slip near the natural period plus a stick


@pytest.mark.parametrize('model', ['M2', 'M2e'])
def test_m2_dominant_frequency_is_among_the_higher_modes(paper_runs, model):
    f_dom = paper_runs[model].metrics.dominant_frequency_hz
    assert f_dom > 4.0
    modes = natural_frequencies(params(model), 7)
    assert np.min(np.abs(modes - f_dom)) < 0.1 * f_dom   # close to a torsional mode (the 5th here)


def test_both_m2_torsion_schemes_stick_and_slip_alike():
    # A chaotic system with two coexisting limit cycles on the paper's string: stick-slip on the
    # fifth mode (6.1 Hz) and, for ~4 % of starts (2-3 of 60 perturbed runs with either bit
    # solver), on the fourth (4.7 Hz). So compare ensembles by their medians, not single runs:
    # 5 perturbed runs of each scheme (an unlucky single run is one of five, not the answer).
    def medians(model):
        runs = [run_batch(params(model), 100.0, perturbation=1e-6 * (i + 1)).metrics
                for i in range(5)]
        return {k: float(np.median([getattr(m, k) for m in runs]))
                for k in ('dominant_frequency_hz', 'omega_mean', 'stick_fraction')}
    a, b = medians('M2'), medians('M2e')
    assert a['dominant_frequency_hz'] == pytest.approx(b['dominant_frequency_hz'], rel=0.01)
    assert a['omega_mean'] == pytest.approx(b['omega_mean'], rel=0.01)
    assert a['stick_fraction'] == pytest.approx(b['stick_fraction'], rel=0.25)


@pytest.mark.parametrize('model', MODELS)
def test_step_is_the_same_physics_as_run(model):
    p = params(model)
    sim = Simulator(p)
    batch = sim.run(2.0, 0.01)
    sim.reset()
    stepped = np.array([sim.step(0.01).omega for _ in range(200)])
    np.testing.assert_array_equal(stepped, batch['omega'])


def test_characteristics_step_reports_the_time_asked_from_the_grid_around_it():
    sim = Simulator(params('M2'))
    dt = sim.max_step
    assert sim.fixed_step and dt == pytest.approx(200.0 / 64 / math.sqrt(PAPER.G / PAPER.rho))
    grid = WaveRun(params('M2')).run(10.1, out_every=1)   # every grid state, past 10 s
    grid_t, grid_col = grid[:, 0], {name: grid[:, column(name)] for name in COLUMNS}
    states = [sim.step(0.01) for _ in range(1000)]
    t = np.array([s.t for s in states])
    np.testing.assert_allclose(t, 0.01 * np.arange(1, 1001), rtol=0, atol=1e-12)   # uniform
    assert 0.0 <= sim.model_time - t[-1] < dt                   # the grid is at most a step ahead
    # the outputs are the grid states interpolated linearly to the time asked
    for name in ('omega', 'v', 'T', 'phi'):
        np.testing.assert_allclose([getattr(s, name) for s in states],
                                   np.interp(t, grid_t, grid_col[name]), rtol=1e-12, atol=1e-9)
    traj = sim.run(1.0, 1e-3)                      # samples at the times asked, too
    np.testing.assert_allclose(traj.t, 10.0 + 1e-3 * np.arange(1, 1001), rtol=0, atol=1e-9)
    assert traj.t.size == 1000


def test_top_drive_command_sets_the_mean_bit_speed():
    p = params('M1', M1_stiffness='series', W0=140e3)   # shallow cut: smooth drilling
    sim = Simulator(p, start='nominal')
    sim.set_command(top_drive_speed=10.0)
    traj = sim.run(40.0, 1e-3)
    late = traj.t > 20.0
    assert np.mean(traj['omega'][late]) == pytest.approx(10.0, rel=0.02)
    assert np.all(traj['theta_dot'] == 10.0)


def test_bad_commands_and_durations_are_rejected():
    sim = Simulator(params('M1'))
    for bad in (math.nan, math.inf, 1e305, -61.0):
        with pytest.raises(ConfigError, match='top_drive_speed'):
            sim.set_command(top_drive_speed=bad)
    for bad in (-1.0, math.nan, 2e6):
        with pytest.raises(ConfigError, match='W0'):
            sim.set_command(W0=bad)
    assert sim.command == Command(PAPER.Omega0, PAPER.W0)   # refused commands change nothing
    with pytest.raises(ConfigError, match='duration'):
        sim.step(-1.0)
    with pytest.raises(ConfigError, match='start'):
        Simulator(params('M1'), start='somewhere')


def test_a_step_too_long_for_the_cutting_ends_the_run_saying_when():
    # 16 blades (a sector of 0.39 rad) at 50 rad/s with the largest step allowed, 10 ms: the bit
    # turns 0.5 rad per step
    sim = Simulator(params('M1', dt=0.01, nb=16, W0=600e3, Omega0=50.0))
    with pytest.raises(ModelError, match=r'stopped at t = 0\.010000 s: omega = .* blade sector'):
        sim.run(5.0, 0.01)


@pytest.mark.parametrize('model', ['M2', 'M2e'])
def test_a_state_that_stops_being_finite_ends_the_run_saying_when(model):
    sim = Simulator(params(model))
    sim.step(0.1)
    # no public input can do this: the commands and parameters are checked
    if sim.fixed_step:
        sim.scheme.state.down_c[:] = math.nan
    else:
        sim.scheme.om[5] = math.nan
    with pytest.raises(ModelError, match=r'stopped at t = 0\.1\d+ s: omega is no longer finite'):
        sim.run(1.0)


@pytest.mark.parametrize('model', MODELS)
def test_off_bottom_the_string_rings_at_its_natural_frequencies(model):
    """W0 = 0 lifts the bit off the rock (W = T = 0): the pre-twisted string then vibrates freely,
    and the time-domain kernel must ring at the frequencies of the linearised chain (modal)."""
    from drill_twin.analysis.metrics import dominant_frequency, spectrum

    p = params(model)
    sim = Simulator(p, start='nominal')
    sim.set_command(W0=0.0)
    traj = sim.run(120.0, 1e-3)
    late = traj.t > 5.0
    assert np.all(traj['W'][late] == 0.0) and np.all(traj['T'][late] == 0.0)
    modes = natural_frequencies(p, 5)
    f1 = dominant_frequency(traj.t, traj['omega'], t_start=10.0).frequency
    assert f1 == pytest.approx(modes[0], rel=2e-3)   # refined peak of a 110 s window: ~1e-4
    if model != 'M1':   # the higher modes show as spectral peaks, each within a bin of its mode
        s = spectrum(traj.t, traj['omega'], t_start=10.0)
        for f in modes[1:]:
            band = np.abs(s.freq - f) < 0.05 * f
            assert abs(s.freq[band][np.argmax(s.amplitude[band])] - f) <= 1.5 * s.resolution


def test_a_bit_pushed_into_the_rock_without_cutting_ends_the_run_with_a_named_error():
    """W0 = 260 kN at 4 rad/s: the stuck bit bears more than its wearflats carry at standstill and
    the law offers no cutting resistance, so it sinks without bound (found by a W0 x Omega0
    sweep). The run ends with a ModelError instead of reporting an absurd ROP."""
    sim = Simulator(params('M1', W0=260e3, Omega0=4.0))
    with pytest.raises(ModelError, match='below the rock its blades meet, deeper than any cutter'):
        sim.run(20.0, 0.01)
