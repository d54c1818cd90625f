"""A real well's past from the surface: the twin's own node relations, marched down node by node.

The twin's well scheme (`drill_twin.model.schemes.well_characteristics`) is, at node i and step
n, with b = down[i - 1](n - 1) arriving from above and a = up[i + 1](n - 1) from below,

    A_i omega_i(n) = Z_u b + Z_d a + F_i(n),  up[i](n) = 2 omega_i - b,  down[i](n) = 2 omega_i - a

(A_i = Z_u + Z_d + D_i, D_i the node's damping, F_i its side friction). Read sideways, the same
relations give the node below from the node above: the up-going wave node i emitted at step n
is what node i - 1 received at step n + 1, so node i's speed is

    omega_i(n) = (up[i](n) + b) / 2,

and once F_i(n) is known, its relation gives the wave that arrived from below,
a = (A_i omega_i - Z_u b - F_i) / Z_d, and what it sent down, 2 omega_i - a: node i + 1 is then
known at step n from node i at steps n + 1 and n - 1. Starting from the top node, whose speed and
string torque are the surface measurement (tau_s = Z_d (omega - a) + D_0 omega - F_0), each node
down lags one step more: the bit, node N, lags N steps, the travel time T. The friction law is
Aarsnes & Shor's set-valued one, as the twin solves it:

* a node that turns (omega_i(n) != 0) takes F = -limit sign(omega) exactly, the limit being
  the static f_s dx if the node turned slower than omega_th at step n - 1, the dynamic
  ratio f_s dx otherwise (so dynamic friction above omega_th and the braking static limit in
  0 < |omega| < omega_th are both exact);
* a **stuck** node (omega = 0 with a limit > 0) takes whatever torque holds it, |F| <= f_s dx:
  the wave from below is then only bounded, not known. A stuck point reflects every wave from
  below (nothing below it reaches the surface while it holds), so the march marks the wave it
  cannot know NaN and the NaN spreads down exactly over the domain of dependence (one step
  earlier and one later per node down): the bit is invalid over every time a stuck point above
  it could have influenced, and exact everywhere else. ``hidden`` marks those NaN apart from
  the start-up's (the march needs N steps of history at the bit; one more per node where the
  friction limit depends on the speed one step before it, unknown at the first step).

With measured data a speed is never exactly zero: a node is taken stuck where |omega| <= `tol`
[rad/s] (a caller sets it above the noise of the reconstructed speeds; the exact tests use 1e-9
Omega0). A slow slip inside the band is flagged too (uncertain, never a confident number).

The top node: speed mode (ideal drive) and inertia drive as the twin's (`advance_well`), the top
node's own friction and damping included; a stuck top under the inertia drive hides the string.
The bit node: off bottom the twin's free end (its half cell's friction and damping, I2 by
backward Euler), the torque reported the bit-rock torque left over from the node's balance
(0 off bottom to round-off wherever the bit slides; NaN where it is stuck); on bottom the
paper's bit (no friction or damping on its half cell), T = Z_u (b - omega) - I2 omega'
(BDF2's derivative, as `hindcast.bit_hindcast`; one bit sub-step).

`WellMarch` holds the marching front (each node's last two down-going waves and last speed), so a
stream is fed in any pieces and gives the same numbers as the whole of it at once; with
``profile=True`` it keeps each node's speed and cell torque over the last T for `profile`.
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from drill_twin.model._jit import njit
from drill_twin.model.params import Params
from drill_twin.model.schemes.base import TOP_DAMPER, TOP_INERTIA, TOP_SPEED
from drill_twin.model.schemes.well_characteristics import well_of
from drill_twin.model.well import WellGrid, grid_arrays

__all__ = ['WellMarch', 'march', 'march_hindcast', 'well_grid', 'top_mode_of']


def well_grid(p: Params) -> WellGrid:
    """Return the twin's grid of the parameters' well (the paper string as a well without one)."""
    return grid_arrays(well_of(p), p.wave_dt)


def top_mode_of(p: Params) -> int:
    """Return the twin's top mode: TOP_INERTIA for the inertia drive, else TOP_SPEED."""
    return TOP_INERTIA if p.top_drive == 'inertia' else TOP_SPEED


@njit
def _friction(om, om_prev, Fs, Fd, th, tol):
    """Return (F, known) of a node turning at `om` (`om_prev` one step before) [N m]."""
    if Fs <= 0.0 and Fd <= 0.0:
        return 0.0, True
    if not math.isfinite(om):
        return math.nan, False
    if abs(om) <= tol:            # stuck (or within the band of it): held by |F| <= Fs
        return math.nan, False
    if Fs == Fd:
        lim = Fs
    elif not math.isfinite(om_prev):
        return math.nan, False
    else:
        lim = Fs if abs(om_prev) < th else Fd
    return (-lim if om > 0.0 else lim), True


@njit
def march(w_top, s_top, Zu, Zd, Fs, Fd, D, th, tol, I2, dt, on_bottom, top_mode, dn_old, dn_new,
          h_old, h_new, om_prev, h_prev, bit_prev, top, out_om, out_T, out_hidden, prof_om,
          prof_tau, step0):
    """Advance the front by one top step per sample of `w_top`, `s_top` (speed, tau_s); in place.

    Writes the bit at step j - N for the sample of step j (out_om, out_T [rad/s, N m]; NaN where
    unknown, out_hidden True where a stuck point hides it). State per node: dn_old / dn_new its
    down-going waves two and one steps back (h_*: hidden flags), om_prev its last speed (h_prev),
    bit_prev the bit's two last speeds, top [the top's last speed]; prof_om / prof_tau ring
    buffers (rows nodes, columns steps mod their width; width 0: not kept); step0 the top step of
    sample 0.
    """
    N = Zu.shape[0] - 1
    R = prof_om.shape[1]
    keep = R > 0
    for k in range(w_top.shape[0]):
        J = step0 + k
        # -- top node: the measured speed and string torque --------------------------------
        w, s = w_top[k], s_top[k]
        if top_mode == TOP_DAMPER or (Fs[0] <= 0.0 and Fd[0] <= 0.0):
            F0, known = 0.0, True
        elif top_mode == TOP_SPEED and w == 0.0:
            F0, known = 0.0, True     # the imposed speed at rest: no friction (as the twin)
        elif top_mode != TOP_SPEED and abs(w) <= tol:
            F0, known = math.nan, False
        else:
            lim = Fs[0] if abs(top[0]) < th else Fd[0]
            F0, known = (-lim if w > 0.0 else lim), math.isfinite(top[0])
            if not known:
                F0 = math.nan
        top[0] = w
        a = w - (s - D[0] * w + F0) / Zd[0]
        dn = 2.0 * w - a
        ha = not known and math.isfinite(w)
        hd = ha
        if keep:
            prof_om[0, J % R] = w
            if J >= 1:   # the top cell at step J - 1: Z (up[1] - down[0]) / 2
                prof_tau[0, (J - 1) % R] = 0.5 * Zd[0] * (a - dn_new[0])
        # -- nodes 1 .. N: node i at step J - i from node i - 1 at J - i + 1 and J - i - 1 -----
        for i in range(1, N + 1):
            n = J - i
            b, hb = dn_old[i - 1], h_old[i - 1]
            dn_old[i - 1], h_old[i - 1] = dn_new[i - 1], h_new[i - 1]
            dn_new[i - 1], h_new[i - 1] = dn, hd
            om = 0.5 * (a + b)
            hid = ha or hb
            if i < N:
                F, known = _friction(om, om_prev[i], Fs[i], Fd[i], th, tol)
                if not known and math.isfinite(om):
                    hid = hid or h_prev[i] or abs(om) <= tol
                om_prev[i], h_prev[i] = om, hid
                a_new = ((Zu[i] + Zd[i] + D[i]) * om - Zu[i] * b - F) / Zd[i]
                if keep:
                    if n >= 0:
                        prof_om[i, n % R] = om
                    # the cell below node i at step n - 1: Z (up[i + 1] - down[i]) / 2
                    if n >= 1:
                        prof_tau[i, (n - 1) % R] = 0.5 * Zd[i] * (a_new - dn_new[i])
                a = a_new
                dn = 2.0 * om - a
                ha = hd = hid
            else:
                # the bit
                if on_bottom:
                    T = Zu[N] * (b - om)
                    if I2 > 0.0:
                        T -= I2 * (3.0 * om - 4.0 * bit_prev[1] + bit_prev[0]) / (2.0 * dt)
                    hT = hid
                else:
                    F, known = _friction(om, om_prev[N], Fs[N], Fd[N], th, tol)
                    T = Zu[N] * (b - om) - D[N] * om - I2 * (om - bit_prev[1]) / dt + F
                    hT = hid or (not known and math.isfinite(om) and abs(om) <= tol)
                om_prev[N], h_prev[N] = om, hid
                bit_prev[0], bit_prev[1] = bit_prev[1], om
                if keep and n >= 0:
                    prof_om[N, n % R] = om
                out_om[k] = om
                out_T[k] = T
                if not math.isfinite(om):
                    out_hidden[k] = hid
                elif not math.isfinite(T):
                    out_hidden[k] = hT
                else:
                    out_hidden[k] = False
    return w_top.shape[0]


class WellMarch:
    """The marching hindcast's front over a stream on the twin's grid (module docstring).

    Parameters
    ----------
    p : Params
        The parameters (their ``well:``, or the paper string written as a well).
    tol : float
        Speeds |omega| <= tol [rad/s] count as stuck where there is side friction.
    profile : bool
        Keep the speed and torque of every node over the last T (for `profile`; N^2 floats).
    """

    def __init__(self, p: Params, tol: float, profile: bool = False) -> None:
        self.params = p
        self.well = well_of(p)
        self.grid = g = well_grid(p)
        self.n = N = g.n
        self.tol = float(tol)
        self.F_d = self.well.ratio * g.F_s
        self.on_bottom = self.well.bit == 'on_bottom'
        self.top_mode = top_mode_of(p)
        self.I2 = p.derived.I2
        nan = np.full(N + 1, np.nan)
        self.dn_old, self.dn_new, self.om_prev = nan.copy(), nan.copy(), nan.copy()
        self.h_old = np.zeros(N + 1, dtype=np.bool_)
        self.h_new = np.zeros(N + 1, dtype=np.bool_)
        self.h_prev = np.zeros(N + 1, dtype=np.bool_)
        self.bit_prev = np.full(2, np.nan)
        self.top = np.full(1, np.nan)
        R = N + 2 if profile else 0
        self.prof_om = np.full((N + 1, R), np.nan)
        self.prof_tau = np.full((N + 1, R), np.nan)
        self.steps = 0    # top steps fed

    @property
    def lag_steps(self) -> int:
        """Steps the bit lags the newest top step (N: the travel time T / dt)."""
        return self.n

    def feed(self, theta_dot: np.ndarray, surface_torque: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Take top samples on the grid (one per step); (bit omega, T, hidden) at step j - N."""
        w = np.ascontiguousarray(theta_dot, dtype=np.float64)
        s = np.ascontiguousarray(surface_torque, dtype=np.float64)
        om, T = np.full(w.size, np.nan), np.full(w.size, np.nan)
        hidden = np.zeros(w.size, dtype=np.bool_)
        g = self.grid
        march(w, s, g.Z_up, g.Z_down, g.F_s, self.F_d, g.D, self.well.omega_th, self.tol,
              self.I2, g.dt, self.on_bottom, self.top_mode, self.dn_old, self.dn_new,
              self.h_old, self.h_new, self.om_prev, self.h_prev, self.bit_prev, self.top, om, T,
              hidden, self.prof_om, self.prof_tau, self.steps)
        self.steps += w.size
        return om, T, hidden

    def profile(self) -> Optional[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:
        """(step, x [m], omega at the nodes [rad/s], tau at the nodes [N m]) at the bit's step.

        As the twin's `profile` (tau at a node the mean of the cells beside it); NaN where
        unknown. None without ``profile=True`` or before the front has reached the bit.
        """
        R = self.prof_om.shape[1]
        m = self.steps - 1 - self.n
        if R == 0 or m < 1:
            return None
        col = m % R
        om = self.prof_om[:, col].copy()
        tc = self.prof_tau[:-1, col]
        tau = np.empty(self.n + 1)
        tau[0], tau[-1] = tc[0], tc[-1]
        tau[1:-1] = 0.5 * (tc[1:] + tc[:-1])
        return m, self.grid.x, om, tau


def march_hindcast(t: np.ndarray, theta_dot: np.ndarray, surface_torque: np.ndarray, p: Params,
                   tol: Optional[float] = None) -> dict:
    """Return the bit of a well from surface samples at `t` [s], interpolated onto the grid.

    Returns dict of grid times 't' [s] (step j at t[0] + j dt), the bit 'omega', 'T' and
    'hidden' at those times (NaN before N steps and where a stuck point hides them), 'lag'
    (N dt [s]) and the `WellMarch` itself. `tol` defaults to 1e-9 Omega0 (exact data).
    """
    from drill_twin.estimation.hindcast import resample
    tol = 1e-9 * p.Omega0 if tol is None else tol
    wm = WellMarch(p, tol)
    t = np.asarray(t, dtype=np.float64)
    h = wm.grid.dt
    w = resample(t, np.asarray(theta_dot, dtype=np.float64), t[0], h)
    s = resample(t, np.asarray(surface_torque, dtype=np.float64), t[0], h)
    om, T, hidden = wm.feed(w, s)
    N = wm.n
    n = w.size
    out_om, out_T = np.full(n, np.nan), np.full(n, np.nan)
    out_h = np.zeros(n, dtype=bool)
    if n > N:
        out_om[:n - N], out_T[:n - N], out_h[:n - N] = om[N:], T[N:], hidden[N:]
    return {'t': t[0] + h * np.arange(n), 'omega': out_om, 'T': out_T, 'hidden': out_h,
            'lag': N * h, 'march': wm}
