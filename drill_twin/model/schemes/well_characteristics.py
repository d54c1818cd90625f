"""A real well by characteristics: any sections, side friction and damping at the grid points.

The grid (`model.well.grid_arrays`): one step dt for the whole string, and in section k
n_k = round(L_k / (c_k dt)) cells of dx_k = c_k dt, so every invariant moves exactly one cell per
step (no dispersion, no numerical damping) and each section's length is rounded to its cells
(at most half a cell, `WellGrid.rounding`, reported by `describe`). The wave step dt is the
parameters' wave_dt.

Each node i is a massless point between the cell above (impedance Z_u) and the cell below
(Z_d); the up-going invariant a = omega + tau / Z_d arrives from below, the down-going
b = omega - tau / Z_u from above, each emitted by the neighbour one step before. The node takes
the cells' torques Z_u (b - omega) and Z_d (a - omega), the lumped damping -D omega
(D = c_v rho J dx: omega' = -c_v omega) and the side friction F, so

    omega = (B + F) / A,   B = Z_u b + Z_d a,   A = Z_u + Z_d + D,

and emits up 2 omega - b and down 2 omega - a. At a section joint that is the scattering of the
invariants by the impedance ratio; inside a section with F = D = 0 the invariants pass unchanged
(to round-off). The friction law is Aarsnes & Shor's (2018, their code's Coulomb inclusion),
set-valued and solved exactly per node and step: the limit is F_s = f_s dx while the node turned
slower than omega_th at the last step, ratio F_s otherwise, and friction takes whatever torque
holds the node still (F = -B, omega = 0) if |B| <= limit, else -limit sign(B) (against the
motion it allows). The top node is the drive (`base` TOP_SPEED, TOP_INERTIA by backward Euler
with J_TD, with the node's own friction and damping; TOP_DAMPER as `characteristics`); under
TOP_INERTIA a well with a ``drive`` runs its PI and set-point lag here, every drive period (a
whole number of steps), in place of the held motor torque. The bit node: off bottom a free end
with the bit inertia (1 - alpha) I and the node's friction and damping; on bottom the paper's
bit-rock law solved as `characteristics` does (BDF2, `bit_solve.bit_solve_switched`), without
side friction or damping on the bit's half cell.

The surface torque is what the drive applies to the string, Z_d (omega - a) + D omega - F at the
top node. State: ``down``, ``up`` (N + 1: what node i emitted last), ``om`` (node speeds),
``bnd`` (boundary, bit history and PI state, `_B_*`), ``ax`` [t, U, v, d, W, T].
"""
from __future__ import annotations

import math

import numpy as np

from drill_twin.errors import ConfigError
from drill_twin.model._jit import njit
from drill_twin.model.bit_rock import law_vector
from drill_twin.model.bit_solve import bit_solve_switched
from drill_twin.model.cutting import (CHARACTERISTIC, SCHEMES, advance_surface, depth_ahead,
                                      initial_surface, surface_ahead)
from drill_twin.model.params import Params
from drill_twin.model.schemes.base import TOP_INERTIA, TOP_SPEED, TorsionScheme
from drill_twin.model.schemes.characteristics import interpolate_rows
from drill_twin.model.signals import column
from drill_twin.model.well import Well, WellGrid, grid_arrays, grid_step

__all__ = ['WellCharacteristics', 'advance_well', 'follow_well', 'well_of', 'initial_profile']

(_B_THETA, _B_PHI, _B_HIST, _B_OM_PREV, _B_PHI_PREV, _B_V_PREV, _B_U_PREV, _B_SURFACE,
 _B_TAU_M, _B_SP, _B_INTEG, _B_DOWN_BIT_OLD) = range(12)
_N_BND = 12
(_K_DT, _K_JTD, _K_DAMP, _K_I2, _K_ORDER, _K_NSUB, _K_ONB, _K_TH, _K_RATIO, _K_PI, _K_KP,
 _K_KI, _K_PI_EVERY, _K_SP, _K_LAG, _K_TMIN, _K_TMAX) = range(17)
_N_COEF = 17

_C_T, _C_OMEGA, _C_TORQUE, _C_D = column('t'), column('omega'), column('T'), column('d')
_C_W, _C_V, _C_U, _C_PHI = column('W'), column('v'), column('U'), column('phi')
_C_THETA, _C_THETA_DOT = column('theta'), column('theta_dot')
_C_SURFACE, _C_W0, _C_MOTOR = column('surface_torque'), column('W0'), column('motor_torque')


@njit
def _write_row(out, row, t, om_b, T, d, W, v, U, phi, theta, om_top, surface, W0, tau_m):
    """Write the outputs of the state into out[row]: one line per signal of `signals.SIGNALS`."""
    out[row, _C_T] = t
    out[row, _C_OMEGA] = om_b
    out[row, _C_TORQUE] = T
    out[row, _C_D] = d
    out[row, _C_W] = W
    out[row, _C_V] = v
    out[row, _C_U] = U
    out[row, _C_PHI] = phi
    out[row, _C_THETA] = theta
    out[row, _C_THETA_DOT] = om_top
    out[row, _C_SURFACE] = surface
    out[row, _C_W0] = W0
    out[row, _C_MOTOR] = tau_m


@njit
def _stick(B, A, limit):
    """Return the speed of a node with set-valued friction |F| <= limit: (B + F) / A."""
    if B > limit:
        return (B - limit) / A
    if B < -limit:
        return (B + limit) / A
    return 0.0


@njit
def advance_well(down, up, om, Zu, Zd, Fs, Fd, D, inv_A, bnd, ax, surf, cut, law, scheme, sector, M,
                 coef, top_mode, command, W0, n_steps, out_every, out, last):
    """Advance the well's characteristic state `n_steps` steps in place (module docstring).

    Outputs as `characteristics.advance_waves`: a row of `out` every `out_every` steps, the state
    reached in `last`. Returns the steps completed (fewer if the bit state stopped being finite
    or turned a blade sector in one sub-step).
    """
    N = om.shape[0] - 1
    dt, J_TD, damping, I2 = coef[_K_DT], coef[_K_JTD], coef[_K_DAMP], coef[_K_I2]
    order, n_sub, on_bottom = int(coef[_K_ORDER]), int(coef[_K_NSUB]), coef[_K_ONB] > 0.0
    th, ratio = coef[_K_TH], coef[_K_RATIO]
    pi_on = coef[_K_PI] > 0.0 and top_mode == TOP_INERTIA
    Kp, Ki, pi_every = coef[_K_KP], coef[_K_KI], int(coef[_K_PI_EVERY])
    sp_target, lag, tmin, tmax = coef[_K_SP], coef[_K_LAG], coef[_K_TMIN], coef[_K_TMAX]
    h = dt / n_sub
    count = int(round(ax[0] / dt))
    U, v, d, W, T = ax[1], ax[2], ax[3], ax[4], ax[5]
    theta, phi = bnd[_B_THETA], bnd[_B_PHI]
    hist = bnd[_B_HIST] > 0.0
    om_prev, phi_prev, v_prev, U_prev = (bnd[_B_OM_PREV], bnd[_B_PHI_PREV], bnd[_B_V_PREV],
                                         bnd[_B_U_PREV])
    surface, tau_m, sp, integ = bnd[_B_SURFACE], bnd[_B_TAU_M], bnd[_B_SP], bnd[_B_INTEG]
    down_bit_old = bnd[_B_DOWN_BIT_OLD]
    if top_mode == TOP_INERTIA and not pi_on:
        tau_m = command
    inv_a = 1.0 / (Zd[0] + D[0] + J_TD / dt)
    row = 0
    done = n_steps
    om_b = om[N]
    # ping-pong buffers: each step reads the state (down, up, om) and writes (dn, un, on), so
    # the node loop has no carried dependency (the compiler vectorises it); swapped per step
    dn, un, on = np.empty_like(down), np.empty_like(up), np.empty_like(om)
    dn[N], un[0] = down[N], up[0]
    d0, u0, o0 = down, up, om
    swapped = False
    for step in range(n_steps):
        # -- top boundary ---------------------------------------------------------------------
        a = up[1]
        w0 = om[0]
        lim = Fs[0] if abs(w0) < th else ratio * Fs[0]
        if top_mode == TOP_SPEED:
            w = command
            fric = 0.0 if w == 0.0 else (-lim if w > 0.0 else lim)
            tau_m = Zd[0] * (w - a) + D[0] * w - fric
            surface = tau_m
        elif top_mode == TOP_INERTIA:
            if pi_on and count % pi_every == 0:
                period = pi_every * dt
                if lag > 0.0:
                    sp += (sp_target - sp) * period / lag
                else:
                    sp = sp_target
                e = sp - w0
                integ += e * period
                tau_m = min(max(Kp * e + Ki * integ, tmin), tmax)
            B = J_TD / dt * w0 + tau_m + Zd[0] * a
            w = _stick(B, 1.0 / inv_a, lim)
            surface = tau_m - J_TD * (w - w0) / dt
        else:
            w = (damping * command + Zd[0] * a) / (damping + Zd[0])
            surface = Zd[0] * (w - a) + D[0] * w
            tau_m = surface + J_TD * (w - w0) / dt
        theta += dt * w
        on[0] = w
        dn[0] = 2.0 * w - a
        # -- interior nodes and joints: the set-valued friction solved exactly per node ---------
        for i in range(1, N):
            b = down[i - 1]
            a = up[i + 1]
            B = Zu[i] * b + Zd[i] * a
            lim = Fs[i] if abs(om[i]) < th else Fd[i]
            # B - clip(B, -lim, lim): B - lim above, B + lim below, 0 between (stuck)
            w = (B - min(max(B, -lim), lim)) * inv_A[i]
            on[i] = w
            un[i] = 2.0 * w - b
            dn[i] = 2.0 * w - a
        # -- bit ------------------------------------------------------------------------------
        down_bit = down[N - 1]
        failed = False
        if not on_bottom:
            lim = Fs[N] if abs(om_b) < th else ratio * Fs[N]
            m = I2 / dt
            om_new = _stick(Zu[N] * down_bit + m * om_b, Zu[N] + D[N] + m, lim)
            phi_new = phi + dt * om_new
            om_prev, phi_prev = om_b, phi
            om_b, phi = om_new, phi_new
            T = 0.0
            W = 0.0
            d = 0.0
        else:
            Zc = Zu[N]
            for j in range(n_sub):
                down_b = down_bit_old + (down_bit - down_bit_old) * ((j + 1) / n_sub)
                if order == 2 and hist:
                    k = 2.0 * h / 3.0
                    v_star = (4.0 * v - v_prev) / 3.0
                    U_bar, phi_bar = (4.0 * U - U_prev) / 3.0, (4.0 * phi - phi_prev) / 3.0
                    om_bar = (4.0 * om_b - om_prev) / 3.0
                    if scheme == CHARACTERISTIC:
                        d = depth_ahead(scheme, surf, cut, sector, 2.0 * phi - phi_prev,
                                        2.0 * U - U_prev)
                    else:
                        d = depth_ahead(scheme, surf, cut, sector, phi, U)
                else:
                    k = h
                    v_star, U_bar, phi_bar, om_bar = v, U, phi, om_b
                    d = depth_ahead(scheme, surf, cut, sector, phi, U)
                if I2 > 0.0:
                    m_eff = I2 + k * Zc
                    om_star = (I2 * om_bar + k * Zc * down_b) / m_eff
                else:
                    m_eff, om_star = k * Zc, down_b
                om_new, v_new, W, T, d = bit_solve_switched(m_eff, om_star, M, v_star, W0, d, k,
                                                            law, om_b, v)
                phi_new = phi_bar + k * om_new
                U_new = U_bar + k * v_new
                if not (math.isfinite(om_new) and math.isfinite(v_new)
                        and math.isfinite(U_new) and math.isfinite(T) and math.isfinite(W)
                        and abs(phi_new - phi) < sector):
                    om_b, v, U, phi = om_new, v_new, U_new, phi_new
                    failed = True
                    break
                advance_surface(scheme, surf, cut, sector, phi, phi_new, U, U_new)
                om_prev, phi_prev, v_prev, U_prev = om_b, phi, v, U
                om_b, v, U, phi = om_new, v_new, U_new, phi_new
                hist = True
        on[N] = om_b
        un[N] = 2.0 * om_b - down_bit
        down_bit_old = down_bit
        down, dn = dn, down
        up, un = un, up
        om, on = on, om
        swapped = not swapped
        if failed or not math.isfinite(om_b):
            done = step
            break
        count += 1
        if out_every > 0 and (step + 1) % out_every == 0 and row < out.shape[0]:
            _write_row(out, row, count * dt, om_b, T, d, W, v, U, phi, theta, om[0], surface,
                       W0, tau_m)
            row += 1
    _write_row(last, 0, count * dt, om_b, T, d, W, v, U, phi, theta, om[0], surface, W0, tau_m)
    if swapped:   # the state lives in the caller's arrays
        d0[:] = down
        u0[:] = up
        o0[:] = om
    bnd[_B_THETA], bnd[_B_PHI] = theta, phi
    bnd[_B_HIST] = 1.0 if hist else 0.0
    bnd[_B_OM_PREV], bnd[_B_PHI_PREV], bnd[_B_V_PREV], bnd[_B_U_PREV] = (om_prev, phi_prev,
                                                                         v_prev, U_prev)
    bnd[_B_SURFACE], bnd[_B_TAU_M], bnd[_B_SP], bnd[_B_INTEG] = surface, tau_m, sp, integ
    bnd[_B_DOWN_BIT_OLD] = down_bit_old
    ax[0], ax[1], ax[2], ax[3], ax[4], ax[5] = count * dt, U, v, d, W, T
    return done


@njit
def _passes(done, asked, last, limits, surf, cut, scheme, sector, max_depth):
    """Tell whether an advance passed the `Simulator`'s checks (`TorsionScheme.follow_speed`)."""
    if done < asked:
        return False
    for c in range(last.shape[1]):
        if abs(last[0, c]) > limits[c]:
            return False
    return last[0, _C_U] - surface_ahead(scheme, surf, cut, sector, last[0, _C_PHI]) <= max_depth


@njit
def follow_well(down, up, om, Zu, Zd, Fs, Fd, D, inv_A, bnd, ax, surf, cut, law, scheme, sector,
                M, coef, W0, speeds, sample_dt, target, tol, limits, max_depth, prev, last,
                rows):
    """`advance_well` sample by sample under imposed speeds (`TorsionScheme.follow_speed`).

    The same steps, checks and interpolation as `Simulator.step` per sample, in one call.
    """
    dt = coef[_K_DT]
    no_rows = np.empty((0, last.shape[1]))
    grid = np.empty((2, last.shape[1]))
    at = np.empty(1)
    for k in range(speeds.shape[0]):
        target += sample_dt
        n = max(0, int(math.ceil((target - ax[0]) / dt - tol)))
        # the grid's n steps as `Simulator` takes them: n - 1, then the last one alone with the
        # state before it kept in `prev` for the interpolation
        for part in range(2):
            steps = n - 1 if part == 0 else min(n, 1)
            if steps < 1:
                continue
            if part == 1:
                prev[0, :] = last[0, :]
            done = advance_well(down, up, om, Zu, Zd, Fs, Fd, D, inv_A, bnd, ax, surf, cut, law,
                                scheme, sector, M, coef, TOP_SPEED, speeds[k], W0, steps, 0,
                                no_rows, last)
            if not _passes(done, steps, last, limits, surf, cut, scheme, sector, max_depth):
                return k, target, steps, done
        grid[0, :] = prev[0, :]
        grid[1, :] = last[0, :]
        at[0] = target
        interpolate_rows(grid, at, tol, rows[k:k + 1])
    return speeds.shape[0], target, 0, 0


def well_of(params: Params) -> Well:
    """Return the parameters' well, or the paper string as a vertical well without losses.

    The bit on bottom, the start 'paper' (the Simulator's start argument picks the start then).
    """
    if params.well is not None:
        return params.well
    from drill_twin.model.well import parse_well
    return parse_well({
        'md': params.L1 + params.L2, 'survey': [[0.0, 0.0]],
        'sections': [{'name': 'BHA', 'length': params.L2, 'OD': 2 * params.r_co,
                      'ID': 2 * params.r_ci, 'G': params.G, 'rho': params.alpha * params.rho},
                     {'name': 'pipe', 'length': params.L1, 'OD': 2 * params.r_po,
                      'ID': 2 * params.r_pi, 'G': params.G, 'rho': params.alpha * params.rho}],
        'bit': 'on_bottom', 'start': 'paper'})


def initial_profile(params: Params, well: Well, g: WellGrid, start: str
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (node speeds, cell torques, bit angle) of `start` [rad/s, N m, rad].

    'rest': all zero. 'paper': (18)-(19), untwisted, the speed rising with depth to
    (1 + dOmega0) Omega0. 'nominal': Omega0 everywhere with the steady torque of the grid:
    the cell above the bit carries T0 (on bottom) plus the dynamic friction and damping of
    every node below it.
    """
    N = g.n
    if start == 'rest':
        return np.zeros(N + 1), np.zeros(N), 0.0
    if start == 'paper':
        omega = params.Omega0 * (1.0 + params.dOmega0 * g.x / g.x[-1])
        return omega, np.zeros(N), 0.0
    if start == 'nominal':
        W = params.Omega0
        lim = np.where(abs(W) < well.omega_th, g.F_s, well.ratio * g.F_s)
        load = lim * np.sign(W) + g.D * W
        T_bit = params.derived.T0 if well.bit == 'on_bottom' else 0.0
        load[-1] += T_bit
        # tau of cell i (nodes i, i + 1) = -(everything below node i)
        tau = -np.cumsum(load[::-1])[::-1][1:]
        # the bit's angle: the twist sum of tau dx / (G J) = tau dt / Z over the cells
        return np.full(N + 1, W), tau, float(np.sum(tau * g.dt / g.Z_down[:-1]))
    raise ConfigError('start', start, 'rest | paper | nominal')


class WellCharacteristics(TorsionScheme):
    """The well by characteristics (module docstring): `advance_well` on `well.grid_arrays`."""

    name = 'well'
    models = ('M2',)
    fixed_step = True
    step_key = 'wave_dt'
    modes = 'continuous'

    def __init__(self, params: Params, start: str = 'paper', perturbation: float = 0.0) -> None:
        super().__init__(params, start, perturbation)
        self.well = well_of(params)
        if params.well is not None:
            start = self.well.start
        self.start = start
        g = self.grid = grid_arrays(self.well, params.wave_dt)
        p, der = params, params.derived
        omega, tau, phi0 = initial_profile(params, self.well, g, start)
        on_bottom = self.well.bit == 'on_bottom'
        N = g.n
        self.down = np.empty(N + 1)
        self.up = np.empty(N + 1)
        self.down[:-1] = omega[:-1] - tau / g.Z_down[:-1]
        self.up[1:] = omega[1:] + tau / g.Z_up[1:]
        self.down[-1] = self.up[0] = 0.0
        self.om = omega.copy()
        if on_bottom:   # the bit's speed state perturbed, as `characteristics.initial_state`
            self.om[-1] *= 1.0 + perturbation
        self.bnd = np.zeros(_N_BND)
        self.bnd[_B_PHI] = phi0
        self.bnd[_B_SURFACE] = -tau[0] if N else 0.0
        self.bnd[_B_TAU_M] = self.bnd[_B_SURFACE]
        self.bnd[_B_DOWN_BIT_OLD] = omega[-1] - tau[-1] / g.Z_up[-1]
        self.inv_A = 1.0 / (g.Z_up + g.Z_down + g.D)   # the interior nodes' 1 / A
        self.F_d = self.well.ratio * g.F_s               # the dynamic friction limit [N m]
        self.cutting = SCHEMES[p.cutting_scheme]
        self.surf, self.cut = initial_surface(self.cutting, p.N2, der.sector, phi0, 0.0, der.d0)
        if on_bottom:
            self.ax = np.array([0.0, 0.0, der.V0 * (1.0 + perturbation), der.d0, p.W0, der.T0])
        else:
            self.ax = np.zeros(6)
        self.law = law_vector(p)
        drive = self.well.drive
        self.coef = np.zeros(_N_COEF)
        c = self.coef
        c[_K_DT], c[_K_JTD], c[_K_I2] = g.dt, p.J_TD, der.I2
        c[_K_ORDER], c[_K_NSUB], c[_K_ONB] = 2.0, float(p.bit_substeps), float(on_bottom)
        c[_K_TH], c[_K_RATIO] = self.well.omega_th, self.well.ratio
        c[_K_TMIN], c[_K_TMAX] = p.tau_min, p.tau_max
        if drive is not None:
            c[_K_PI], c[_K_KP], c[_K_KI] = 1.0, drive.Kp, drive.Ki
            c[_K_PI_EVERY] = max(1, int(round(drive.period / g.dt)))
            c[_K_SP], c[_K_LAG] = drive.setpoint, drive.lag

    @classmethod
    def step_for(cls, params: Params) -> float:
        """Return the grid's step <= wave_dt [s] (`well.grid_step`)."""
        return grid_step(well_of(params), params.wave_dt)

    @classmethod
    def grid_points(cls, params: Params) -> int:
        """Grid nodes below the top."""
        return grid_arrays(well_of(params), params.wave_dt).n

    @classmethod
    def describe(cls, params: Params) -> str:
        """Name, cells per section and the length rounding of the grid."""
        g = grid_arrays(well_of(params), params.wave_dt)
        worst = max(abs(r) for r in g.rounding)
        return (f'well, {g.n} cells, dt = {g.dt * 1e3:.3g} ms, lengths rounded '
                f'<= {worst:.2g} m')

    @property
    def max_step(self) -> float:
        """The wave step [s] (fixed)."""
        return self.grid.dt

    @property
    def top_inertia(self) -> float:
        """J_TD [kg m^2]."""
        return self.params.J_TD

    @property
    def axial(self) -> np.ndarray:
        """[t, U, v, d, W, T] (SI)."""
        return self.ax

    @property
    def bit_angle(self) -> float:
        """The bit's angle [rad]."""
        return float(self.bnd[_B_PHI])

    def advance(self, n_steps: int, dt: float, top_mode: int, command: float, W0: float,
                out: np.ndarray, out_every: int, last: np.ndarray) -> int:
        """`advance_well` over `n_steps` wave steps (`dt` is the grid's)."""
        g, p = self.grid, self.params
        return advance_well(self.down, self.up, self.om, g.Z_up, g.Z_down, g.F_s, self.F_d,
                            g.D, self.inv_A, self.bnd, self.ax, self.surf, self.cut, self.law,
                            self.cutting,
                            p.derived.sector, p.M, self.coef, top_mode, float(command),
                            float(W0), int(n_steps), int(out_every), out, last)

    def follow_speed(self, speeds: np.ndarray, sample_dt: float, target: float, tol: float,
                     W0: float, limits: np.ndarray, max_depth: float, prev: np.ndarray,
                     last: np.ndarray, rows: np.ndarray) -> tuple[int, float, int, int]:
        """`follow_well` (`TorsionScheme.follow_speed`)."""
        g, p = self.grid, self.params
        k, target, asked, done = follow_well(
            self.down, self.up, self.om, g.Z_up, g.Z_down, g.F_s, self.F_d, g.D, self.inv_A,
            self.bnd, self.ax, self.surf, self.cut, self.law, self.cutting, p.derived.sector,
            p.M, self.coef, float(W0), speeds, float(sample_dt), float(target), float(tol),
            limits, float(max_depth), prev, last, rows)
        return int(k), float(target), int(asked), int(done)

    def set_damping(self, damping: float) -> None:
        """Set the damper's impedance [N m s/rad]."""
        self.coef[_K_DAMP] = damping

    def rock_surface(self) -> tuple[np.ndarray, np.ndarray]:
        """(surf, cut) of the rock surface."""
        return self.surf, self.cut

    def cell_torque(self) -> np.ndarray:
        """Return the torque in each cell now [N m]: Z (up - down) / 2 of the invariants there."""
        return 0.5 * self.grid.Z_down[:-1] * (self.up[1:] - self.down[:-1])

    def profile(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x, omega at the nodes, tau at the nodes: the mean of the cells beside them)."""
        tc = self.cell_torque()
        tau = np.empty(tc.size + 1)
        tau[0], tau[-1] = tc[0], tc[-1]
        tau[1:-1] = 0.5 * (tc[1:] + tc[:-1])
        return self.grid.x, self.om.copy(), tau

    def stuck(self) -> np.ndarray:
        """Mark the nodes side friction holds still now: a limit > 0 and a speed of exactly 0.

        The set-valued law gives omega = 0 exactly where friction takes the whole torque that
        would move the node (|B| <= limit), and nowhere else but by coincidence.
        """
        return (self.om == 0.0) & (self.grid.F_s > 0.0)

    @property
    def own_drive(self) -> bool:
        """True with a well's ``drive:`` (its PI runs in `advance_well` under TOP_INERTIA)."""
        return self.coef[_K_PI] > 0.0

    def string_energy(self) -> float:
        """Z dt (up^2 + down^2) / 4 over the cells, plus 1/2 I2 omega_b^2 [J]."""
        g = self.grid
        z = g.Z_down[:-1]
        e = 0.25 * g.dt * float(np.sum(z * (self.down[:-1] ** 2 + self.up[1:] ** 2)))
        return e + 0.5 * self.params.derived.I2 * self.om[-1] ** 2

    def top_speed(self) -> float:
        """Return the top's speed [rad/s]."""
        return float(self.om[0])

    @property
    def node_inertia(self) -> np.ndarray:
        """Inertia rho J dx at the nodes below the top (+ I2 at the bit) [kg m^2]."""
        m = self.grid.inertia[1:].copy()
        m[-1] += self.params.derived.I2
        return m

    def node_torques(self, T: float) -> np.ndarray:
        """Net torque of the cells on each node below the top, -T at the bit [N m]."""
        tc = self.cell_torque()
        torque = np.empty(tc.size)
        torque[:-1] = tc[1:] - tc[:-1]
        torque[-1] = -T - tc[-1]
        return torque
