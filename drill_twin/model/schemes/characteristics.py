"""M2's torsion by the method of characteristics: pipe and BHA as exact delay lines.

The torsional wave equation alpha rho J Phi_tt = G J Phi_xx of each section has, with x downward,
omega = Phi_t and tau = G J Phi_x, the Riemann invariants

    up   = omega + tau / Z   travelling up   (toward the top drive) at c,
    down = omega - tau / Z   travelling down (toward the bit)       at c,

c = sqrt(G / (alpha rho)) and Z = J sqrt(G alpha rho) (`Derived.wave_speed`; drilling-anchors.md
section 4); omega = (up + down) / 2, tau = Z (up - down) / 2. Both sections share c, so with a cell
dx that divides L1 and L2 and the step dt = dx / c the interface lies on a node and the invariants
move one cell per step unchanged: each section is two delay lines, exact at the grid times, with
no dispersion, no numerical damping and no stability limit. The lines are ring buffers (one write
and one read per line and step, no shifting); the work per step is that of the three boundaries:

* top (x = 0): imposed speed, down_out = 2 Omega_top - up_in (`top_speed`). The top-drive inertia
  of the closed-loop issue, J_TD omega' = tau_m - Z_p (omega - up_in) under a held motor torque,
  is `top_inertia`, solved implicitly (backward Euler); impedance matching's damper
  omega = ref - Z_p (omega - up_in) / D is `top_damper`; `advance_waves` calls the boundary
  selected by `top_mode` (TOP_SPEED, TOP_INERTIA, TOP_DAMPER) in one place, marked "top
  boundary". The string torque at the top is the same expression Z_p (omega - up_in) in all three
  (anchors section 6: T0 at the nominal state, where tau_m = T0 holds the drive still).
* joint (x = L1), continuity of omega and tau: omega_I = (Z_p down_p + Z_c up_c) / (Z_p + Z_c),
  up into the pipe 2 omega_I - down_p, down into the BHA 2 omega_I - up_c (`joint`).
* bit (x = L1 + L2): I2 omega_b' = Z_c (down_in - omega_b) - T (paper erratum 1 signs: G J2 Phi_x =
  -T - I2 omega_b'), up_out = 2 omega_b - down_in, solved implicitly together with the axial
  equation M v' = W0 - W and the bit-rock law (`bit_rock.contact`). At alpha = 1 (I2 = 0) the
  boundary is algebraic, omega_b = down_in - T / Z_c, exact at every grid time.

The bit's state (speed omega_b, angle phi, axial speed v, position U) moves in `n_sub` sub-steps of
h = dt / n_sub per wave step (default 1), the incoming invariant linear in time between grid
values (linear interpolation of the down-going wave in space, the scheme's own representation),
by BDF2 (order 2, default; the first step, without history, by backward Euler):

    y_1 = (4 y_0 - y_-1) / 3 + k y_1',   k = 2 h / 3,   for omega_b, v, phi and U,

so each sub-step is one implicit solve of the bit's two equations (`bit_solve.bit_solve`):

    m' (omega_b - omega*) = -k T,   m' = I2 + k Z_c,   omega* = (I2 omega_bar + k Z_c down_1) / m',
    M (v - v*) = k (W0 - W),        v* = (4 v_0 - v_-1) / 3,

(I2 = 0: m' = k Z_c, omega* = down_1), with the depth of cut from the rock surface at the bit angle
and position extrapolated to the end of the sub-step (2 y_0 - y_-1; `cutting.depth_ahead`; with
the `upwind` cutting scheme, whose surface cannot be read ahead of its time level, at the start
of the sub-step, first order, as the element kernel does), switched off if the solved bit speed
is negative and the bit held at exactly 0 where neither side has a root
(`bit_solve.bit_solve_switched`), then phi, U and the rock surface swept between the old and
new bit angle (`cutting.advance_surface`).
BDF2 is L-stable, as the stiff regularised law needs (c1 = 1e-5 m/s, c3 = 1e-3 rad/s), and second
order for smooth motion. The motion has kinks (stick/slip, wearflat contact, wave fronts), across
which BDF2 carries the old slope; with the bit held exactly at rest in stick
(`bit_solve.bit_solve_switched`) the statistics of the paper scenario no longer drift with the
step: at dt = 1 ms the stick fraction is within 0.6 % of the finest grid's with BDF2 and with
backward Euler (order 1, the element kernel's scheme) alike (the convergence study of
`drill_twin.bench.waves`, README).

The implicit solve is `bit_solve.bit_solve` (model/bit_solve.py), shared with the element
kernel: Newton in (omega, v) that switches to asinh(omega / c3), asinh(v / c1) coordinates where
the law's regularisations are steep, warm-started from the last solution, with a bracketed
safeguarded Newton (`bit_solve.bit_bracketed`) as the guaranteed fall-back (0.9 % of the solves).
At the default step it was 2.7x faster than the element kernel's former solver (285 against
755 ns per solve on the solves of a 100 s paper run, 3.2 evaluations of the law each on average)
and converged on all of them, where that solver left 19 of those 100 542 solves unconverged
(stick steps where its Newton cycled inside its bracket until its 200 iterations ran out).

Outputs (`_write_row`, the columns of `signals.SIGNALS`) exist only at grid times t = k dt: a
row every `out_every` wave steps (the 'last' row after every call). The surface torque is the
torque the top drive applies to the string, -tau(0) = Z_p (omega_top - up_in) (anchors section 6;
T0 at the nominal state), theta the integral of the top speed, phi the bit angle as above.

State layout (all float64 unless noted), shared by the builders below and `advance_waves`:

* ``down_p``, ``up_p`` (n_pipe): the pipe's down-going invariant at nodes 0 .. n_pipe - 1 and its
  up-going one at nodes 1 .. n_pipe; node i sits in slot (head[0] - i) % n_pipe, resp.
  (head[0] - (n_pipe - i)) % n_pipe: slot head[0] holds what the top (down) and the joint (up)
  emitted last, slot head[0] + 1 what arrives at the joint (down) and the top (up) next.
* ``down_c``, ``up_c`` (n_bha): the same for the BHA, nodes n_pipe .. N - 1 and n_pipe + 1 .. N,
  head[1].
* ``head`` (int64): [head_pipe, head_bha, steps taken]; t = steps dt.
* ``bnd``: the invariants that arrived at the boundaries at the current time, the boundary states
  and the bit's history for BDF2: B_UP_TOP, B_DOWN_JOINT, B_UP_JOINT, B_DOWN_BIT, B_OMEGA_BIT,
  B_OMEGA_TOP, B_THETA, B_PHI, B_HIST (1 once a step was taken), B_OMEGA_PREV, B_PHI_PREV,
  B_V_PREV, B_U_PREV.
* ``ax``: [t, U, v, d, W, T] as in the element kernel.
* ``coef``: the step constants (`WaveGrid.coefficients`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drill_twin.errors import ConfigError, ModelError
from drill_twin.model._jit import njit
from drill_twin.model.bit_rock import law_vector
from drill_twin.model.bit_solve import bit_solve_switched
from drill_twin.model.cutting import (CHARACTERISTIC, SCHEMES, advance_surface, depth_ahead,
                                      initial_surface)
from drill_twin.model.params import Params, common_divisor
from drill_twin.model.schemes.base import (STARTS, TOP_DAMPER, TOP_INERTIA, TOP_SPEED,
                                           TorsionScheme)
from drill_twin.model.signals import COLUMNS, column

__all__ = ['TOP_SPEED', 'TOP_INERTIA', 'TOP_DAMPER', 'DEFAULT_DT', 'DEFAULT_SUBSTEPS',
           'DEFAULT_ORDER',
           'WaveGrid', 'build_grid', 'grid_for_dx', 'common_divisor', 'WaveState',
           'nominal_state', 'paper_state', 'initial_state', 'profile', 'advance_waves',
           'interpolate_rows',
           'top_speed', 'top_inertia', 'top_damper', 'joint', 'string_energy', 'Characteristics',
           'WaveRun']

#: default target wave step [s]: the grid takes the largest dt = dx / c <= DEFAULT_DT with dx
#: dividing L1 and L2 (at alpha = 1: dx = 200 m / 64 = 3.125 m, dt = 0.9947 ms). Chosen by the
#: convergence study of `drill_twin.bench.waves` (README).
DEFAULT_DT = 1.0e-3
#: default bit sub-steps per wave step (see `waves_bench`).
DEFAULT_SUBSTEPS = 1
#: default order of the bit's time integration (2: BDF2; 1: backward Euler, as the element kernel)
DEFAULT_ORDER = 2

# bnd indices: arrived invariants, bit and top states, and the bit history of the BDF2 step
(B_UP_TOP, B_DOWN_JOINT, B_UP_JOINT, B_DOWN_BIT, B_OMEGA_BIT, B_OMEGA_TOP, B_THETA, B_PHI,
 B_HIST, B_OMEGA_PREV, B_PHI_PREV, B_V_PREV, B_U_PREV) = range(13)
N_BND = 13
# coef indices
K_DT, K_H, K_NSUB, K_ZP, K_ZC, K_I2, K_ORDER, K_JTD, K_DAMP = range(9)


@dataclass(frozen=True)
class WaveGrid:
    """The characteristic grid of M2: cell, step, cells per section, impedances, bit constants."""

    dx: float           # cell [m], divides L1 and L2
    dt: float           # wave step dx / c [s]
    n_pipe: int         # cells in the pipe L1 / dx
    n_bha: int          # cells in the BHA L2 / dx
    n_sub: int          # bit sub-steps per wave step
    order: int          # bit time integration: 2 (BDF2, default) or 1 (backward Euler)
    wave_speed: float   # c = sqrt(G / (alpha rho)) [m/s]
    Z_pipe: float       # J1 sqrt(G alpha rho) [N m s/rad]
    Z_bha: float        # J2 sqrt(G alpha rho) [N m s/rad]
    I2: float           # bit inertia (1 - alpha) I [kg m^2] (0 at alpha = 1)

    @property
    def h(self) -> float:
        """Bit sub-step dt / n_sub [s]."""
        return self.dt / self.n_sub

    @property
    def x(self) -> np.ndarray:
        """Depth of the grid nodes 0 .. n_pipe + n_bha [m]."""
        return np.arange(self.n_pipe + self.n_bha + 1) * self.dx

    def coefficients(self, J_TD: float = 0.0, damping: float = 0.0) -> np.ndarray:
        """Return the step constants `advance_waves` reads (`coef`).

        dt, h, n_sub, Z_p, Z_c, I2, order, J_TD [kg m^2] for TOP_INERTIA (and the motor torque
        output of TOP_DAMPER), and the damper's impedance [N m s/rad] for TOP_DAMPER (the caller
        may change coef[K_DAMP] between calls).
        """
        return np.array([self.dt, self.h, float(self.n_sub), self.Z_pipe, self.Z_bha, self.I2,
                         float(self.order), J_TD, damping])


def grid_for_dx(p: Params, dx: float, n_sub: int = DEFAULT_SUBSTEPS, I2: float | None = None,
                order: int = DEFAULT_ORDER) -> WaveGrid:
    """Return the grid with cell `dx` [m]; ConfigError unless dx divides L1 and L2 (to 1e-9).

    `I2` [kg m^2] overrides (1 - alpha) I (e.g. 0 to check the interface equation at alpha < 1).
    """
    if not (math.isfinite(dx) and dx > 0.0):
        raise ConfigError('dx', dx, 'a finite cell length > 0 m')
    if not (isinstance(n_sub, (int, np.integer)) and n_sub >= 1):
        raise ConfigError('n_sub', n_sub, 'an integer >= 1 (bit sub-steps per wave step)')
    if order not in (1, 2):
        raise ConfigError('order', order, '1 (backward Euler) | 2 (BDF2)')
    cells = []
    for key, length in (('L1', p.L1), ('L2', p.L2)):
        n = length / dx
        if abs(n - round(n)) > 1e-9 * max(n, 1.0) or round(n) < 1:
            raise ConfigError('dx', dx, f'a cell dividing both sections: L1 = {p.L1:g} m and '
                              f'L2 = {p.L2:g} m ({key} / dx = {n:.6g} is no integer)')
        cells.append(int(round(n)))
    d = p.derived
    c = d.wave_speed
    root = math.sqrt(p.G * p.alpha * p.rho)
    return WaveGrid(dx=dx, dt=dx / c, n_pipe=cells[0], n_bha=cells[1], n_sub=int(n_sub),
                    order=int(order), wave_speed=c, Z_pipe=d.J1 * root, Z_bha=d.J2 * root,
                    I2=d.I2 if I2 is None else float(I2))


def build_grid(p: Params, dt: float = DEFAULT_DT, n_sub: int = DEFAULT_SUBSTEPS,
               I2: float | None = None, order: int = DEFAULT_ORDER) -> WaveGrid:
    """Return the coarsest grid with dt = dx / c <= `dt` [s] and dx dividing L1 and L2.

    dx = g / m with g the largest common divisor of L1 and L2 (200 m for the paper's string) and
    m = ceil(g / (c dt)): at alpha = 1 and dt = 1 ms, dx = 3.125 m (64 cells in the BHA, 320 in
    the pipe) and dt = 0.9947 ms. ConfigError if L1 and L2 have no common divisor.
    """
    if not (math.isfinite(dt) and dt > 0.0):
        raise ConfigError('dt', dt, 'a finite step > 0 s')
    g = common_divisor(p.L1, p.L2)
    m = max(1, math.ceil(g / (p.derived.wave_speed * dt) * (1.0 - 1e-12)))
    return grid_for_dx(p, g / m, n_sub, I2, order)


# -- boundaries ---------------------------------------------------------------------------------
@njit
def top_speed(up_in, speed):
    """Top boundary, imposed speed [rad/s]: the down-going invariant it emits."""
    return 2.0 * speed - up_in


@njit
def top_inertia(up_in, omega0, tau_m, J_TD, Z_p, dt):
    """Top boundary with the top-drive inertia, by backward Euler over dt: (omega, down_out).

    J_TD omega' = tau_m - tau_s, with tau_s = Z_p (omega - up_in) the torque the string takes.

    omega0 [rad/s] is the top-drive speed at the start of the step, tau_m [N m] the motor torque,
    up_in the invariant arriving at the top at the end of the step.
    """
    omega = (J_TD * omega0 + dt * (tau_m + Z_p * up_in)) / (J_TD + dt * Z_p)
    return omega, 2.0 * omega - up_in


@njit
def top_damper(up_in, reference, damping, Z_p):
    """Top boundary, matched damper omega = reference - tau_s / damping: (omega, down_out).

    With tau_s = Z_p (omega - up_in): omega = (damping reference + Z_p up_in) / (damping + Z_p)
    (impedance matching's implicit form, `control.laws.ImpedanceMatching`).
    """
    omega = (damping * reference + Z_p * up_in) / (damping + Z_p)
    return omega, 2.0 * omega - up_in


@njit
def joint(down_pipe, up_bha, Z_p, Z_c):
    """Pipe/BHA interface: (omega_I, up emitted into the pipe, down emitted into the BHA)."""
    omega = (Z_p * down_pipe + Z_c * up_bha) / (Z_p + Z_c)
    return omega, 2.0 * omega - down_pipe, 2.0 * omega - up_bha


# -- the driver ----------------------------------------------------------------------------------
# output columns, by name from the signal table (module constants: numba compiles them in)
_C_T, _C_OMEGA, _C_TORQUE, _C_D = column('t'), column('omega'), column('T'), column('d')
_C_W, _C_V, _C_U, _C_PHI = column('W'), column('v'), column('U'), column('phi')
_C_THETA, _C_THETA_DOT = column('theta'), column('theta_dot')
_C_SURFACE, _C_W0, _C_MOTOR = column('surface_torque'), column('W0'), column('motor_torque')


@njit
def _write_row(out, row, t, om_b, T, d, W, v, U, phi, theta, om_top, up_top, Zp, W0, tau_m):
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
    out[row, _C_SURFACE] = Zp * (om_top - up_top)   # -tau(0), the torque the drive applies
    out[row, _C_W0] = W0
    out[row, _C_MOTOR] = tau_m


@njit
def advance_waves(down_p, up_p, down_c, up_c, head, bnd, ax, surf, cut, law, scheme, sector, M,
                  coef, top_mode, command, W0, n_steps, out_every, out, last):
    """Advance the characteristic state n_steps wave steps in place.

    A row of `out` every `out_every` steps (none if out_every <= 0), and the outputs of the state
    reached in `last` (shape (1, len(COLUMNS)); also for n_steps = 0 and on an early stop).

    `command` is the top-drive speed [rad/s] (TOP_SPEED), the motor torque [N m] (TOP_INERTIA)
    or the damper's reference speed [rad/s] (TOP_DAMPER, impedance coef[K_DAMP]), W0 the weight
    on bit [N], both held over the call; the other arguments are the state and
    constants described in the module docstring, `law` the law vector, `scheme` the cutting scheme,
    `sector` 2 pi / nb [rad], M the axial mass [kg].

    Returns the wave steps completed: n_steps, or the index of the step whose bit state stopped
    being finite or turned a whole blade sector in one sub-step (`ax` and `last` then hold it).
    """
    n_pipe, n_bha = down_p.shape[0], down_c.shape[0]
    dt, h, n_sub = coef[K_DT], coef[K_H], int(coef[K_NSUB])
    Zp, Zc, I2, order = coef[K_ZP], coef[K_ZC], coef[K_I2], int(coef[K_ORDER])
    hp, hc, count = head[0], head[1], head[2]
    U, v, d, W, T = ax[1], ax[2], ax[3], ax[4], ax[5]
    om_b, om_top, theta, phi = bnd[B_OMEGA_BIT], bnd[B_OMEGA_TOP], bnd[B_THETA], bnd[B_PHI]
    hist = bnd[B_HIST] > 0.0
    om_prev, phi_prev, v_prev, U_prev = (bnd[B_OMEGA_PREV], bnd[B_PHI_PREV], bnd[B_V_PREV],
                                         bnd[B_U_PREV])
    up_top, down_joint, up_joint = bnd[B_UP_TOP], bnd[B_DOWN_JOINT], bnd[B_UP_JOINT]
    down_bit_old = bnd[B_DOWN_BIT]
    row = 0
    done = n_steps
    J_TD, damping = coef[K_JTD], coef[K_DAMP]
    # motor torque output: held (INERTIA); the torque that keeps the speed (SPEED); that plus
    # J_TD omega' (DAMPER: what a drive of inertia J_TD needs to be the damper)
    tau_m = command if top_mode == TOP_INERTIA else Zp * (om_top - up_top)
    for step in range(n_steps):
        hp = hp + 1 if hp + 1 < n_pipe else 0
        hc = hc + 1 if hc + 1 < n_bha else 0
        # what arrives at the boundaries at t + dt
        up_top, down_joint = up_p[hp], down_p[hp]
        up_joint, down_bit = up_c[hc], down_c[hc]
        # top boundary (the one place a second top-boundary function drops in)
        if top_mode == TOP_SPEED:
            om_top = command
            down_p[hp] = top_speed(up_top, command)
            tau_m = Zp * (om_top - up_top)
        elif top_mode == TOP_INERTIA:
            om_top, down_p[hp] = top_inertia(up_top, om_top, command, J_TD, Zp, dt)
        else:
            om_old = om_top
            om_top, down_p[hp] = top_damper(up_top, command, damping, Zp)
            tau_m = Zp * (om_top - up_top) + J_TD * (om_top - om_old) / dt
        theta += dt * om_top
        _, up_p[hp], down_c[hc] = joint(down_joint, up_joint, Zp, Zc)
        # bit boundary: n_sub implicit sub-steps, the incoming invariant linear in time
        failed = False
        for j in range(n_sub):
            down_b = down_bit_old + (down_bit - down_bit_old) * ((j + 1) / n_sub)
            if order == 2 and hist:   # BDF2: y1 = (4 y0 - y_prev) / 3 + (2 h / 3) y1'
                k = 2.0 * h / 3.0
                v_star = (4.0 * v - v_prev) / 3.0
                U_bar, phi_bar = (4.0 * U - U_prev) / 3.0, (4.0 * phi - phi_prev) / 3.0
                om_bar = (4.0 * om_b - om_prev) / 3.0
                if scheme == CHARACTERISTIC:
                    # depth of cut at the end of the sub-step, from the bit angle and position
                    # extrapolated there (the rock-fixed surface ahead is not cut yet)
                    d = depth_ahead(scheme, surf, cut, sector, 2.0 * phi - phi_prev,
                                    2.0 * U - U_prev)
                else:
                    # the upwind surface lives at the start of the sub-step: d there (first order)
                    d = depth_ahead(scheme, surf, cut, sector, phi, U)
            else:                     # backward Euler, d at the start (as the element kernel)
                k = h
                v_star, U_bar, phi_bar, om_bar = v, U, phi, om_b
                d = depth_ahead(scheme, surf, cut, sector, phi, U)
            if I2 > 0.0:   # I2 (om - om_bar) = k (Zc (down - om) - T)
                m_eff = I2 + k * Zc
                om_star = (I2 * om_bar + k * Zc * down_b) / m_eff
            else:          # algebraic: om = down - T / Zc
                m_eff, om_star = k * Zc, down_b
            om_new, v_new, W, T, d = bit_solve_switched(m_eff, om_star, M, v_star, W0, d, k, law,
                                                        om_b, v)
            phi_new = phi_bar + k * om_new
            U_new = U_bar + k * v_new
            if not (math.isfinite(om_new) and math.isfinite(v_new) and math.isfinite(U_new)
                    and math.isfinite(T) and math.isfinite(W) and abs(phi_new - phi) < sector):
                om_b, v, U, phi = om_new, v_new, U_new, phi_new
                failed = True
                break
            advance_surface(scheme, surf, cut, sector, phi, phi_new, U, U_new)
            om_prev, phi_prev, v_prev, U_prev = om_b, phi, v, U
            om_b, v, U, phi = om_new, v_new, U_new, phi_new
            hist = True
        if failed:
            done = step
            break
        up_c[hc] = 2.0 * om_b - down_bit
        down_bit_old = down_bit
        count += 1
        if out_every > 0 and (step + 1) % out_every == 0 and row < out.shape[0]:
            _write_row(out, row, count * dt, om_b, T, d, W, v, U, phi, theta, om_top, up_top,
                       Zp, W0, tau_m)
            row += 1
    _write_row(last, 0, count * dt, om_b, T, d, W, v, U, phi, theta, om_top, up_top, Zp, W0,
               tau_m)
    # the invariants that arrived stay readable (profile, surface torque)
    bnd[B_UP_TOP], bnd[B_DOWN_JOINT], bnd[B_UP_JOINT] = up_top, down_joint, up_joint
    bnd[B_DOWN_BIT], bnd[B_OMEGA_BIT], bnd[B_OMEGA_TOP] = down_bit_old, om_b, om_top
    bnd[B_THETA], bnd[B_PHI] = theta, phi
    bnd[B_HIST] = 1.0 if hist else 0.0
    bnd[B_OMEGA_PREV], bnd[B_PHI_PREV] = om_prev, phi_prev
    bnd[B_V_PREV], bnd[B_U_PREV] = v_prev, U_prev
    head[0], head[1], head[2] = hp, hc, count
    ax[0], ax[1], ax[2], ax[3], ax[4], ax[5] = count * dt, U, v, d, W, T
    return done


@njit
def interpolate_rows(grid, targets, tol, out):
    """Output rows at increasing `targets` [s] from increasing grid rows (column 0 the time).

    Each target takes the first grid row at or after it (to `tol` of a step) and the row before,
    linear in time between them; a target within `tol` steps of that row takes it itself. Row 0
    of `grid` is the state before row 1; targets before row 1 are read between rows 0 and 1.
    """
    k = 1
    last = grid.shape[0] - 1
    for i in range(targets.shape[0]):
        target = targets[i]
        while k < last and grid[k, 0] < target - tol * (grid[k, 0] - grid[k - 1, 0]):
            k += 1
        span = grid[k, 0] - grid[k - 1, 0]
        w = (target - grid[k - 1, 0]) / span if span > 0.0 else 1.0
        if w >= 1.0 - tol:
            for c in range(grid.shape[1]):
                out[i, c] = grid[k, c]
        else:
            for c in range(grid.shape[1]):
                out[i, c] = grid[k - 1, c] + w * (grid[k, c] - grid[k - 1, c])
        out[i, 0] = target


# -- state ----------------------------------------------------------------------------------------
@dataclass
class WaveState:
    """The arrays of the characteristic state (layout: module docstring)."""

    grid: WaveGrid
    down_p: np.ndarray
    up_p: np.ndarray
    down_c: np.ndarray
    up_c: np.ndarray
    head: np.ndarray
    bnd: np.ndarray
    ax: np.ndarray
    surf: np.ndarray
    cut: np.ndarray

    def copy(self) -> WaveState:
        """Return an independent duplicate of the state (its arrays copied)."""
        return WaveState(self.grid, *(getattr(self, k).copy() for k in
                                      ('down_p', 'up_p', 'down_c', 'up_c', 'head', 'bnd', 'ax',
                                       'surf', 'cut')))


def _state_from_profile(grid: WaveGrid, omega: np.ndarray, tau: np.ndarray, omega_bit: float,
                        axial: np.ndarray, surf: np.ndarray, cut: np.ndarray, theta: float,
                        phi: float) -> WaveState:
    """Invariants of the node profile omega(x), tau(x) (nodes 0 .. N) in the ring layout."""
    npp, nb = grid.n_pipe, grid.n_bha
    Zp, Zc = grid.Z_pipe, grid.Z_bha
    i_p, i_c = np.arange(npp), np.arange(nb)
    down_p, up_p = np.empty(npp), np.empty(npp)
    down_c, up_c = np.empty(nb), np.empty(nb)
    # head = 0: pipe node i (down) in slot -i, node i (up) in slot -(npp - i); BHA likewise
    down_p[(-i_p) % npp] = omega[i_p] - tau[i_p] / Zp
    up_p[(-(npp - (i_p + 1))) % npp] = omega[i_p + 1] + tau[i_p + 1] / Zp
    down_c[(-i_c) % nb] = omega[npp + i_c] - tau[npp + i_c] / Zc
    up_c[(-(nb - (i_c + 1))) % nb] = omega[npp + i_c + 1] + tau[npp + i_c + 1] / Zc
    n = npp + nb
    bnd = np.zeros(N_BND)
    bnd[B_UP_TOP] = omega[0] + tau[0] / Zp
    bnd[B_DOWN_JOINT] = omega[npp] - tau[npp] / Zp
    bnd[B_UP_JOINT] = omega[npp] + tau[npp] / Zc
    bnd[B_DOWN_BIT] = omega[n] - tau[n] / Zc
    bnd[B_OMEGA_BIT], bnd[B_OMEGA_TOP] = omega_bit, omega[0]
    bnd[B_THETA], bnd[B_PHI] = theta, phi
    return WaveState(grid, down_p, up_p, down_c, up_c, np.zeros(3, dtype=np.int64), bnd,
                     axial, surf, cut)


def initial_state(p: Params, grid: WaveGrid, start: str = 'paper', perturbation: float = 0.0
                  ) -> WaveState:
    """Return the state at t = 0 of `start` (the element simulator's starts, on this grid).

    'nominal': omega = Omega0 everywhere and tau = -T0 uniformly (pre-twisted: the exact nominal
    solution, a fixed point); the bit angle is the nominal twist -T0 / k_series.
    'paper': (18)-(19), untwisted (tau = 0) with the speed rising linearly with depth to
    (1 + dOmega0) Omega0, bit angle 0.
    Both: U = 0, the linear rock profile (16) with d0, v = V0 (1 + perturbation) and the bit's speed
    state times (1 + perturbation), as `Simulator.reset` perturbs the element chain.
    """
    if not math.isfinite(perturbation):
        raise ConfigError('perturbation', perturbation, 'a finite number')
    d = p.derived
    x = grid.x
    if start == 'nominal':
        omega = np.full(x.size, p.Omega0)
        tau = np.full(x.size, -d.T0)
        phi0 = -d.T0 / d.k_series
    elif start == 'paper':
        omega = p.Omega0 * (1.0 + p.dOmega0 * x / (p.L1 + p.L2))
        tau = np.zeros(x.size)
        phi0 = 0.0
    else:
        raise ConfigError('start', start, ' | '.join(STARTS))
    scheme = SCHEMES[p.cutting_scheme]
    surf, cut = initial_surface(scheme, p.N2, d.sector, phi0, 0.0, d.d0)
    axial = np.array([0.0, 0.0, d.V0 * (1.0 + perturbation), d.d0, p.W0, d.T0])
    return _state_from_profile(grid, omega, tau, omega[-1] * (1.0 + perturbation), axial, surf, cut,
                               0.0, phi0)


def nominal_state(p: Params, grid: WaveGrid, perturbation: float = 0.0) -> WaveState:
    """`initial_state(p, grid, 'nominal', perturbation)`."""
    return initial_state(p, grid, 'nominal', perturbation)


def paper_state(p: Params, grid: WaveGrid, perturbation: float = 0.0) -> WaveState:
    """`initial_state(p, grid, 'paper', perturbation)`."""
    return initial_state(p, grid, 'paper', perturbation)


def profile(state: WaveState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x [m], omega [rad/s], tau [N m]) at the grid nodes 0 .. N now (tau = G J Phi_x, x down).

    The top node holds the imposed speed, the joint node the interface values, the bit node the
    bit's speed and the torque the string applies there.
    """
    g = state.grid
    npp, nb = g.n_pipe, g.n_bha
    hp, hc = int(state.head[0]), int(state.head[1])
    b = state.bnd
    n = npp + nb
    down, up = np.empty(n + 1), np.empty(n + 1)
    i_p, i_c = np.arange(npp), np.arange(nb)
    down[i_p] = state.down_p[(hp - i_p) % npp]
    up[i_p + 1] = state.up_p[(hp - (npp - (i_p + 1))) % npp]
    up[0] = b[B_UP_TOP]
    down[npp] = b[B_DOWN_JOINT]
    omega = 0.5 * (up + down)
    tau = np.empty(n + 1)
    tau[:npp + 1] = 0.5 * g.Z_pipe * (up[:npp + 1] - down[:npp + 1])
    # BHA (node npp from its own side: the same omega and tau, by continuity)
    down_c = np.empty(nb + 1)
    up_c = np.empty(nb + 1)
    down_c[i_c] = state.down_c[(hc - i_c) % nb]
    up_c[i_c + 1] = state.up_c[(hc - (nb - (i_c + 1))) % nb]
    up_c[0] = b[B_UP_JOINT]
    down_c[nb] = b[B_DOWN_BIT]
    omega[npp + 1:] = 0.5 * (up_c[1:] + down_c[1:])
    tau[npp + 1:] = 0.5 * g.Z_bha * (up_c[1:] - down_c[1:])
    return g.x, omega, tau


def string_energy(state: WaveState) -> float:
    """Kinetic + elastic energy of pipe and BHA [J], exact on the grid.

    With omega = (up + down) / 2 and tau = Z (up - down) / 2 the energy density
    alpha rho J omega^2 / 2 + tau^2 / (2 G J) is Z (up^2 + down^2) / (4 c), so a cell dx = c dt
    holds Z dt (up^2 + down^2) / 4 of the invariants in flight in it. Each step changes the sum
    by exactly dt (omega_top tau_s - omega_bit tau_bit) (the shift is lossless, the joint too).
    """
    g = state.grid
    return 0.25 * g.dt * (g.Z_pipe * (np.sum(state.down_p ** 2) + np.sum(state.up_p ** 2))
                          + g.Z_bha * (np.sum(state.down_c ** 2) + np.sum(state.up_c ** 2)))


# -- the scheme ----------------------------------------------------------------------------------
class Characteristics(TorsionScheme):
    """M2 by characteristics (module docstring): the wave state on its grid, `advance_waves`.

    `grid` and `law` override the grid of the parameters (wave_dt, bit_substeps) and their
    bit-rock law vector (studies and tests).
    """

    name = 'characteristics'
    models = ('M2',)
    fixed_step = True
    step_key = 'wave_dt'
    modes = 'continuous'

    def __init__(self, params: Params, start: str = 'paper', perturbation: float = 0.0,
                 grid: WaveGrid | None = None, law: np.ndarray | None = None) -> None:
        super().__init__(params, start, perturbation)
        self.grid = self.grid_of(params) if grid is None else grid
        self.state = initial_state(params, self.grid, start, perturbation)
        self.law = law_vector(params) if law is None else law
        self.cutting = SCHEMES[params.cutting_scheme]
        self.coef = self.grid.coefficients(params.J_TD)

    @staticmethod
    def grid_of(params: Params) -> WaveGrid:
        """Return the grid the parameters ask for (wave_dt, bit_substeps)."""
        return build_grid(params, params.wave_dt, params.bit_substeps)

    @classmethod
    def step_for(cls, params: Params) -> float:
        """Return the wave step dx / c of the parameters' grid [s]."""
        return cls.grid_of(params).dt

    @classmethod
    def grid_points(cls, params: Params) -> int:
        """Grid nodes below the top (pipe and BHA cells)."""
        g = cls.grid_of(params)
        return g.n_pipe + g.n_bha

    @property
    def max_step(self) -> float:
        """The wave step [s] (fixed)."""
        return self.grid.dt

    @property
    def top_inertia(self) -> float:
        """J_TD [kg m^2]: the string's top cell is in the string's energy."""
        return self.params.J_TD

    @property
    def axial(self) -> np.ndarray:
        """[t, U, v, d, W, T] (SI)."""
        return self.state.ax

    @property
    def bit_angle(self) -> float:
        """The bit's angle [rad]."""
        return float(self.state.bnd[B_PHI])

    def advance(self, n_steps: int, dt: float, top_mode: int, command: float, W0: float,
                out: np.ndarray, out_every: int, last: np.ndarray) -> int:
        """`advance_waves` over `n_steps` wave steps (`dt` is the grid's)."""
        s, p = self.state, self.params
        return advance_waves(s.down_p, s.up_p, s.down_c, s.up_c, s.head, s.bnd, s.ax, s.surf,
                             s.cut, self.law, self.cutting, p.derived.sector, p.M, self.coef,
                             top_mode, float(command), float(W0), int(n_steps), int(out_every),
                             out, last)

    def set_damping(self, damping: float) -> None:
        """Set the damper's impedance [N m s/rad] (coef[K_DAMP])."""
        self.coef[K_DAMP] = damping

    def rock_surface(self) -> tuple[np.ndarray, np.ndarray]:
        """(surf, cut) of the rock surface."""
        return self.state.surf, self.state.cut

    def profile(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x, omega, tau) at the grid nodes, exact (`profile`)."""
        return profile(self.state)

    def string_energy(self) -> float:
        """Return the exact grid energy (`string_energy`) plus 1/2 I2 omega_b^2 [J]."""
        om_b = self.state.bnd[B_OMEGA_BIT]
        return string_energy(self.state) + 0.5 * self.grid.I2 * om_b ** 2

    def top_speed(self) -> float:
        """Return the top's speed [rad/s]."""
        return float(self.state.bnd[B_OMEGA_TOP])

    @property
    def node_inertia(self) -> np.ndarray:
        """Inertia alpha rho J dx at the grid nodes (half each side at the joint; + I2, bit)."""
        p, g = self.params, self.grid
        J = np.where(g.x[1:] < p.L1, p.derived.J1, p.derived.J2)
        m = p.alpha * p.rho * J * g.dx
        m[g.n_pipe - 1] = p.alpha * p.rho * (p.derived.J1 + p.derived.J2) * g.dx / 2
        m[-1] = p.alpha * p.rho * p.derived.J2 * g.dx / 2 + g.I2
        return m

    def node_torques(self, T: float) -> np.ndarray:
        """(tau_i+1 - tau_i-1) / 2 at the nodes, -T - (tau_N-1 + tau_N) / 2 at the bit [N m]."""
        tau = self.profile()[2]
        torque = np.empty(tau.size - 1)
        torque[:-1] = 0.5 * (tau[2:] - tau[:-2])
        torque[-1] = -T - 0.5 * (tau[-2] + tau[-1])
        return torque


class WaveRun(Characteristics):
    """`Characteristics` with the paper's ideal drive and `run` for batch use, tests and studies.

    Outputs come at grid times only: every `out_every` wave steps of `grid.dt`.
    """

    def __init__(self, p: Params, grid: WaveGrid | None = None, start: str = 'paper',
                 perturbation: float = 0.0, law: np.ndarray | None = None) -> None:
        super().__init__(p, start, perturbation, build_grid(p) if grid is None else grid, law)
        self.coef = self.grid.coefficients()
        self.top_mode = TOP_SPEED
        self.command = p.Omega0
        self.W0 = p.W0
        self._none = np.empty((0, len(COLUMNS)))
        self.last = np.empty((1, len(COLUMNS)))
        self.step(0)

    @property
    def t(self) -> float:
        """Simulated time [s] (a multiple of grid.dt)."""
        return float(self.state.ax[0])

    def step(self, n_steps: int, out: np.ndarray | None = None, out_every: int = 0) -> int:
        """Advance `n_steps` wave steps, writing rows to `out` every `out_every`; steps done."""
        return self.advance(n_steps, self.grid.dt, self.top_mode, self.command, self.W0,
                            self._none if out is None else out, out_every, self.last)

    def run(self, duration: float, out_every: int | None = None,
            sample_period: float = 1e-3) -> np.ndarray:
        """Advance by about `duration` [s] (whole wave steps); return the output rows.

        A row every `out_every` wave steps, by default the nearest whole number of steps to
        `sample_period` [s]. ModelError if the state stops being finite.
        """
        if out_every is None:
            out_every = max(1, int(round(sample_period / self.grid.dt)))
        n_steps = int(round(duration / self.grid.dt))
        rows = n_steps // out_every
        out = np.empty((rows, len(COLUMNS)))
        done = self.step(rows * out_every, out, out_every)
        if done < rows * out_every:
            raise ModelError(self.t, 'omega', 'is no longer finite or turned a blade sector in '
                             'one step; the run ends here')
        return out
