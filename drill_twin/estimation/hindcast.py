"""The string's past from the surface: Riemann invariants propagated down (exact, lossless).

With x downward, the up-going invariant up = omega + tau / Z and the down-going one down = omega -
tau / Z (`drill_twin.model.schemes.characteristics`) at the top follow from the surface measurement
alone: tau(0) = -tau_s (tau_s the torque the top drive delivers into the string, as a torque sub
reads it), so

    up_0(t) = omega_TD - tau_s / Z_p,     down_0(t) = omega_TD + tau_s / Z_p.

Both travel unchanged at c along each section (the sideways problem of the wave equation is well
posed: Cauchy data at x = 0 fix the field inside, delayed by the travel time). On the grid of
`characteristics.build_grid` (h = dx / c, n1 = L1 / dx and n2 = L2 / dx whole steps) the pipe
invariants at the joint at step s are up_0[s + n1] and down_0[s - n1]; continuity of omega and tau
across the joint gives the BHA's (``up_J``, ``down_J`` below), and the bit at step i sees
up_J[i + n2], down_J[i - n2]:

    omega_b(i) = (up_b + down_b) / 2,   T(i) = Z_c (down_b - up_b) / 2 - I2 omega_b'(i)

(the bit boundary G J2 Phi_x = -T - I2 omega_b'). The bit at step i is known once the surface has
been measured up to step i + n1 + n2: the hindcast lags by T = (L1 + L2) / c. Exact to round-off
when the samples lie on the grid; otherwise the surface is linearly interpolated onto it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drill_twin.model.schemes.characteristics import WaveGrid, build_grid
from drill_twin.model.params import Params

__all__ = ['surface_invariants', 'resample', 'joint_invariants', 'bit_hindcast', 'Hindcast',
           'hindcast', 'profile_at', 'string_grid']


def string_grid(p: Params) -> WaveGrid:
    """Return the characteristic grid of `p` (one bit sub-step): the twin's (`build_grid`)."""
    return build_grid(p, p.wave_dt, 1)


def surface_invariants(theta_dot: np.ndarray, surface_torque: np.ndarray, Z_p: float
                       ) -> tuple[np.ndarray, np.ndarray]:
    """(up_0, down_0) [rad/s] at the top from the top-drive speed [rad/s] and tau_s [N m]."""
    w = np.asarray(theta_dot, dtype=np.float64)
    q = np.asarray(surface_torque, dtype=np.float64) / Z_p
    return w - q, w + q


def resample(t: np.ndarray, x: np.ndarray, t0: float, h: float) -> np.ndarray:
    """`x` sampled at `t` [s], linearly interpolated at t0 + j h for every j within t's span."""
    n = int(np.floor((t[-1] - t0) / h + 1e-9)) + 1
    return np.interp(t0 + h * np.arange(n), t, x)


def joint_invariants(up0: np.ndarray, down0: np.ndarray, n1: int, Z_p: float, Z_c: float
                     ) -> tuple[np.ndarray, np.ndarray]:
    """(up_J, down_J) of the BHA at the joint, steps s = n1 .. len - 1 - n1 (index s - n1)."""
    n = up0.size - 2 * n1
    if n <= 0:
        return np.empty(0), np.empty(0)
    up1, down1 = up0[2 * n1:], down0[:n]
    omega = 0.5 * (up1 + down1)
    tau_z = 0.5 * Z_p / Z_c * (up1 - down1)
    return omega + tau_z, omega - tau_z


@dataclass(frozen=True, eq=False)
class Hindcast:
    """The bit on the grid, steps first .. first + len - 1 (time t0 + step h).

    Attributes
    ----------
    first : int
        Grid step of the first entry (n1 + n2: the bit needs T of history before it).
    omega, T : numpy.ndarray
        Bit speed [rad/s] and torque on bit [N m].
    down, up : numpy.ndarray
        The invariants arriving at and leaving the bit [rad/s].
    down_joint : numpy.ndarray
        The BHA's down-going invariant leaving the joint, steps n1 .. (index s - n1).
    """

    first: int
    omega: np.ndarray
    T: np.ndarray
    down: np.ndarray
    up: np.ndarray
    down_joint: np.ndarray


def bit_hindcast(up0: np.ndarray, down0: np.ndarray, grid: WaveGrid) -> Hindcast:
    """Return the bit from the surface invariants on the grid (module docstring)."""
    n1, n2 = grid.n_pipe, grid.n_bha
    upJ, downJ = joint_invariants(up0, down0, n1, grid.Z_pipe, grid.Z_bha)
    n = upJ.size - 2 * n2
    if n <= 0:
        empty = np.empty(0)
        return Hindcast(n1 + n2, empty, empty, empty, empty, downJ)
    up_b, down_b = upJ[2 * n2:], downJ[:n]
    omega = 0.5 * (up_b + down_b)
    T = 0.5 * grid.Z_bha * (down_b - up_b)
    if grid.I2 > 0.0:
        # BDF2's derivative, the twin's own bit scheme: (3 w_i - 4 w_i-1 + w_i-2) / (2 h)
        rate = np.zeros(n)
        if n > 2:
            rate[2:] = (3.0 * omega[2:] - 4.0 * omega[1:-1] + omega[:-2]) / (2.0 * grid.dt)
            rate[:2] = rate[2]
        T = T - grid.I2 * rate
    return Hindcast(n1 + n2, omega, T, down_b, up_b, downJ)


def hindcast(t: np.ndarray, theta_dot: np.ndarray, surface_torque: np.ndarray, p: Params,
             grid: WaveGrid | None = None) -> tuple[np.ndarray, Hindcast]:
    """(grid times [s], `Hindcast`) from surface samples at `t` [s] (uniform or not)."""
    grid = string_grid(p) if grid is None else grid
    up0, down0 = surface_invariants(theta_dot, surface_torque, grid.Z_pipe)
    t = np.asarray(t, dtype=np.float64)
    a = resample(t, up0, t[0], grid.dt)
    b = resample(t, down0, t[0], grid.dt)
    return t[0] + grid.dt * np.arange(a.size), bit_hindcast(a, b, grid)


def profile_at(up0: np.ndarray, down0: np.ndarray, grid: WaveGrid, step: int
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x [m], omega [rad/s], tau [N m]) along the string at grid step `step`, x down.

    Needs the surface up to step + n1 + n2 (and from step - n1 - 2 n2): the profile T behind
    the newest sample, as the twin's `profile` gives it (tau = G J Phi_x; -tau(0) = tau_s).
    """
    n1, n2 = grid.n_pipe, grid.n_bha
    Zp, Zc = grid.Z_pipe, grid.Z_bha
    i = np.arange(n1 + 1)
    up_p, down_p = up0[step + i], down0[step - i]
    upJ, downJ = joint_invariants(up0, down0, n1, Zp, Zc)
    j = np.arange(1, n2 + 1)
    s = step - n1   # index of the joint at `step` in upJ / downJ
    up_c, down_c = upJ[s + j], downJ[s - j]
    omega = np.concatenate((0.5 * (up_p + down_p), 0.5 * (up_c + down_c)))
    tau = np.concatenate((0.5 * Zp * (up_p - down_p), 0.5 * Zc * (up_c - down_c)))
    return grid.x, omega, tau
