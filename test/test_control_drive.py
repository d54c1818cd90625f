"""Top-drive laws without the string solver: impedance numbers, fixed point, saturation, sensors.

The loads are built here: a lossless semi-infinite line (the pipe seen from the top, incident
invariant alpha_in, delivered torque Z_p (omega_TD - alpha_in)), integrated by RK4 per control
period, and the two-inertia system (J_TD, series spring, bit inertia I with a constant load T0),
discretised exactly (matrix exponential) under the zero-order hold. ``pytest -s`` prints every
measured number.
"""
import math

import numpy as np
import pytest
from scipy.linalg import expm

from drill_twin.control import (MOTOR_TORQUE, OMEGA, STRING_TORQUE, ControlLaw, DriveCommand,
                                DriveConfig, ZeroOrderHold, ImpedanceMatching,
                                ImpedanceMatchingTuning, MotorLimits, Schedule, SensorConfig,
                                Sensors, SoftTorque, SoftTorqueTuning, StiffPI, ZTorque,
                                ZTorqueTuning, drive_impedance, drive_law_from_dict,
                                held_top_first_mode, pipe_impedance, reflection_coefficient,
                                string_first_mode, two_inertia_first_mode)
from drill_twin.control.drive import HighPass, LowPass
from drill_twin.errors import ConfigError
from drill_twin.model.params import load_params

P = load_params()
ZP = pipe_impedance(P)
J = 2900.0
K = P.derived.k_series
T0 = P.derived.T0
W = P.Omega0
ABAR = W - T0 / ZP            # steady incident invariant that loads the drive with T0
F1 = two_inertia_first_mode(J, K, P.I)
TUNED = SoftTorqueTuning.at_first_mode(J, K, P.I)


def laws(drive=None, setpoint=W):
    """One of each law (SoftTorque at its published 0.2 Hz and tuned at the first mode)."""
    drive = drive or DriveConfig.for_params(P)
    return {'stiff_pi': StiffPI(None, drive, setpoint),
            'soft_torque_0.2Hz': SoftTorque(None, drive, setpoint),
            'soft_torque_tuned': SoftTorque(TUNED, drive, setpoint),
            'z_torque': ZTorque(None, drive, setpoint),
            'impedance_matching': ImpedanceMatching(None, drive, setpoint)}


# -- loads ----------------------------------------------------------------------------------
def run_line(law, duration, alpha=lambda t: ABAR, w0=W, tau0=T0, implicit=True):
    """Drive on a lossless semi-infinite line; arrays of t, omega_TD, tau_m, beta_out, saturated.

    Torque laws: J w' = tau_m - Z_p (w - alpha_in(t)), RK4 over each period with tau_m held.
    Impedance matching imposes the speed: the matched damper of its command solved with the line
    at each sample (`implicit`), else its sampled speed command held over the period.
    """
    h = law.period
    n = int(round(duration / h))
    t_, w_, tau_, beta_, sat_ = (np.empty(n) for _ in range(5))
    w, tau, damper = w0, tau0, None

    def f(t, w, tau):
        return (tau - ZP * (w - alpha(t))) / J

    for k in range(n):
        t = k * h
        a = alpha(t)
        if damper is not None:        # omega = ref - Z_p (omega - alpha) / D
            ref, D = damper
            w = (D * ref + ZP * a) / (D + ZP)
        m = {OMEGA: w, STRING_TORQUE: ZP * (w - a)}
        if law.name != 'impedance_matching':
            m[MOTOR_TORQUE] = tau
        cmd = law.update(t, m)
        if cmd.motor_torque is None:       # a speed source
            tau = math.nan
            if implicit:
                damper = (cmd.reference_speed, cmd.damping)
            else:
                w = cmd.top_drive_speed
        else:
            tau = cmd.motor_torque
        t_[k], w_[k], tau_[k], beta_[k], sat_[k] = t, w, tau, 2 * w - a, cmd.saturated
        if cmd.motor_torque is not None:
            k1 = f(t, w, tau)
            k2 = f(t + h / 2, w + h / 2 * k1, tau)
            k3 = f(t + h / 2, w + h / 2 * k2, tau)
            k4 = f(t + h, w + h * k3, tau)
            w += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return t_, w_, tau_, beta_, sat_.astype(bool)


def two_inertia_matrices(h):
    """Exact ZOH discretisation of x = [twist, w_TD, w_bit], inputs u = [tau_m, T_load].

    twist' = w_TD - w_bit, J w_TD' = tau_m - K twist, I w_bit' = K twist - T_load.
    """
    A = np.array([[0.0, 1.0, -1.0], [-K / J, 0.0, 0.0], [K / P.I, 0.0, 0.0]])
    B = np.array([[0.0, 0.0], [1.0 / J, 0.0], [0.0, -1.0 / P.I]])
    M = np.zeros((5, 5))
    M[:3, :3], M[:3, 3:] = A, B
    E = expm(M * h)
    # the speed-imposed variant: x = [twist, w_bit], u = [w_TD, T_load]
    As = np.array([[0.0, -1.0], [K / P.I, 0.0]])
    Bs = np.array([[1.0, 0.0], [0.0, -1.0 / P.I]])
    Ms = np.zeros((4, 4))
    Ms[:2, :2], Ms[:2, 2:] = As, Bs
    Es = expm(Ms * h)
    return (E[:3, :3], E[:3, 3:]), (Es[:2, :2], Es[:2, 2:])


def run_two_inertia(law, duration, T_load=T0):
    """Drive on the two-inertia string from its nominal state; arrays of omega_TD and tau_m."""
    h = law.period
    (Ad, Bd), (Asd, Bsd) = two_inertia_matrices(h)
    n = int(round(duration / h))
    x = np.array([T_load / K, W, W])
    w_, tau_ = np.empty(n), np.empty(n)
    tau = T_load
    for k in range(n):
        cmd = law.update(k * h, {OMEGA: x[1], MOTOR_TORQUE: tau, STRING_TORQUE: K * x[0]})
        if cmd.motor_torque is None:
            w_[k], tau_[k] = cmd.top_drive_speed, K * x[0]
            xs = Asd @ x[[0, 2]] + Bsd @ np.array([cmd.top_drive_speed, T_load])
            x = np.array([xs[0], cmd.top_drive_speed, xs[1]])
        else:
            tau = cmd.motor_torque
            w_[k], tau_[k] = x[1], tau
            x = Ad @ x + Bd @ np.array([tau, T_load])
    return w_, tau_


def lock_in(t, x, f):
    """Complex amplitude of `x` at `f` [Hz] over a window of (nearly) whole periods.

    The mean is removed first: the invariants carry a large steady part (beta ~ 53 rad/s against
    a 0.05 rad/s wave) that would leak through a window a fraction of a sample off whole periods.
    """
    x = np.asarray(x) - np.mean(x)
    return 2.0 * np.mean(x * np.exp(-2j * np.pi * f * t))


# -- the analysis helpers -------------------------------------------------------------------
def test_first_modes_and_pipe_impedance():
    assert ZP == pytest.approx(298.6, abs=0.05)
    assert two_inertia_first_mode(2900.0, 896.1, 112.67) == pytest.approx(0.4575, abs=5e-5)
    assert held_top_first_mode(896.1, 112.67) == pytest.approx(0.4488, abs=5e-5)
    assert string_first_mode(P) == pytest.approx(0.4534, abs=5e-5)
    print(f'\nZ_p {ZP:.4f} N m s/rad; first mode: two-inertia {F1:.4f} Hz, top held '
          f'{held_top_first_mode(K, P.I):.4f} Hz, wave string {string_first_mode(P):.4f} Hz')
    with pytest.raises(ConfigError):
        two_inertia_first_mode(0.0, K, P.I)


def test_reflection_coefficients_match_the_anchors():
    """Anchors section 6, |r| at 0.453 / 6.14 Hz."""
    drive = DriveConfig.for_params(P)
    bare = ZTorque(ZTorqueTuning(encoder=0, vfd=0, acceleration=0, low_pass=0, high_pass=0),
                   drive)
    every = {**laws(drive), 'z_torque_no_filters': bare}
    r = {name: [abs(reflection_coefficient(law, f, ZP)) for f in (0.453, 6.14)]
         for name, law in every.items()}
    print()
    for name, (lo, hi) in r.items():
        print(f'|r| {name:22s} {lo:.4f} at 0.453 Hz  {hi:.4f} at 6.14 Hz')
    assert r['stiff_pi'] == pytest.approx([0.962, 0.999], abs=5e-4)
    assert r['soft_torque_0.2Hz'] == pytest.approx([0.985, 1.000], abs=5e-4)
    assert r['soft_torque_tuned'][0] == pytest.approx(0.60, abs=0.01)
    assert abs(reflection_coefficient(every['soft_torque_tuned'], F1, ZP)) == pytest.approx(
        0.6, abs=1e-12)    # Z_TD = Kp = 4 Z_p at f_t exactly
    assert r['z_torque'] == pytest.approx([0.60, 0.99], abs=0.006)
    assert r['z_torque_no_filters'] == pytest.approx([0.62, 0.99], abs=0.005)
    assert max(r['impedance_matching']) < 0.06     # the 20 s high-pass: 0.055 at 0.453 Hz
    ideal = ImpedanceMatching(ImpedanceMatchingTuning(high_pass=0.0), drive)
    assert abs(reflection_coefficient(ideal, np.array([0.453, 6.14]), ZP)).max() < 1e-12
    # PI form: (J_TD - J_c) s + Kp + Ki / s
    s = 2j * np.pi * 0.3
    soft = SoftTorque(SoftTorqueTuning(k_J=0.5), drive)
    assert drive_impedance(soft, s) == pytest.approx(
        0.5 * J * s + 4 * ZP + (2 * np.pi * 0.2) ** 2 * 0.5 * J / s)


# -- closed loop: fixed point ---------------------------------------------------------------
@pytest.mark.parametrize('plant', ['line', 'two_inertia'])
def test_nominal_state_is_a_fixed_point_under_every_law(plant):
    for name, law in laws().items():
        if plant == 'line':
            _, w, tau, _, sat = run_line(law, 10.0)
        else:
            w, tau = run_two_inertia(law, 10.0)
        assert np.max(np.abs(w - W)) < 1e-9 * W, name
        if name != 'impedance_matching':
            assert np.max(np.abs(tau - T0)) < 1e-9 * T0, name
        assert np.isfinite(w).all()


# -- closed loop: reflection of an incident wave --------------------------------------------
def measured_reflection(law, f, duration=80.0, implicit=True, A=0.05):
    """(measured, formula) complex r: incident alpha = ABAR + A sin(2 pi f t) on the line.

    The window is the last ~20 s of whole periods; 60 s before it let SoftTorque's slowest
    closed-loop pole (-0.26 1/s) forget the start.
    """
    t, w, tau, beta, _ = run_line(law, duration, lambda t: ABAR + A * math.sin(2 * math.pi * f * t),
                                  implicit=implicit)
    n_window = int(round(int(20.0 * f) / f / law.period))   # the last whole periods in ~20 s
    sel = slice(len(t) - n_window, None)
    alpha = ABAR + A * np.sin(2 * np.pi * f * t[sel])
    r_meas = -lock_in(t[sel], beta[sel], f) / lock_in(t[sel], alpha, f)
    return r_meas, complex(reflection_coefficient(law, f, ZP))


def test_measured_reflection_equals_the_formula():
    """A sinusoidal incident wave at the first mode; r = -(beta amplitude)/(alpha amplitude).

    Ts = 1 ms: the continuous formula within 2 % (complex), the sampled one within 0.05 %.
    """
    print()
    drive = DriveConfig.for_params(P)
    cases = {**laws(drive), 'impedance_matching_sampled_k0.5': ImpedanceMatching(
        ImpedanceMatchingTuning(k=0.5), drive),
        'z_torque_string_torque': ZTorque(ZTorqueTuning(use_string_torque=True), drive)}
    for name, law in cases.items():
        r_meas, r_formula = measured_reflection(law, F1, implicit='sampled' not in name)
        err = abs(r_meas - r_formula) / abs(r_formula)
        r_sampled = complex(reflection_coefficient(law, F1, ZP, sampled=True))
        err_s = abs(r_meas - r_sampled) / abs(r_sampled)
        print(f'{name:32s} |r| measured {abs(r_meas):.4f}, formula {abs(r_formula):.4f} '
              f'({100 * err:.2f} %), sampled formula {abs(r_sampled):.4f} ({100 * err_s:.3f} %) '
              f'at {F1:.4f} Hz')
        if name == 'impedance_matching':      # |r| ~ 0.05: compare in absolute terms
            assert abs(r_meas - r_formula) < 0.002
        else:
            assert err < 0.02, name
            if 'sampled' not in name:
                assert err_s < 5e-4, name


@pytest.mark.parametrize('f', [F1, 6.14], ids=['first_mode', '6.14Hz'])
def test_sampled_formula_holds_at_the_slowest_control_period(f):
    """Ts = 10 ms: the sampled formula predicts what the coded law reflects; the continuous one
    misses SoftTorque at its tuning (0.52 against 0.60) and Z-Torque's |r| > 1 at 6.14 Hz.
    """
    print()
    drive = DriveConfig.for_params(P, period=1e-2)
    for name, law in laws(drive).items():
        if name == 'impedance_matching':
            continue
        r_meas, r_formula = measured_reflection(law, f)
        r_sampled = complex(reflection_coefficient(law, f, ZP, sampled=True))
        err_s = abs(r_meas - r_sampled) / abs(r_sampled)
        print(f'Ts 10 ms {name:20s} |r| measured {abs(r_meas):.4f}, formula '
              f'{abs(r_formula):.4f}, sampled formula {abs(r_sampled):.4f} ({100 * err_s:.3f} %) '
              f'at {f:.4f} Hz')
        assert err_s < (1e-3 if f < 1.0 else 1e-2), name


def test_sampled_ideal_matching_at_k1_never_settles():
    """The sampled speed source at k = 1 has a pole at z = -1 against the line (documented)."""
    law = ImpedanceMatching(ImpedanceMatchingTuning(k=1.0), DriveConfig.for_params(P))
    t, w, *_ = run_line(law, 2.0, lambda t: ABAR + 0.05 * (t > 0.5), implicit=False)
    swing = np.abs(np.diff(w[t > 1.5]))
    assert swing.min() > 0.01       # alternates every period, undamped
    law = ImpedanceMatching(ImpedanceMatchingTuning(k=1.0), DriveConfig.for_params(P))
    t, w, *_ = run_line(law, 2.0, lambda t: ABAR + 0.05 * (t > 0.5), implicit=True)
    assert np.abs(np.diff(w[t > 1.5])).max() < 1e-4


# -- saturation and anti-windup -------------------------------------------------------------
STEP_UP = Schedule.from_dict({'top_drive_speed': {'initial': W, 'segments': [
    {'step': {'at': 1.0, 'to': 2 * W}}]}})
#: law, tuning, limits, overshoot bound with anti-windup [% of the step], least without it
SAT_CASES = [('stiff_pi', StiffPI, None, MotorLimits(), 2.0, 20.0),
             ('z_torque', ZTorque, None, MotorLimits(), 1.0, 3.0),
             ('soft_torque_0.2Hz', SoftTorque, None, MotorLimits(0.0, 20e3), 8.0, 40.0),
             ('soft_torque_tuned', SoftTorque, TUNED, MotorLimits(0.0, 20e3), 8.0, 40.0)]


@pytest.mark.parametrize('name, cls, tuning, limits, bound, least', SAT_CASES,
                         ids=[c[0] for c in SAT_CASES])
def test_saturating_step_recovers_with_anti_windup(name, cls, tuning, limits, bound, least):
    """Set-point step Omega0 -> 2 Omega0 at 1 s, drive on the line; overshoot with and without."""
    out = {}
    for aw in ('clamp', 'none'):
        law = cls(tuning, DriveConfig.for_params(P, limits=limits, anti_windup=aw), STEP_UP)
        t, w, tau, _, sat = run_line(law, 20.0)
        assert np.isfinite(w).all() and np.isfinite(tau).all()
        assert (tau >= limits.tau_min).all() and (tau <= limits.tau_max).all()
        out[aw] = (100.0 * (w.max() - 2 * W) / W, sat.sum() * law.period, tau.min(), tau.max())
    print(f'\n{name} limits [{limits.tau_min:g}, {limits.tau_max:g}] N m: overshoot '
          f'{out["clamp"][0]:.2f} % with anti-windup ({out["clamp"][1]:.3f} s saturated), '
          f'{out["none"][0]:.2f} % without ({out["none"][1]:.3f} s saturated)')
    assert out['clamp'][1] > 0.1                     # the step did saturate the motor
    assert out['clamp'][0] < bound
    assert out['none'][0] > least


def test_step_down_on_a_drive_that_cannot_brake():
    """Omega0 -> Omega0 / 2 with tau_m in [0, 60 kN m]: the string alone decelerates the drive."""
    sched = Schedule.from_dict({'top_drive_speed': {'initial': W, 'segments': [
        {'step': {'at': 1.0, 'to': 0.5 * W}}]}})
    under = {}
    for aw in ('clamp', 'none'):
        law = StiffPI(None, DriveConfig.for_params(P, limits=MotorLimits(0.0, 60e3),
                                                   anti_windup=aw), sched)
        t, w, tau, _, sat = run_line(law, 20.0)
        under[aw] = 100.0 * (0.5 * W - w.min()) / (0.5 * W)
        assert tau.min() == 0.0 and np.isfinite(w).all()
    print(f'\nstiff_pi non-braking step down: undershoot {under["clamp"]:.2f} % with '
          f'anti-windup, {under["none"]:.2f} % without')
    assert under['clamp'] < 2.0 and under['none'] > 10.0


# -- sensors, reproducibility, robustness ---------------------------------------------------
NOISY = {'seed': 11, 'delay_periods': 2, 'theta_dot': {'noise': 0.02, 'quantum': 0.001},
         'motor_torque': {'noise': 50.0, 'quantum': 10.0}, 'surface_torque': {'noise': 100.0}}


def test_noise_quantisation_delay_are_reproducible_from_the_seed():
    def run(seed):
        cfg = SensorConfig.from_dict({**NOISY, 'seed': seed})
        return {name: run_two_inertia(law, 3.0)
                for name, law in laws(DriveConfig.for_params(P, sensors=cfg)).items()}

    a, b, c = run(11), run(11), run(12)
    for name in a:
        for x, y, z in zip(a[name], b[name], c[name]):
            assert np.isfinite(x).all()
            np.testing.assert_array_equal(x, y)
            assert not np.array_equal(x, z)
    # a law reset restarts the noise too
    law = StiffPI(None, DriveConfig.for_params(P, sensors=SensorConfig.from_dict(NOISY)))
    first = run_two_inertia(law, 1.0)
    law.reset()
    np.testing.assert_array_equal(first[1], run_two_inertia(law, 1.0)[1])


def test_sensor_channel_effects():
    s = Sensors(SensorConfig.from_dict({'delay_periods': 2, 'theta_dot': {'quantum': 0.5}}))
    got = [s.measure({OMEGA: v})[OMEGA] for v in (1.2, 2.3, 3.4, 4.6)]
    assert got == [1.0, 1.0, 1.0, 2.5]          # quantised, two periods old, first one held
    noisy = Sensors(SensorConfig.from_dict({'seed': 3, 'motor_torque': {'noise': 10.0}}))
    x = np.array([noisy.measure({MOTOR_TORQUE: 0.0})[MOTOR_TORQUE] for _ in range(4000)])
    assert abs(x.mean()) < 1.0 and x.std() == pytest.approx(10.0, rel=0.05)


def test_never_a_non_finite_command():
    rng = np.random.default_rng(0)
    junk = [math.nan, math.inf, -math.inf, 1e300, -1e300, 0.0, 1e-300]
    drive = DriveConfig.for_params(P, limits=MotorLimits(0.0, 60e3))
    for aw in ('clamp', 'none'):
        for name, law in laws(drive.replace(anti_windup=aw)).items():
            for k in range(3000):
                m = {OMEGA: float(rng.choice(junk)) if k % 3 == 0 else rng.normal(W, 30.0),
                     MOTOR_TORQUE: float(rng.choice(junk)) if k % 7 == 0 else rng.normal(T0, 1e4),
                     STRING_TORQUE: rng.normal(T0, 1e4) if k % 5 else float(rng.choice(junk))}
                cmd = law.update(k * law.period, m)
                v = cmd.motor_torque if cmd.motor_torque is not None else cmd.top_drive_speed
                assert math.isfinite(v), (name, k, m)
                if cmd.motor_torque is not None:
                    assert 0.0 <= v <= 60e3
                else:
                    assert abs(v) <= drive.limits.speed_max
            assert law.rejected > 0
    law = StiffPI()
    assert law.update(0.0, {OMEGA: math.nan}).motor_torque == 0.0   # nothing to hold yet
    held = law.update(0.001, {OMEGA: W, MOTOR_TORQUE: T0})
    assert law.update(0.002, {OMEGA: math.inf}) is held and law.rejected == 2


def test_speed_limit_cuts_the_accelerating_torque():
    law = StiffPI(None, DriveConfig(limits=MotorLimits(speed_max=20.0)), 100.0)
    cmd = law.update(0.0, {OMEGA: 10.0, MOTOR_TORQUE: 0.0})
    assert cmd.setpoint == 20.0 and cmd.motor_torque == 60e3 and cmd.saturated
    cmd = law.update(0.001, {OMEGA: 20.5, MOTOR_TORQUE: 60e3})
    assert cmd.motor_torque <= 0.0


# -- interface, zero-order hold, configuration ----------------------------------------------
def test_laws_keep_the_control_law_interface():
    sched = Schedule.from_dict({'top_drive_speed': {'initial': W}, 'W0': 172e3})
    for law in laws(setpoint=sched).values():
        assert isinstance(law, ControlLaw)
        cmd = law.update(0.0, {OMEGA: W, MOTOR_TORQUE: T0, STRING_TORQUE: T0})
        assert isinstance(cmd, DriveCommand) and cmd.W0 == 172e3 and cmd.setpoint == W
        assert (cmd.motor_torque is None) == (cmd.top_drive_speed is not None)


def test_drive_loop_holds_the_command_between_samples():
    calls = []

    class Spy(StiffPI):
        def update(self, t, measurement=None):
            calls.append(t)
            return super().update(t, measurement)

    loop = ZeroOrderHold(Spy(None, DriveConfig(period=2e-3)))
    cmds = [loop.command(i * 1e-4, {OMEGA: W, MOTOR_TORQUE: T0}) for i in range(100)]
    assert len(calls) == 5 and calls == pytest.approx([0.0, 2e-3, 4e-3, 6e-3, 8e-3])
    assert all(c is cmds[0] for c in cmds[:20])


def test_filters_follow_norce():
    lp = LowPass(0.005, 1e-3)
    assert lp.a == pytest.approx(math.exp(-2 * math.pi * 1e-3 / 0.005))
    assert LowPass(0.005, 1e-3, 'time_constant').a == pytest.approx(math.exp(-1e-3 / 0.005))
    hp = HighPass(20.0, 1e-3)
    tau = 20.0 / (2 * math.pi)
    assert hp.b == pytest.approx(tau / (1e-3 + tau))
    hp.reset(5.0)
    assert hp(5.0) == 0.0 and hp(6.0) == pytest.approx(hp.b)


def test_from_dict_builds_and_refuses():
    law = drive_law_from_dict({'law': 'soft_torque', 'period': 0.002, 'limits': {'tau_min': 0},
                               'tuning': {'f_t': 'first_mode'}, 'sensors': NOISY}, P)
    assert isinstance(law, SoftTorque) and law.tuning.f_t == pytest.approx(F1)
    assert law.period == 0.002 and not law.limits.brakes and law.drive.Z_p == ZP
    assert law.setpoint.update(0.0).top_drive_speed == P.Omega0
    z = drive_law_from_dict({'law': 'z_torque', 'tuning': {'k': 0.5},
                             'setpoint': {'top_drive_speed': {'initial_rpm': 120}}}, P)
    assert z.tuning.k == 0.5 and z.setpoint.update(0.0).top_drive_speed == pytest.approx(
        4 * math.pi)
    bad = [({'law': 'pid'}, 'law'), ({'law': 'stiff_pi', 'period': 0.05}, 'period'),
           ({'law': 'stiff_pi', 'limits': {'tau_min': 1e3, 'tau_max': 0}}, 'limits.tau_max'),
           ({'law': 'stiff_pi', 'tuning': {'Kp_factor': -1}}, 'tuning.Kp_factor'),
           ({'law': 'stiff_pi', 'tuning': {'f_t': 1}}, 'tuning.f_t'),
           ({'law': 'z_torque', 'tuning': {'k': 2}}, 'tuning.k'),
           ({'law': 'soft_torque', 'tuning': {'k_J': 1.0}}, 'tuning.k_J'),
           ({'law': 'stiff_pi', 'anti_windup': 'back'}, 'anti_windup'),
           ({'law': 'stiff_pi', 'sensors': {'delay_periods': 1.5}}, 'sensors.delay_periods'),
           ({'law': 'stiff_pi', 'sensors': {'theta_dot': {'noise': -1}}},
            'sensors.theta_dot.noise'),
           ({'law': 'stiff_pi', 'sensors': {'rpm': {}}}, 'sensors.rpm'),
           ({'law': 'stiff_pi', 'speed': 3}, 'speed')]
    for raw, key in bad:
        with pytest.raises(ConfigError) as err:
            drive_law_from_dict(raw, P)
        assert err.value.key == key, (raw, err.value)
    with pytest.raises(ConfigError):
        drive_law_from_dict({'law': 'soft_torque', 'tuning': {'f_t': 'first_mode'}}, None, W)
