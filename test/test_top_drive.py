"""The top drive in the solvers, with the laws of `drill_twin.control` in the loop (batch).

Fixed point, the top reflection coefficient measured from the waves against the law's impedance,
the energy balance, saturation and anti-windup, and the stiff PI against the imposed speed of
the paper scenario. ``pytest -s`` prints every measured number.
"""
import json
import math

import numpy as np
import pytest

from drill_twin.pipeline.batch import metrics_of
from drill_twin.control import (DriveConfig, ImpedanceMatching, MotorLimits, SoftTorque,
                                SoftTorqueTuning, StiffPI, SurfaceCommand, ZTorque,
                                pipe_impedance, reflection_coefficient, string_first_mode)
from drill_twin.errors import ConfigError
from drill_twin.model import characteristics as ch
from drill_twin.model.params import load_params
from drill_twin.model.simulator import Simulator
from drill_twin.model.top_drive import ControlledRun, grid_period

PAPER = load_params()
INERTIA = PAPER.replace(top_drive='inertia')
CASES = {'M2': {}, 'M2e': {'torsion_scheme': 'elements'},
         'M1s': {'model': 'M1', 'M1_stiffness': 'series'}}


def drive_params(case, **extra):
    """The paper's parameters with the inertia drive for a case of `CASES`."""
    return INERTIA.replace(**{**CASES[case], **extra})


def make_laws(p, period, limits=None, setpoint=None, **drive_kw):
    """One of each law (SoftTorque at the published 0.2 Hz and tuned at the first mode)."""
    kw = dict(period=period, **drive_kw)
    if limits is not None:
        kw['limits'] = limits
    drive = DriveConfig.for_params(p, **kw)
    sp = p.Omega0 if setpoint is None else setpoint
    tuned = SoftTorqueTuning.at_first_mode(drive.J_TD, p.derived.k_series, p.I)
    return {'stiff_pi': StiffPI(None, drive, sp), 'soft_torque': SoftTorque(None, drive, sp),
            'soft_torque_tuned': SoftTorque(tuned, drive, sp), 'z_torque': ZTorque(None, drive, sp),
            'impedance_matching': ImpedanceMatching(None, drive, sp)}


class Step:
    """A set-point that steps from `before` to `after` [rad/s] at `t_step` [s]."""

    def __init__(self, before, after, t_step):
        self.before, self.after, self.t_step = before, after, t_step

    def reset(self):
        pass

    def update(self, t, measurement=None):
        return SurfaceCommand(self.before if t < self.t_step else self.after)


# -- the drive in the core ----------------------------------------------------------------------
@pytest.mark.parametrize('case', CASES)
def test_ideal_drive_reports_the_surface_torque_as_motor_torque(case):
    p = PAPER.replace(**CASES[case])
    traj = Simulator(p, 'paper', 1e-6).run(2.0, 1e-2)
    np.testing.assert_array_equal(traj['motor_torque'], traj['surface_torque'])
    np.testing.assert_array_equal(traj['theta_dot'], p.Omega0)


def test_motor_torque_is_refused_with_the_ideal_drive_and_clipped_to_the_limits():
    with pytest.raises(ConfigError, match='top_drive'):
        Simulator(PAPER).set_motor_torque(1e4)
    sim = Simulator(INERTIA.replace(tau_min=0.0, tau_max=20e3), 'nominal')
    assert sim.motor_torque == INERTIA.derived.T0
    assert sim.set_motor_torque(-5e3) == 0.0
    assert sim.set_motor_torque(1e6) == 20e3
    for bad in (math.nan, math.inf, None, 'x'):
        with pytest.raises(ConfigError):
            sim.set_motor_torque(bad)
    with pytest.raises(ConfigError, match='tau_max'):
        INERTIA.replace(tau_min=1e3, tau_max=1e3)


@pytest.mark.parametrize('case', CASES)
def test_a_held_torque_accelerates_the_drive_as_its_inertia_says(case):
    p = drive_params(case)
    sim = Simulator(p, 'nominal')
    sim.set_motor_torque(p.derived.T0 + 2900.0)   # 1 rad/s^2 more than the string takes
    s = sim.step(0.01)
    # over 10 ms the string torque changes little: omega_TD rises by ~1 rad/s^2 x 10 ms
    assert s.theta_dot - p.Omega0 == pytest.approx(0.01 * 2900.0 / (p.J_TD + sim._J_top - p.J_TD),
                                                   rel=0.05)
    assert s.motor_torque == p.derived.T0 + 2900.0


def test_characteristics_top_inertia_sign_holds_the_nominal_state():
    g = ch.build_grid(INERTIA)
    up = INERTIA.Omega0 - INERTIA.derived.T0 / g.Z_pipe   # the invariant of the nominal state
    omega, down = ch.top_inertia(up, INERTIA.Omega0, INERTIA.derived.T0, 2900.0, g.Z_pipe, g.dt)
    assert omega == pytest.approx(INERTIA.Omega0, rel=1e-15)
    assert g.Z_pipe * (omega - up) == pytest.approx(INERTIA.derived.T0, rel=1e-14)


# -- fixed point ---------------------------------------------------------------------------------
@pytest.mark.parametrize('case', CASES)
def test_the_nominal_state_stays_a_fixed_point_under_every_law(case):
    p = drive_params(case)
    Ts = grid_period(Simulator(p), 2e-3)
    for name, law in make_laws(p, Ts).items():
        traj = ControlledRun(Simulator(p, 'nominal'), law).run(1.0)
        d = p.derived
        worst = {k: float(np.max(np.abs(traj[k] / ref - 1))) for k, ref in
                 (('omega', p.Omega0), ('theta_dot', p.Omega0), ('motor_torque', d.T0),
                  ('surface_torque', d.T0), ('v', d.V0), ('T', d.T0))}
        print(case, name, {k: f'{v:.1e}' for k, v in worst.items()})
        # the elements' nominal state drifts from round-off at the chatter rate (test_simulator)
        assert max(worst.values()) < (1e-11 if case == 'M2' else 1e-6), (name, worst)


# -- reflection at the top ---------------------------------------------------------------------
def _laplace(t, x, s, h):
    return np.sum(x * np.exp(-s * t)) * h


@pytest.fixture(scope='module')
def off_bottom_runs():
    """200 s of M2 off bottom (the bit lifted at t = 0) under each PI-type law and the damper.

    Limits +-1 MN m keep the loop linear (Z-Torque asks ~150 kN m when T0 leaves the bit).
    """
    p = INERTIA.replace(tau_min=-1e6, tau_max=1e6)
    Ts = grid_period(Simulator(p), 1e-3)
    out = {}
    for name, law in make_laws(p, Ts, MotorLimits(-1e6, 1e6)).items():
        sim = Simulator(p, 'nominal')
        sim.set_command(W0=0.0)
        out[name] = (law, ControlledRun(sim, law).run(200.0))
    return p, Ts, out


@pytest.mark.parametrize('name', ['stiff_pi', 'soft_torque', 'soft_torque_tuned', 'z_torque',
                                  'impedance_matching'])
def test_top_reflection_measured_from_the_waves_is_the_laws_impedance(off_bottom_runs, name):
    """r = -B(s) / A(s) of the reflected and incident invariants at the first mode.

    The drive starts at its steady state and the set-point stays constant; lifting the bit at
    t = 0 releases T0 there, a step wave that rings in the string. Off bottom (W = T = 0) the
    loop is linear, so the Laplace transforms over [0, 200 s] of the perturbations of the
    incident alpha = omega_TD - tau_s / Z_p and reflected beta = omega_TD + tau_s / Z_p obey
    B = -r A exactly (torque reflection r). Evaluated at s = sigma + 2 pi i f, sigma = 0.02 /s
    (the truncated tail of the lightly damped ringing weighs e^-4 x its amplitude), f the
    first-mode peak of |A|; compared with `reflection_coefficient(law, f, Z_p, sampled=True)`.
    (A set-point step would add its own term, 2 C(s) dsp / (Z_TD + Z_p), to beta.)
    """
    p, Ts, runs = off_bottom_runs
    law, traj = runs[name]
    assert not traj.saturated.any()
    Zp, T0 = pipe_impedance(p), p.derived.T0
    w, tau = traj['theta_dot'], traj['surface_torque']
    da = w - tau / Zp - (p.Omega0 - T0 / Zp)
    db = w + tau / Zp - (p.Omega0 + T0 / Zp)
    t, sigma = traj.t, 0.02
    fs = np.linspace(0.3, 0.6, 301)
    A = [abs(_laplace(t, da, sigma + 2j * np.pi * f, Ts)) for f in fs]
    f0 = fs[int(np.argmax(A))]
    fine = np.linspace(f0 - 0.001, f0 + 0.001, 41)
    f1 = fine[int(np.argmax([abs(_laplace(t, da, sigma + 2j * np.pi * f, Ts)) for f in fine]))]
    if name == 'impedance_matching':     # the matched damper leaves no ringing: the string's mode
        f1 = string_first_mode(p)
    s = sigma + 2j * np.pi * f1
    r_meas = -_laplace(t, db, s, Ts) / _laplace(t, da, s, Ts)
    r_law = complex(reflection_coefficient(law, f1, Zp, sampled=True))
    print(f'{name}: first mode {f1:.4f} Hz, |r| measured {abs(r_meas):.4f} (arg '
          f'{np.angle(r_meas):+.4f}), formula {abs(r_law):.4f} (arg {np.angle(r_law):+.4f})')
    if name == 'impedance_matching':     # r ~ 0.05: an absolute bound
        assert abs(abs(r_meas) - abs(r_law)) < 0.01
        return
    assert abs(r_meas) == pytest.approx(abs(r_law), rel=0.02)
    assert abs(np.angle(r_meas) - np.angle(r_law)) < 0.02


# -- energy -------------------------------------------------------------------------------------
@pytest.mark.parametrize('case', CASES)
def test_motor_work_is_the_energy_change_plus_the_work_at_the_bit(case):
    """Over 20 s of stick-slip from the paper start under the stiff PI, within 1e-3.

    Torsion: int tau_m omega_TD dt = d(E_TD + E_string) + int T omega_b dt; axial:
    int W0 v dt = d(M v^2 / 2) + int W v dt. Rows every control period (the torque held over
    each), trapezoidal speed under the held torque, end values for the bit's power.
    """
    p = drive_params(case)
    sim = Simulator(p, 'paper', 1e-6)
    Ts = grid_period(sim, 2e-3)
    e0 = sim.energy()
    traj = ControlledRun(sim, StiffPI(None, DriveConfig.for_params(p, period=Ts))).run(20.0)
    e1 = sim.energy()
    w = np.concatenate(([p.Omega0], traj['theta_dot']))
    motor = float(np.sum(traj['motor_torque'] * 0.5 * (w[:-1] + w[1:])) * Ts)
    bit = float(np.sum(traj['T'] * traj['omega']) * Ts)
    stored = (e1['top_drive'] - e0['top_drive']) + (e1['string'] - e0['string'])
    weight = float(np.sum(traj['W0'] * traj['v']) * Ts)
    rock = float(np.sum(traj['W'] * traj['v']) * Ts)
    axial = e1['axial'] - e0['axial']
    print(f'{case}: motor {motor:.6g} J = stored {stored:.6g} + bit {bit:.6g} '
          f'(residual {(motor - stored - bit) / motor:+.2e}); weight {weight:.6g} J = '
          f'{axial:.4g} + rock {rock:.6g} (residual {(weight - axial - rock) / weight:+.2e})')
    assert np.all(np.isfinite(traj.data))
    assert traj['omega'].min() < p.omega_stick      # stick-slip: the bit's work is not trivial
    assert abs(motor - stored - bit) < 1e-3 * motor
    assert abs(weight - axial - rock) < 1e-3 * weight


# -- saturation ---------------------------------------------------------------------------------
def _saturating_step(p, law_name, anti_windup='clamp', limits=(-60e3, 60e3)):
    """Off bottom, settled 100 s, then the set-point Omega0 -> 2 Omega0 (the motor saturates)."""
    p = p.replace(tau_min=limits[0], tau_max=limits[1])
    sim = Simulator(p, 'nominal')
    sim.set_command(W0=0.0)
    Ts = grid_period(sim, 1e-3)
    law = make_laws(p, Ts, MotorLimits(*limits), Step(p.Omega0, 2 * p.Omega0, 100.0),
                    anti_windup=anti_windup)[law_name]
    traj = ControlledRun(sim, law).run(130.0)
    after = traj.t > 100.0
    overshoot = traj['theta_dot'][after].max() / (2 * p.Omega0) - 1
    return traj, overshoot, float(traj.saturated[after].sum() * Ts)


@pytest.mark.parametrize('case, bound', [('M1s', 0.02), ('M2e', 0.025), ('M2', 0.025)])
def test_a_saturating_step_recovers_without_windup_overshoot(case, bound):
    """Stiff PI, braking drive +-60 kN m, Omega0 -> 2 Omega0 off bottom.

    Overshoot with clamping / without anti-windup: M1 series 1.78 / 12.7 %, M2 by elements
    2.12 / 12.3 %, M2 by characteristics 2.16 / 12.4 %. M1 series off bottom is the law author's
    two-inertia load (he measured 1.33 % with T0 on it): bound 2 %. The wave strings add the
    ringing of the string that the torque-limited ramp excites, and the ripple left by the
    lift-off (0.11-0.13 rad/s peak to peak before the step): bound 2.5 %.
    """
    p = drive_params(case)
    traj, clamp, t_sat = _saturating_step(p, 'stiff_pi')
    _, none, _ = _saturating_step(p, 'stiff_pi', anti_windup='none')
    print(f'{case} stiff PI Omega0 -> 2 Omega0: overshoot {100 * clamp:.2f} % (clamp), '
          f'{100 * none:.2f} % (none); saturated {t_sat:.3f} s')
    assert t_sat > 0.3                 # it did saturate
    assert 0.0 < clamp < bound
    assert none > 4 * clamp
    assert np.all(np.isfinite(traj.data))
    assert traj['motor_torque'].min() >= -60e3 and traj['motor_torque'].max() <= 60e3


@pytest.mark.parametrize('law_name', ['soft_torque', 'soft_torque_tuned', 'z_torque',
                                      'impedance_matching'])
def test_every_law_stays_finite_and_inside_a_non_braking_drive(law_name):
    """A drive that cannot brake, off bottom: nothing but the (lossless) string slows it after
    an overshoot, so only finiteness and the limits are asserted; the overshoot is printed."""
    traj, overshoot, t_sat = _saturating_step(INERTIA, law_name, limits=(0.0, 60e3))
    print(f'{law_name}, [0, 60] kN m: overshoot {100 * overshoot:.1f} %, saturated {t_sat:.2f} s')
    assert np.all(np.isfinite(traj.data))
    if law_name != 'impedance_matching':        # the damper is a speed source: no torque limit
        assert traj['motor_torque'].min() >= 0.0 and traj['motor_torque'].max() <= 60e3
    assert traj['theta_dot'][traj.t > 100.5].min() > INERTIA.Omega0    # it did step up


# -- the stiff PI against the imposed speed -------------------------------------------------------
def test_stiff_pi_reproduces_the_imposed_speed_statistics_of_the_paper_scenario():
    """6 perturbed runs of 100 s each (M2, alpha = 1, paper start), metrics over t > 50 s.

    The stick-slip statistics (severity, stick fraction, omega max, dominant frequency) agree
    within 3 standard errors of the difference of the means; the mean ROP and MSE within 1 %
    (the drive is stiff, not rigid: |r| = 0.9993 at 6.1 Hz, and the ensembles' scatter of these
    two is only ~0.1 %, so their 0.5-0.8 % shift is resolved).
    """
    keys = ('severity', 'stick_fraction', 'omega_max', 'dominant_frequency_hz', 'rop_mean',
            'mse_mean')
    ideal, stiff = [], []
    Ts = grid_period(Simulator(PAPER), 1e-3)
    for i in range(6):
        pert = 1e-6 * (i + 1)
        ideal.append(metrics_of(Simulator(PAPER, 'paper', pert).run(100.0, Ts)))
        law = StiffPI(None, DriveConfig.for_params(INERTIA, period=Ts))
        stiff.append(metrics_of(ControlledRun(Simulator(INERTIA, 'paper', pert), law).run(100.0)))
    for key in keys:
        a = np.array([getattr(m, key) for m in ideal])
        b = np.array([getattr(m, key) for m in stiff])
        se = math.hypot(a.std(ddof=1), b.std(ddof=1)) / math.sqrt(6)
        z = (b.mean() - a.mean()) / se
        print(f'{key}: ideal {a.mean():.5g} +- {a.std(ddof=1) / math.sqrt(6):.2g}, stiff PI '
              f'{b.mean():.5g} +- {b.std(ddof=1) / math.sqrt(6):.2g} ({z:+.2f} standard errors)')
        if key in ('rop_mean', 'mse_mean'):
            assert b.mean() == pytest.approx(a.mean(), rel=0.01)
        else:
            assert abs(b.mean() - a.mean()) < 3 * se


# -- the controllers study ------------------------------------------------------------------------
def test_controllers_study_writes_its_table_json_and_figures(tmp_path, capsys):
    from drill_twin.apps import controllers

    spec = tmp_path / 'study.yaml'
    config = controllers.default_spec_path().parent / 'paper.yaml'
    spec.write_text(f"""config: {config}
duration: 3.0
settle_time: 1.0
runs: 2
scenarios:
  - {{name: M1_series, overrides: {{model: M1, M1_stiffness: series}}, text: M1 series}}
  - {{name: M2_a1, overrides: {{model: M2}}}}
laws:
  - {{name: ideal, law: ideal}}
  - {{name: stiff_pi, law: stiff_pi}}
  - {{name: impedance_matching, law: impedance_matching}}
""")
    assert controllers.main([str(spec), '--out', str(tmp_path / 'out'), '--json',
                             '--jobs', '1']) == 0
    records = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [(r['scenario'], r['law']) for r in records] == [
        (s, law) for s in ('M1_series', 'M2_a1') for law in ('ideal', 'stiff_pi',
                                                             'impedance_matching')]
    for r in records:
        assert r['runs'] == 2 and r['runs_failed'] == 0
        for key in ('severity', 'stick_fraction', 'omega_mean', 'rop_mean', 'mse_mean',
                    'motor_torque_min', 'motor_torque_max', 'saturation_fraction',
                    'r_first_mode', 'model'):
            assert key in r, key
    pi = records[1]
    assert pi['r_first_mode'] == pytest.approx(0.962, abs=0.002)
    assert records[0]['r_first_mode'] == 1.0
    names = {p.name for p in (tmp_path / 'out').iterdir()}
    for sc in ('M1_series', 'M2_a1'):
        assert {f'{sc}_speeds.png', f'{sc}_motor_torque.png', f'{sc}_spectra.png'} <= names
    assert {'table.txt', 'records.json'} <= names
    assert 'stiff_pi' in (tmp_path / 'out' / 'table.txt').read_text()


def test_controllers_study_refuses_a_bad_file_in_one_line(tmp_path, capsys):
    from drill_twin.apps import controllers

    bad = tmp_path / 'bad.yaml'
    bad.write_text('laws: [{law: no_such_law}]\nscenarios: [{name: a}]\n')
    assert controllers.main([str(bad), '--no-figures']) == 2
    err = capsys.readouterr().err
    assert 'law' in err and 'Traceback' not in err


def test_step_grid_gives_the_grid_states_that_run_samples():
    p = PAPER.replace(top_drive='inertia')
    a, b = Simulator(p, 'paper', 1e-6), Simulator(p, 'paper', 1e-6)
    states = [a.step_grid(2) for _ in range(500)]
    rows = np.array([[s.t, s.omega, s.theta_dot, s.T] for s in states])
    traj = b.run(500 * 2 * b.max_step, 2 * b.max_step)
    np.testing.assert_array_equal(rows[:, 1:], np.column_stack([traj['omega'], traj['theta_dot'],
                                                                traj['T']]))
    np.testing.assert_allclose(rows[:, 0], traj.t, rtol=1e-12)
    with pytest.raises(ConfigError, match='torsion_scheme'):
        Simulator(p.replace(torsion_scheme='elements')).step_grid(1)
    with pytest.raises(ConfigError, match='whole number of wave steps'):
        ControlledRun(a, StiffPI(None, DriveConfig.for_params(p, period=1e-3)))
