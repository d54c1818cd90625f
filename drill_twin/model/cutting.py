"""Depth of cut from the advection of the rock surface under the blades, eqs. (7)-(9) of the paper.

The soil profile L_s(eta, t) over one blade sector eta in [0, 2 pi / nb] (eta = 0 just behind a
blade) obeys dL_s/dt + omega dL_s/deta = 0 with the inflow rules (8): turning forward, the surface
entering behind the blade is max(U, L_s(2 pi / nb)) (the blade cuts down to the bit position U, or
passes over rock it does not reach); turning backward, the surface is carried round unchanged. The
depth of cut (NOTES.md erratum 2) is d = max(L_s(0) - L_s(2 pi / nb), 0): zero while turning
backward. The kernels read the depth ahead of the blades (`depth_ahead`) and switch it off by the
sign of the bit speed they solve for (`bit_solve.bit_solve_switched`), not of the speed at the
start of the step. Positions are positive into the rock [m]; angles in [rad].

Two schemes solve the same equation:

* ``characteristic`` (default): the exact solution. Along characteristics
  L_s(eta, t) = h(phi(t) - eta) with h the rock surface fixed to the rock, periodic over the sector.
  The surface is stored at N2 rock-fixed angles; each node is cut when a blade sweeps past it
  turning forward, to the bit position at that instant. No CFL limit and no numerical diffusion;
  linear interpolation between nodes.
* ``upwind``: first-order upwind finite volumes on N2 + 1 nodes in the blade frame, sub-cycled so
  that |omega| dt <= deta; it converges to the characteristic solution as N2 grows, and equals it
  exactly at CFL 1.

Both keep the nominal linear profile (16) exactly. The functions are numba-compiled for the kernel.
The surface state is `surf` (float64 array) and `cut` = [h_pre, k_pre] (characteristic scheme: the
value the last node a blade swept had before it was cut, and that node's unwrapped index).
"""
from __future__ import annotations

import math

import numpy as np

from drill_twin.model._jit import njit

__all__ = ['CHARACTERISTIC', 'UPWIND', 'SCHEMES', 'initial_surface', 'depth_of_cut',
           'advance_surface', 'depth_ahead',
           'surface_ahead', 'surface_slope']

CHARACTERISTIC, UPWIND = 0, 1
SCHEMES = {'characteristic': CHARACTERISTIC, 'upwind': UPWIND}
_NO_NODE = -1.0e18  # k_pre before any node was swept


def initial_surface(scheme: int, n2: int, sector: float, phi0: float, u0: float, d0: float):
    """Return the linear profile (16), L_s(eta) = u0 - d0 eta / sector, as the scheme stores it.

    Parameters
    ----------
    scheme : int
        CHARACTERISTIC or UPWIND.
    n2 : int
        Nodes over one sector.
    sector : float
        2 pi / nb [rad].
    phi0 : float
        Bit angle at the start [rad].
    u0 : float
        Bit position at the start [m].
    d0 : float
        Depth of cut of the profile [m].

    Returns
    -------
    surf : ndarray
    cut : ndarray
        [h_pre, k_pre].
    """
    cut = np.array([0.0, _NO_NODE])
    if scheme == UPWIND:
        eta = np.arange(n2 + 1) * (sector / n2)
        return u0 - d0 * eta / sector, cut
    dtheta = sector / n2
    k0 = math.ceil(phi0 / dtheta)
    k = k0 + np.arange(n2)             # the next n2 nodes at or ahead of the blade
    eta = phi0 + sector - k * dtheta   # in (0, sector]: how far behind the blade they lie
    surf = np.empty(n2)
    surf[np.mod(k, n2).astype(np.int64)] = u0 - d0 * eta / sector
    # The node just behind the blade has been cut already; before that it held the profile one
    # sector further on, which is what the blade meets between that node and the next.
    cut[:] = u0 - d0 * (phi0 - (k0 - 1) * dtheta + sector) / sector, k0 - 1
    return surf, cut


@njit
def surface_ahead(scheme, surf, cut, sector, phi):
    """Height of the uncut rock the blade meets at bit angle phi [rad]: L_s(2 pi / nb) [m]."""
    if scheme == UPWIND:
        return surf[surf.shape[0] - 1]
    n2 = surf.shape[0]
    x = phi / (sector / n2)
    k = math.floor(x)
    frac = x - k
    left = cut[0] if (k == cut[1] and frac > 0.0) else surf[int(k % n2)]
    return (1.0 - frac) * left + frac * surf[int((k + 1) % n2)]


@njit
def depth_of_cut(scheme, surf, cut, sector, phi, omega, u):
    """Depth of cut per blade d [m] for bit angle phi [rad], speed omega [rad/s], position u [m]."""
    if omega < 0.0:
        return 0.0
    return depth_ahead(scheme, surf, cut, sector, phi, u)


@njit
def depth_ahead(scheme, surf, cut, sector, phi, u):
    """Geometric depth of the uncut rock ahead of the blades, max(u - L_s(2 pi / nb), 0) [m].

    The depth of cut of a bit turning forward; the kernels switch it off while the bit turns
    backward at the end of their implicit step (`bit_solve.bit_solve_switched`).
    """
    return max(u - surface_ahead(scheme, surf, cut, sector, phi), 0.0)


def surface_slope(scheme, surf, cut, sector, phi):
    """Slope dh/dtheta of the uncut rock the blade meets [m/rad] (d'(t) = v - omega h')."""
    if scheme == UPWIND:
        n2 = surf.shape[0] - 1
        return -(surf[n2] - surf[n2 - 1]) / (sector / n2)
    n2 = surf.shape[0]
    k = math.floor(phi / (sector / n2))
    left = cut[0] if (k == cut[1] and phi > k * (sector / n2)) else surf[int(k % n2)]
    return (surf[int((k + 1) % n2)] - left) / (sector / n2)


@njit
def advance_surface(scheme, surf, cut, sector, phi_old, phi_new, u_old, u_new):
    """Move the surface while the bit turns phi_old -> phi_new [rad], moves u_old -> u_new [m]."""
    if phi_new == phi_old:
        return
    if scheme == CHARACTERISTIC:
        if phi_new < phi_old:  # turning backward: the rock surface stays as it is
            return
        n2 = surf.shape[0]
        dtheta = sector / n2
        k = math.ceil(phi_old / dtheta)
        span = phi_new - phi_old
        while k * dtheta < phi_new:  # nodes swept this step, phi_old <= theta_k < phi_new
            slot = int(k % n2)
            u_cut = u_old + (k * dtheta - phi_old) / span * (u_new - u_old)
            cut[0], cut[1] = surf[slot], k
            if u_cut > surf[slot]:
                surf[slot] = u_cut
            k += 1
        return
    n2 = surf.shape[0] - 1
    deta = sector / n2
    # Courant number |c| <= 1 (a round-off excess of 1e-12 is kept in one sub-step: CFL 1 is exact)
    n_sub = int(math.ceil(abs(phi_new - phi_old) / deta * (1.0 - 1e-12)))
    c = (phi_new - phi_old) / (n_sub * deta)
    for j in range(n_sub):
        if c > 0.0:
            for i in range(n2, 0, -1):
                surf[i] -= c * (surf[i] - surf[i - 1])
            u = u_old + (j + 1) / n_sub * (u_new - u_old)
            surf[0] = max(u, surf[n2])
        else:
            for i in range(n2):
                surf[i] -= c * (surf[i + 1] - surf[i])
            surf[n2] = surf[0]
