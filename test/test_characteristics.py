"""M2 by exact characteristics (model/characteristics.py): numbers fixed by physics.

The natural frequencies of the continuous string, the impedance scattering at the pipe/BHA joint,
the nominal fixed point, the delay root of the linearised coupled model, the alpha -> 0 limit
(M1 with the series stiffness), and the shared bit solve (model/bit_solve.py) against its bracketed
fall-back and as the element kernel's bit step.
"""
import cmath
import math

import numpy as np
import pytest
from scipy.optimize import fsolve

from drill_twin.errors import ConfigError
from drill_twin.model.schemes import characteristics as ch
from drill_twin.model.bit_rock import EPS1, SIGMA1, SIGMA2, contact, law_vector
from drill_twin.model.bit_solve import bit_bracketed, bit_solve
from drill_twin.model.modal import continuous_frequencies
from drill_twin.model.params import load_params
from drill_twin.model.signals import COLUMNS
from drill_twin.model.simulator import Simulator
from drill_twin.model.stability import axial_chatter_root, measured_growth_rate

PAPER = load_params()
if 'torsion_scheme' in PAPER.as_dict():
    PAPER = PAPER.replace(torsion_scheme='characteristics')
OMEGA, T_BIT, W_BIT, V, U = (COLUMNS.index(n) for n in ('omega', 'T', 'W', 'v', 'U'))


def params(**changes):
    return PAPER.replace(**changes)


# -- grid ---------------------------------------------------------------------------------------
def test_the_grid_divides_both_sections_and_steps_at_dx_over_c():
    g = ch.build_grid(PAPER, 1e-3)
    assert (g.dx, g.n_pipe, g.n_bha) == (3.125, 320, 64)      # 200 m / 64, N_pipe = 5 k
    assert g.dt == pytest.approx(g.dx / math.sqrt(PAPER.G / PAPER.rho), rel=1e-15)
    g = ch.build_grid(params(alpha=0.25), 1e-3)                # c doubles: dt = dx sqrt(alpha) / c
    assert g.dt == pytest.approx(g.dx * 0.5 / math.sqrt(PAPER.G / PAPER.rho), rel=1e-15)
    g = ch.grid_for_dx(params(L1=1000.0, L2=300.0), 25.0)      # any common divisor
    assert (g.n_pipe, g.n_bha) == (40, 12)
    assert ch.build_grid(params(L1=1000.0, L2=300.0), 1e-3).dx == pytest.approx(100.0 / 32)


@pytest.mark.parametrize('dx', [3.0, 7.0, 400.0])
def test_a_cell_that_does_not_divide_the_sections_is_refused(dx):
    with pytest.raises(ConfigError, match='dividing both sections'):
        ch.grid_for_dx(PAPER, dx)


def test_sections_without_a_common_divisor_are_refused():
    with pytest.raises(ConfigError, match='commensurate'):
        ch.build_grid(params(L1=1000.0 * math.sqrt(2.0)))


# -- the joint ------------------------------------------------------------------------------------
def _free_law(p):
    """The law with no rock strength: W = T = 0 at any d, omega, v (a bit in the air)."""
    law = law_vector(p)
    law[[EPS1, SIGMA1, SIGMA2]] = 0.0
    return law


def test_the_joint_scatters_a_pulse_by_the_impedance_ratio_and_keeps_its_energy():
    p = PAPER
    g = ch.grid_for_dx(p, 2.5)
    run = ch.WaveRun(p, g, law=_free_law(p))
    run.command, run.W0 = 0.0, 0.0               # top held at rest, bit free: both quiet
    centre, width = p.L1 - 100.0, 10.0
    x = g.x
    omega = np.where(x < p.L1, np.exp(-((x - centre) / width) ** 2), 0.0)
    tau = -g.Z_pipe * omega                      # down-going: up = omega + tau / Z = 0
    run.state = ch._state_from_profile(g, omega, tau, 0.0, np.zeros(6), run.state.surf,
                                       run.state.cut, 0.0, 0.0)
    zp, zc = g.Z_pipe, g.Z_bha

    def energy():
        _, om, tq = run.profile()
        z = np.where(x <= p.L1, zp, zc)
        # alpha rho J omega^2 / 2 + tau^2 / (2 G J) per unit length is (Z / 2c) (omega^2 +
        # (tau / Z)^2); the pulses are far from the joint node: a plain sum over nodes is exact
        return np.sum(z * (om ** 2 + (tq / z) ** 2))

    e0 = energy()
    run.step(int(round(200.0 / g.dx)))       # the pulse has passed the joint, not the ends
    _, om, tq = run.profile()
    r_omega = (zp - zc) / (zp + zc)                # reflected speed / incident speed
    t_omega = 2 * zp / (zp + zc)                   # transmitted speed / incident speed
    assert r_omega == pytest.approx(-0.6203, abs=1e-4) and t_omega == pytest.approx(0.3797, 1e-4)
    pipe, bha = x < p.L1, x > p.L1
    refl = np.exp(-((x - (2 * p.L1 - centre - 200.0)) / width) ** 2)   # mirrored about the joint
    trans = np.exp(-((x - (centre + 200.0)) / width) ** 2)
    np.testing.assert_allclose(om[pipe], r_omega * refl[pipe], rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(om[bha], t_omega * trans[bha], rtol=1e-13, atol=1e-15)
    # up-going in the pipe tau = +Zp omega, down-going in the BHA tau = -Zc omega: in torque the
    # joint reflects +0.62 and transmits 1.62 = 2 Zc / (Zp + Zc) of the incident -Zp omega
    np.testing.assert_allclose(tq[pipe], zp * om[pipe], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(tq[bha], -zc * om[bha], rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(tq[bha])) == pytest.approx(2 * zc / (zp + zc) * zp, rel=1e-12)
    assert energy() == pytest.approx(e0, rel=1e-13)


def test_the_joint_function_is_continuity_of_speed_and_torque():
    zp, zc = 298.6, 1274.2
    omega, up_pipe, down_bha = ch.joint(3.0, -1.0, zp, zc)
    # the pipe side: (down 3, up up_pipe), the BHA side: (down down_bha, up -1)
    assert 0.5 * (3.0 + up_pipe) == pytest.approx(omega) == pytest.approx(0.5 * (down_bha - 1.0))
    assert zp * (up_pipe - 3.0) == pytest.approx(zc * (-1.0 - down_bha), rel=1e-14)


def test_the_top_drive_inertia_boundary_tends_to_the_imposed_speed():
    zp, dt = 298.6, 1e-3
    omega, down = ch.top_inertia(1.0, 14.42, 0.0, 1e12, zp, dt)   # infinite inertia holds speed
    assert omega == pytest.approx(14.42, rel=1e-9) and down == pytest.approx(ch.top_speed(1.0,
                                                                                          omega))
    # torque balance in one implicit step: J (omega - omega0) = dt (tau_m - Zp (omega - up))
    J, tau_m = 2900.0, 5000.0
    omega, _ = ch.top_inertia(2.0, 14.0, tau_m, J, zp, dt)
    # (to the round-off of the terms, J omega ~ 4e4)
    assert J * (omega - 14.0) == pytest.approx(dt * (tau_m - zp * (omega - 2.0)), abs=1e-10)


# -- free vibration ----------------------------------------------------------------------------
def _peaks(t, x, expected):
    """Refined spectral peaks of x near each expected frequency (Hann, 8x zero padding)."""
    x = x - x.mean()
    n = x.size
    amp = np.abs(np.fft.rfft(x * np.hanning(n), 8 * n))
    df = 1.0 / (8 * n * (t[1] - t[0]))
    f = np.arange(amp.size) * df
    out = []
    for fe in expected:
        band = np.flatnonzero(np.abs(f - fe) < 0.02 * fe)
        k = band[np.argmax(amp[band])]
        a, b, c = np.log(amp[k - 1:k + 2])
        out.append((k + 0.5 * (a - c) / (a - 2 * b + c)) * df)
    return np.array(out)


FREE = [(1.0, None, 10.0), (1.0, None, 3.125),          # I2 = 0: the interface equation
        (0.8, 0.0, 200 / 19), (0.4, 0.0, 200 / 14),     # alpha < 1 with I2 forced to 0
        (0.8, None, 200 / 19), (0.8, None, 200 / 57),   # alpha < 1 with I2 = (1 - alpha) I
        (0.4, None, 200 / 14), (0.4, None, 200 / 41)]


@pytest.mark.parametrize('alpha, I2, dx', FREE)
def test_off_bottom_the_string_rings_at_its_continuous_frequencies(alpha, I2, dx):
    """Lifted off bottom (the weight-on-bit command W0 = 0, from the pre-twisted nominal state:
    the axial speed turns negative, d = 0 and the law gives W = T = 0 exactly), the string rings
    freely at the roots of the interface equation, to < 0.05 % at any cell dividing L1 and L2."""
    p = params(alpha=alpha)
    g = ch.grid_for_dx(p, dx, I2=I2)
    run = ch.WaveRun(p, g, 'nominal')
    run.W0 = 0.0
    out = run.run(400.0, out_every=1)
    late = out[:, 0] > 5.0
    assert np.all(out[late, T_BIT] == 0.0) and np.all(out[late, W_BIT] == 0.0)
    # the roots of the interface equation with the bit inertia the grid carries (test_modal:
    # the element chain converges to them)
    expected = continuous_frequencies(p, 6, I2=g.I2)
    if alpha == 1.0:
        np.testing.assert_allclose(expected, [0.4534, 1.7108, 3.1781, 4.6768, 6.1440, 7.4014],
                                   atol=1e-4)
    found = _peaks(out[late, 0], out[late, OMEGA], expected)
    np.testing.assert_allclose(found, expected, rtol=5e-4)
    if g.I2 == 0.0:       # exact delay lines and an exact free end: no error beyond the FFT's
        np.testing.assert_allclose(found, expected, rtol=2e-5)


# -- the nominal state -----------------------------------------------------------------------------
@pytest.mark.parametrize('alpha', [1.0, 0.5])
@pytest.mark.parametrize('scheme', ['characteristic', 'upwind'])
def test_nominal_state_is_a_fixed_point_for_one_second(alpha, scheme):
    p = params(alpha=alpha, cutting_scheme=scheme)
    d = p.derived
    run = ch.WaveRun(p, start='nominal')
    x, om, tau = run.profile()
    assert np.max(np.abs(om / p.Omega0 - 1)) < 1e-15 and np.max(np.abs(tau / d.T0 + 1)) < 1e-15
    out = run.run(1.0, out_every=1)
    for name, nominal in (('omega', p.Omega0), ('v', d.V0), ('d', d.d0), ('T', d.T0),
                          ('W', p.W0), ('theta_dot', p.Omega0), ('surface_torque', d.T0)):
        # T0 is the torque the top drive applies (drilling-anchors section 6: -tau(0) = T0)
        assert np.max(np.abs(out[:, COLUMNS.index(name)] / nominal - 1)) < 1e-12, name
    np.testing.assert_allclose(out[:, U], d.V0 * out[:, 0], rtol=1e-12)
    _, om, tau = run.profile()
    assert np.max(np.abs(om / p.Omega0 - 1)) < 1e-14 and np.max(np.abs(tau / d.T0 + 1)) < 1e-13


def test_outputs_come_at_grid_times():
    run = ch.WaveRun(PAPER)
    out = run.run(0.5, out_every=3)
    k = np.arange(1, out.shape[0] + 1) * 3
    np.testing.assert_array_equal(out[:, 0], k * run.grid.dt)
    assert run.last[0, 0] == run.t == out[-1, 0]


def test_paper_start_is_untwisted_with_the_speed_ramp():
    p = PAPER
    run = ch.WaveRun(p, ch.build_grid(p), 'paper')
    x, om, tau = run.profile()
    np.testing.assert_allclose(om, p.Omega0 * (1 + p.dOmega0 * x / (p.L1 + p.L2)), rtol=1e-15)
    assert np.all(tau == 0.0)


# -- stability of the nominal state -------------------------------------------------------------
def coupled_chatter_roots(p):
    """Roots s (Im s > 0) of the linearised M2 at the nominal state: axial M s^2 dU = -K dd,
    bit (I2 s^2 + s Z_in(s)) dphi = -K_T dd, dd = (1 - e^{-s t_n0}) (dU - (V0 / Omega0) dphi),
    with K = eps1 zeta a nb, K_T = eps1 a^2 nb / 2 and Z_in the input impedance of pipe + BHA
    seen from the bit with the top held, Zc (Zp + Zc t1 t2) / (Zc t1 + Zp t2), t_j =
    tanh(s L_j / c). (The law's regularisations are saturated there: W, T depend on d only.)"""
    d = p.derived
    c, root = d.wave_speed, math.sqrt(p.G * p.alpha * p.rho)
    zp, zc = d.J1 * root, d.J2 * root
    K, KT = p.eps1 * p.zeta * p.a * p.nb, 0.5 * p.eps1 * p.a ** 2 * p.nb
    r, tau = d.V0 / p.Omega0, d.t_n0

    def G(s):
        t1, t2 = cmath.tanh(s * p.L1 / c), cmath.tanh(s * p.L2 / c)
        E, den = 1 - cmath.exp(-s * tau), zc * t1 + zp * t2
        return ((d.I2 * s * s * den + s * zc * (zp + zc * t1 * t2)) * (p.M * s * s + K * E)
                - p.M * s * s * KT * r * E * den)

    found = []
    for re in np.linspace(0.5, 20.0, 5):
        for im in np.linspace(30.0, 60.0, 7):
            x, _, ok, _ = fsolve(lambda x: [G(complex(*x)).real, G(complex(*x)).imag],
                                 [re, im], full_output=True, xtol=1e-13)
            s = complex(*x)
            if ok == 1 and abs(G(s)) < 1e-8 * abs(p.M * zc * s ** 3):
                found.append(s)
    return sorted(found, key=lambda s: -s.real)


@pytest.mark.parametrize('alpha', [1.0, 0.5])
def test_a_tiny_perturbation_of_nominal_grows_at_the_coupled_delay_root(alpha):
    """The 1e-9 perturbation grows at the real part of the fastest root of the linearised coupled
    model (9.24 /s at alpha = 1, 8.24 /s at 0.5), within 1 %. The axial-only root of
    `stability.axial_chatter_root` (8.13 /s) is its limit without the torsion: at alpha = 1 the
    fifth and sixth torsional modes (6.14, 7.40 Hz) straddle the 6.76 Hz chatter and raise the
    rate by 13.7 %; at alpha = 0.5 they are further away (1.4 %)."""
    p = params(alpha=alpha)
    run = ch.WaveRun(p, start='nominal', perturbation=1e-9)
    out = run.run(4.0, out_every=1)
    rate = measured_growth_rate(out[:, 0], out[:, V] / p.derived.V0 - 1)
    coupled = coupled_chatter_roots(p)[0]
    assert 40.0 < coupled.imag < 45.0                     # the 6.7 Hz axial chatter
    assert rate == pytest.approx(coupled.real, rel=0.01)
    axial = axial_chatter_root(p).real
    assert rate == pytest.approx(axial, rel=0.15)
    assert coupled.real == pytest.approx({1.0: 9.243, 0.5: 8.241}[alpha], abs=2e-3)


# -- alpha -> 0 ------------------------------------------------------------------------------------
def test_alpha_to_zero_matches_m1_with_the_series_stiffness():
    from drill_twin.analysis.metrics import summarize_run

    def stats(t, data, p):
        m = summarize_run(t, {n: data[:, i] for i, n in enumerate(COLUMNS)}, p)
        return np.array([m.dominant_frequency_hz, m.omega_max, m.stick_fraction])

    p1 = params(model='M1', M1_stiffness='series')
    if 'torsion_scheme' in p1.as_dict():
        p1 = p1.replace(torsion_scheme='elements')
    traj = Simulator(p1).run(100.0, 1e-3)
    p2 = params(alpha=0.01)
    out = ch.WaveRun(p2).run(100.0)
    np.testing.assert_allclose(stats(out[:, 0], out, p2), stats(traj.t, traj.data, p1), rtol=0.02)


# -- the bit solve ---------------------------------------------------------------------------------
def test_bit_solve_agrees_with_the_bracketed_solve():
    """On 4000 random bit steps across stick, slip, backward rotation and lift-off, from random
    guesses, `bit_solve` (Newton in asinh coordinates) returns the root the guaranteed bracketed
    solve returns (f(omega) increases: the root is unique), with W and T the law's values there."""
    rng = np.random.default_rng(1)
    law, M, W0 = law_vector(PAPER), PAPER.M, PAPER.W0
    for _ in range(4000):
        k = rng.choice([1e-4, 6.6e-4, 1e-3, 3e-3])
        m = k * 1274.2 + rng.choice([0.0, 22.5, 111.5])
        omega_star = rng.uniform(-5.0, 40.0)
        v_star = rng.choice([rng.uniform(-2e-3, 3e-2), rng.uniform(-3e-5, 3e-5)])
        d = rng.choice([0.0, rng.uniform(0.0, 3e-3)])
        guess_om = omega_star if rng.random() < 0.3 else rng.uniform(-1.0, 20.0)
        guess_v = v_star if rng.random() < 0.5 else rng.uniform(-1e-3, 2e-2)
        om, v, W, T = bit_solve(m, omega_star, M, v_star, W0, d, k, law, guess_om, guess_v)
        om_b, v_b, W_b, T_b = bit_bracketed(m, omega_star, M, v_star, W0, d, k, law,
                                            omega_star, v_star)
        assert om == pytest.approx(om_b, rel=1e-10, abs=1e-10)
        assert v == pytest.approx(v_b, rel=1e-10, abs=1e-13)
        W1, T1 = contact(d, om, v, law)[:2]
        assert T == pytest.approx(T1, rel=1e-8, abs=1e-6) and W == pytest.approx(W1, rel=1e-8)


def test_bit_solve_solves_the_element_kernels_bit_step_where_its_old_solver_did_not():
    """The element kernel's bit step m (omega_b - omega_0) = dt (F_el - T), M (v - v0) =
    dt (W0 - W) is `bit_solve` with omega_star = omega_0 + dt F_el / m. At this step of the pinned
    M1 run (t = 0.4724 s, the bit leaving a stick phase) the kernel's former solver (`solve_bit`,
    removed) stopped after its 200 iterations at omega_b = 0.0040217 rad/s, T = 6234.6 N m, a
    residual of 0.71 kg m^2 rad/s; the root, to the last digits, is the one below."""
    p = PAPER.replace(model='M1')
    law, M, W0, dt = law_vector(p), p.M, p.W0, 2e-4
    m, om0, v0 = 112.67, 0.004102249633603004, 1.0312561367091586e-05
    F_el, d = 2625.035765159664, 0.0010223191965729002
    om, v, W, T = bit_solve(m, om0 + dt * F_el / m, M, v0, W0, d, dt, law, om0, v0)
    assert om == pytest.approx(5.794965349782e-4, rel=1e-9)
    assert v == pytest.approx(4.682735239719e-6, rel=1e-9)
    assert T == pytest.approx(4609.578723270, rel=1e-9)
    assert W == pytest.approx(172692.8739611, rel=1e-9)
    W1, T1 = contact(d, om, v, law)[:2]
    assert abs(m * (om - om0) - dt * (F_el - T1)) < 1e-12 * m
    assert abs(M * (v - v0) - dt * (W0 - W1)) < 1e-12 * M * 1e-3


# -- the paper scenario ----------------------------------------------------------------------------
def test_paper_scenario_sticks_and_slips_on_the_fifth_mode():
    from drill_twin.analysis.metrics import summarize_run

    out = ch.WaveRun(PAPER).run(100.0)
    m = summarize_run(out[:, 0], {n: out[:, i] for i, n in enumerate(COLUMNS)}, PAPER)
    f5 = continuous_frequencies(PAPER, 5)[4]
    assert m.stick_fraction > 0.1 and m.severity > 1.0 and m.omega_min < PAPER.omega_stick
    assert abs(m.dominant_frequency_hz - 6.105) < 0.01 and abs(m.dominant_frequency_hz - f5) < 0.05
