"""The bit-rock law: the nominal point, its derivatives, backward rotation and bit bounce."""
import numpy as np
import pytest

from drill_twin.model.bit_rock import contact, forces, law_vector
from drill_twin.model.params import load_params


@pytest.fixture(scope='module')
def paper():
    return load_params()


def test_nominal_point_gives_w0_and_t0(paper):
    d = paper.derived
    W, T = contact(d.d0, paper.Omega0, d.V0, law_vector(paper))[:2]
    assert W == pytest.approx(paper.W0, rel=1e-14)   # the regularisations are 1 to round-off
    assert T == pytest.approx(d.T0, rel=1e-14)


@pytest.mark.parametrize('omega, v', [(14.42, 9e-3), (0.05, 2e-6), (-0.03, -4e-6), (1e-3, 1e-5)])
def test_derivatives_match_finite_differences(paper, omega, v):
    law = law_vector(paper)
    d = 0.8e-3
    W, T, W_om, W_v, T_om, T_v = contact(d, omega, v, law)
    hw, hv = 1e-7 * paper.c3, 1e-7 * paper.c1   # far below the regularisation scales

    def wt(om, vv):
        return np.array(contact(d, om, vv, law)[:2])
    fd = [(wt(omega + hw, v) - wt(omega - hw, v)) / (2 * hw),
          (wt(omega, v + hv) - wt(omega, v - hv)) / (2 * hv)]
    scale_w, scale_t = paper.W0, paper.derived.T0   # absolute floors for derivatives that vanish
    assert W_om == pytest.approx(fd[0][0], rel=1e-5, abs=1e-9 * scale_w / hw)
    assert T_om == pytest.approx(fd[0][1], rel=1e-5, abs=1e-9 * scale_t / hw)
    assert W_v == pytest.approx(fd[1][0], rel=1e-5, abs=1e-9 * scale_w / hv)
    assert T_v == pytest.approx(fd[1][1], rel=1e-5, abs=1e-9 * scale_t / hv)


def test_backward_rotation_cuts_nothing_and_friction_opposes_it(paper):
    p = paper
    W, T = forces(1e-3, -2.0, 1e-3, p)       # turning backward (20 c2), pressed on the rock
    flat = p.a * p.l * p.nb
    assert W == pytest.approx(p.sigma2 * flat, rel=1e-9)   # contact strength sigma2, no cutting
    assert T == pytest.approx(-0.5 * p.a * p.mu * p.gamma * p.sigma2 * flat, rel=1e-6)


def test_bit_bounce_releases_the_wearflat(paper):
    p = paper
    W, T = forces(0.0, p.Omega0, -1e-3, p)   # moving up, cutters out of the rock
    assert abs(W) < 1e-30 and abs(T) < 1e-30
    W, _ = forces(0.5e-3, p.Omega0, -1e-3, p)
    assert W == pytest.approx(p.eps1 * p.zeta * p.a * 0.5e-3 * p.nb, rel=1e-12)  # cutting only
