"""A test that can tell: a still, pre-twisted string whose torque the cutting face can bear.

M2 at alpha = 1 (the bit boundary is algebraic: omega_b = down_in - T / Z_c). The string is at
rest (omega = 0 everywhere, the top held still) and twisted to carry a uniform torque T_s; the
bit sits on the nominal rock profile with the depth of cut d0 ahead of its blades. With the
paper's inflow rule (8) (no depth of cut while the bit turns backward), the law's torque at
omega = 0 spans [T(0-), T(0+)] = [0, a^2 nb eps1 d0 / 4] (the friction term vanishes at 0), so
for 0 < T_s < a^2 nb eps1 d0 / 4 the exact solution is the bit held at omega_b = 0, T = T_s, no
wave emitted: nothing moves (the axial speed settles at the c1-regularised wearflat value).

The twin as it stands switches the depth of cut on the sign of omega at the *start* of the step:
it cannot hold the bit there and chatters between a small backward creep (d on, omega < 0) and a
forward spike (d off), emitting waves into the string. The first test fails there (omega alternates
between -1e-3 and +2e-2 rad/s, half the steps backward, the bit walking forward 0.01 rad in 1 s).
"""
import numpy as np

from drill_twin.model.schemes import characteristics as ch
from drill_twin.model.cutting import CHARACTERISTIC, initial_surface
from drill_twin.model.params import load_params
from drill_twin.model.signals import COLUMNS

OMEGA, TORQUE, PHI = COLUMNS.index('omega'), COLUMNS.index('T'), COLUMNS.index('phi')


def _held_run(fraction, seconds=1.0):
    p = load_params()          # M2, alpha = 1, nb = 4
    d = p.derived
    grid = ch.build_grid(p)
    T_cap = 0.25 * p.a ** 2 * p.nb * p.eps1 * d.d0            # T(d0, 0+) [N m]
    T_s = fraction * T_cap
    x = grid.x
    omega, tau = np.zeros(x.size), np.full(x.size, -T_s)      # still, carrying T_s downward
    U0 = 0.0
    surf, cut = initial_surface(CHARACTERISTIC, p.N2, d.sector, 0.0, U0, d.d0)
    axial = np.array([0.0, U0, 0.0, d.d0, p.W0, T_s])
    state = ch._state_from_profile(grid, omega, tau, 0.0, axial, surf, cut, 0.0, 0.0)
    run = ch.WaveRun(p, grid)
    run.state = state
    run.command = 0.0                                          # top held still
    run.step(0)
    out = run.run(seconds, out_every=1)
    return out, T_s, ch.string_energy(state)


def test_bit_held_at_zero_under_a_bearable_torque():
    out, T_s, _ = _held_run(0.5)
    om = out[:, OMEGA]
    # the exact solution: omega_b = 0 at every step, the bit angle unchanged, T = T_s
    assert np.max(np.abs(om)) < 1e-9, f'bit not held: omega in [{om.min():.3g}, {om.max():.3g}]'
    assert np.max(np.abs(out[:, PHI])) < 1e-9
    assert np.allclose(out[:, TORQUE], T_s, rtol=1e-6)


def test_no_backward_creep_under_a_bearable_torque():
    out, _, _ = _held_run(0.9)
    assert np.mean(out[:, OMEGA] < 0.0) == 0.0
