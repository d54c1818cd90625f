"""Depth of cut from the advection (7)-(9): off bottom, backward rotation, the nominal profile, and
the upwind scheme converging to the exact (characteristic) solution."""
import math

import numpy as np
import pytest

from drill_twin.model.cutting import (CHARACTERISTIC, UPWIND, advance_surface, depth_of_cut,
                                      initial_surface, surface_ahead)
from drill_twin.model.params import load_params

P = load_params()
SECTOR, D0, V0, OMEGA0 = P.derived.sector, P.derived.d0, P.derived.V0, P.Omega0
SCHEMES = [CHARACTERISTIC, UPWIND]


def drive(scheme, n2, phi, u, u_profile=None):
    """Move the surface along the bit path (phi[k], u[k]) from the profile (16) cut at u_profile
    (default u[0]); return d at each sample and the final surface."""
    u_profile = u[0] if u_profile is None else u_profile
    surf, cut = initial_surface(scheme, n2, SECTOR, phi[0], u_profile, D0)
    d = np.empty(len(phi))
    d[0] = depth_of_cut(scheme, surf, cut, SECTOR, phi[0], 1.0, u[0])
    for k in range(1, len(phi)):
        advance_surface(scheme, surf, cut, SECTOR, phi[k - 1], phi[k], u[k - 1], u[k])
        omega = (phi[k] - phi[k - 1])
        d[k] = depth_of_cut(scheme, surf, cut, SECTOR, phi[k], omega, u[k])
    return d, surf


@pytest.mark.parametrize('scheme', SCHEMES)
@pytest.mark.parametrize('cfl', [1.0, 0.37])
def test_nominal_linear_profile_is_steady(scheme, cfl):
    n2 = 64
    dt = cfl * SECTOR / n2 / OMEGA0
    t = np.arange(2000) * dt               # many sectors at CFL < 1 and at exactly 1
    phi0 = -24.56                          # any start angle: the nominal M1 bit is twisted back
    d, _ = drive(scheme, n2, phi0 + OMEGA0 * t, V0 * t)
    np.testing.assert_allclose(d, D0, rtol=1e-9)


@pytest.mark.parametrize('scheme', SCHEMES)
def test_off_bottom_the_profile_translates_unchanged_and_d_is_zero(scheme):
    n2 = 64
    steps = 3 * n2                         # three sectors at CFL 1 (upwind is then an exact shift)
    phi = np.arange(steps + 1) * SECTOR / n2
    u = np.full(steps + 1, -0.01)          # bit 10 mm above the rock
    surf0, _ = initial_surface(scheme, n2, SECTOR, phi[0], 0.0, D0)
    d, surf = drive(scheme, n2, phi, u, u_profile=0.0)
    assert np.all(d == 0.0)
    # After whole sectors the profile is back where it started relative to the blade, to round-off.
    # The step of the last cut sits at the blade (eta = 0 = sector): upwind identifies both ends
    # (rule 8), so there it keeps one side of the step; the characteristic scheme keeps it in the
    # rock.
    inner = slice(None) if scheme == CHARACTERISTIC else slice(1, -1)
    np.testing.assert_allclose(surf[inner], surf0[inner], rtol=1e-12, atol=0)
    if scheme == UPWIND:
        assert surf[0] == surf[-1]


@pytest.mark.parametrize('scheme', SCHEMES)
def test_backward_rotation_cuts_nothing_and_moves_the_profile_back(scheme):
    n2 = 64
    back = -np.arange(n2 // 4 + 1) * SECTOR / n2       # a quarter sector backward at CFL 1
    u = np.full(back.size, 0.5e-3)                    # bit deep in the rock
    surf0, cut0 = initial_surface(scheme, n2, SECTOR, 0.0, 0.0, D0)
    d, surf = drive(scheme, n2, back, u, u_profile=0.0)
    assert np.all(d[1:] == 0.0)
    # the blade now meets the rock it had passed: the profile seen from the blade moved back
    ahead = surface_ahead(scheme, surf, cut0, SECTOR, back[-1])
    if scheme == CHARACTERISTIC:
        np.testing.assert_array_equal(surf, surf0)   # the rock itself is untouched
    else:
        assert surf[-1] == surf[0]                     # inflow rule (8) for omega < 0
    # the blade now meets what was a quarter sector behind it: L_s(sector / 4) = -d0 / 4
    assert ahead == pytest.approx(-D0 / 4, rel=1e-12)


def stick_slip_path(n, dt):
    """A bit path with slip, a stick phase and backward rotation (omega = Omega0 (1 + 1.6 sin))."""
    t = np.arange(n) * dt
    f = 0.9
    phi = OMEGA0 * (t - 1.6 * np.cos(2 * math.pi * f * t) / (2 * math.pi * f))
    u = V0 * t + 0.3e-3 * np.sin(2 * math.pi * 2.3 * t)
    return phi - phi[0], u


def test_upwind_converges_to_the_characteristic_solution():
    dt = 2e-5
    phi, u = stick_slip_path(int(3.0 / dt), dt)       # 3 s, omega in [-0.6, 2.6] Omega0
    exact, _ = drive(CHARACTERISTIC, 8192, phi, u)
    errors = []
    for n2 in (32, 128, 512):
        d, _ = drive(UPWIND, n2, phi, u)
        errors.append(np.mean(np.abs(d - exact)) / D0)
    # Upwind is first order on smooth profiles, but the cut surface has steps (where a blade stopped
    # or reversed), and there its L1 error falls as N2^-1/2: at least a factor 4^0.4 per 4x N2.
    assert errors[1] < 0.58 * errors[0] and errors[2] < 0.58 * errors[1]
    coarse, _ = drive(CHARACTERISTIC, 64, phi, u)     # the exact scheme is already close at N2 = 64
    assert np.mean(np.abs(coarse - exact)) / D0 < errors[1]
