"""Natural frequencies: M2 against the paper's six modes and their convergence in N1; M1; the
continuous string with the bit inertia, which the characteristics solver steps."""
import math

import numpy as np
import pytest

from drill_twin.model.modal import continuous_frequencies, natural_frequencies
from drill_twin.model.params import load_params

# NOTES.md "Numbers an implementation must reproduce" (4 decimals printed)
PAPER_MODES = np.array([0.4534, 1.7108, 3.1781, 4.6768, 6.1440, 7.4014])


@pytest.fixture(scope='module')
def paper():
    """The paper's parameters with the element chain (whose modes converge in N1)."""
    return load_params(overrides={'torsion_scheme': 'elements'})


def test_continuous_m2_frequencies_solve_the_interface_equation(paper):
    # The printed values are rounded to 1e-4 Hz: agreement to half a unit of the last digit.
    np.testing.assert_allclose(continuous_frequencies(paper), PAPER_MODES, atol=0.5e-4)


def test_m2_six_modes_within_half_a_percent_at_n1_64(paper):
    f = natural_frequencies(paper, 6)
    assert paper.N1 == 64
    np.testing.assert_allclose(f, PAPER_MODES, rtol=5e-3)
    assert np.all(f < continuous_frequencies(paper))  # lumped inertia: converges from below


def test_m2_modes_converge_at_second_order_in_n1(paper):
    exact = continuous_frequencies(paper)
    errors = [np.max(np.abs(natural_frequencies(paper.replace(N1=n), 6) / exact - 1))
              for n in (64, 128, 256)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert errors[0] > errors[1] > errors[2]
    np.testing.assert_allclose(orders, 2.0, atol=0.1)  # linear elements: error ~ h^2


def test_m2_frequencies_scale_with_wave_speed_when_bit_inertia_vanishes(paper):
    # I2 = (1 - alpha) I: with I = 0 the only change with alpha is c -> c / sqrt(alpha).
    base = paper.replace(I=1e-12)
    f1 = natural_frequencies(base, 6)
    f04 = natural_frequencies(base.replace(alpha=0.4), 6)
    np.testing.assert_allclose(f04, f1 / math.sqrt(0.4), rtol=1e-9)


@pytest.mark.parametrize('stiffness, expected', [('printed', 0.3247), ('series', 0.4488)])
def test_m1_frequency_is_sqrt_c_over_i(paper, stiffness, expected):
    p = paper.replace(model='M1', M1_stiffness=stiffness)
    f = natural_frequencies(p)
    assert f.shape == (1,)
    assert f[0] == pytest.approx(math.sqrt(p.derived.C / p.I) / (2 * math.pi), rel=1e-12)
    assert f[0] == pytest.approx(expected, abs=0.5e-4)


@pytest.mark.parametrize('alpha', [0.8, 0.4, 0.1])
def test_continuous_frequencies_with_the_bit_inertia_are_the_chains_limit(paper, alpha):
    # The chain carries I2 = (1 - alpha) I at the bit: at N1 = 1024 (error ~ 1e-5, second order)
    # it agrees with the roots of the interface equation with the bit inertia.
    p = paper.replace(alpha=alpha)
    exact = continuous_frequencies(p, 6, I2=p.derived.I2)
    chain = natural_frequencies(p.replace(N1=1024), 6)
    np.testing.assert_allclose(chain, exact, rtol=5e-5)
    assert np.all(chain < exact)
    assert not np.allclose(exact, continuous_frequencies(p, 6), rtol=1e-3)   # I2 matters


def test_a_heavy_bit_holds_the_bit_end(paper):
    # I2 -> infinity: both ends held, sin a1 cos a2 + r cos a1 sin a2 = 0; with a uniform string
    # (J1 = J2) the first root is pi c / (L1 + L2), i.e. c / (2 (L1 + L2)) Hz.
    p = paper.replace(r_co=paper.r_po, r_ci=paper.r_pi)
    f = continuous_frequencies(p, 1, I2=1e12)[0]
    assert f == pytest.approx(p.derived.wave_speed / (2 * (p.L1 + p.L2)), rel=1e-9)


def test_characteristics_modes_are_the_continuous_ones_with_the_bit_inertia(paper):
    p = paper.replace(torsion_scheme='characteristics', alpha=0.8)
    np.testing.assert_array_equal(natural_frequencies(p, 6),
                                  continuous_frequencies(p, 6, I2=p.derived.I2))
    from drill_twin.model.schemes.characteristics import build_grid

    g = build_grid(p, p.wave_dt)
    f = natural_frequencies(p)
    cells = g.n_pipe + g.n_bha                # one mode per cell (342 at alpha = 0.8) ...
    assert f.shape == (cells,) == (342,)
    nyquist = 0.5 / g.dt                       # ... those below the grid's Nyquist frequency
    assert f[-1] < nyquist < continuous_frequencies(p, cells + 1, I2=p.derived.I2)[-1]
