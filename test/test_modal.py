"""Natural frequencies: M2 against the paper's six modes and their convergence in N1; M1."""
import math

import numpy as np
import pytest

from drill_twin.model.modal import continuous_frequencies, natural_frequencies
from drill_twin.model.params import load_params

# NOTES.md "Numbers an implementation must reproduce" (4 decimals printed)
PAPER_MODES = np.array([0.4534, 1.7108, 3.1781, 4.6768, 6.1440, 7.4014])


@pytest.fixture(scope='module')
def paper():
    return load_params()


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
