"""The stepping kernel shared by M1 and M2: one compiled loop, one copy of the physics.

Each step of length dt [s] (from t to t + dt):

1. depth of cut d from the rock surface, the bit position U and the bit angle (explicit);
2. chain nodes 1..n-1: symplectic Euler, omega += dt F(Phi) / m, then Phi += dt omega;
3. bit node n and axial speed v: implicit (backward Euler) in (omega_b, v) because the regularised
   law is stiff (c1 = 1e-5 m/s gives an axial time constant near 4 us, c2 and c3 a torsional one of
   microseconds at the bit):
       m_n (omega_b - omega_b0) = dt (k_n (Phi_n-1 - Phi_n) - T(d, omega_b, v))      [eq. 2 / 4]
       M (v - v0)              = dt (W0 - W(d, omega_b, v))                          [eq. 1]
   by `bit_solve.bit_solve` (the solver of the characteristics scheme too) with
   omega_star = omega_b0 + dt k_n (Phi_n-1 - Phi_n) / m_n, from the guess (omega_b0, v0);
4. the top drive turns at the commanded speed (or, with the drive in the loop, its inertia moves
   under the held motor torque, or the matched damper of impedance matching sets its speed: the
   `top_mode` of `advance`); U += dt v; the rock surface advances (`cutting`).

Signs follow NOTES.md erratum 1: W and T are the rock's reactions, M U'' = W0 - W and
I Phi'' + C (Phi - Theta) = -T.
"""
from __future__ import annotations

import math

from drill_twin.model._jit import njit
from drill_twin.model.bit_solve import bit_solve
from drill_twin.model.cutting import advance_surface, depth_of_cut
from drill_twin.model.signals import COLUMNS, column

__all__ = ['OUTPUTS', 'TOP_SPEED', 'TOP_INERTIA', 'TOP_DAMPER', 'advance', 'store_row']

OUTPUTS = COLUMNS  # columns of the output rows (`signals.SIGNALS`)
# Column indices: module constants, so numba compiles them in.
_C_T, _C_OMEGA, _C_TORQUE, _C_D = column('t'), column('omega'), column('T'), column('d')
_C_W, _C_V, _C_U, _C_PHI = column('W'), column('v'), column('U'), column('phi')
_C_THETA, _C_THETA_DOT = column('theta'), column('theta_dot')
_C_SURFACE, _C_W0 = column('surface_torque'), column('W0')
_C_MOTOR = column('motor_torque')
#: top boundary modes (shared with `characteristics`): imposed speed (the paper's ideal drive),
#: the top-drive inertia under a held motor torque, the matched damper of impedance matching
TOP_SPEED, TOP_INERTIA, TOP_DAMPER = 0, 1, 2


@njit
def store_row(out, row, t, omega, T, d, W, v, U, phi, theta, theta_dot, surface_torque, W0,
              motor_torque):
    """Write one output row (the columns of `signals.SIGNALS`, SI units) into out[row]."""
    out[row, _C_T], out[row, _C_OMEGA], out[row, _C_TORQUE], out[row, _C_D] = t, omega, T, d
    out[row, _C_W], out[row, _C_V], out[row, _C_U], out[row, _C_PHI] = W, v, U, phi
    out[row, _C_THETA], out[row, _C_THETA_DOT] = theta, theta_dot
    out[row, _C_SURFACE], out[row, _C_W0] = surface_torque, W0
    out[row, _C_MOTOR] = motor_torque


@njit
def advance(phi, om, mass, kel, ax, surf, cut, law, scheme, sector, M, command, W0, dt,
            n_steps, out_every, out, last, top_mode, J_TD, damping):
    """Advance the state n_steps steps of dt [s] in place; a row of `out` every out_every steps.

    The outputs of the state reached (after the last step taken) go into `last`, shape
    (1, len(OUTPUTS)), also when no step is taken (n_steps = 0) or the run stops early.

    Parameters
    ----------
    phi, om : ndarray
        Node angles [rad] and speeds [rad/s], node 0 the top drive, node n the bit.
    mass, kel : ndarray
        Node inertias [kg m^2] and element stiffnesses [N m/rad] (`torsion.Chain`).
    ax : ndarray
        Scalar state: t [s], U [m], v [m/s], then the last d [m], W [N], T [N m].
    surf, cut : ndarray
        Rock surface state (`cutting`).
    law : ndarray
        Bit-rock law vector (`bit_rock.law_vector`).
    scheme : int
        Cutting scheme (`cutting.CHARACTERISTIC` or `cutting.UPWIND`).
    sector : float
        2 pi / nb [rad].
    M : float
        Axial mass [kg].
    command, W0 : float
        The top command and the weight on bit [N], held over the call: per `top_mode` the
        top-drive speed [rad/s] (TOP_SPEED), the motor torque [N m] (TOP_INERTIA) or the
        damper's reference speed [rad/s] (TOP_DAMPER).
    out : ndarray
        (n_steps // out_every, len(OUTPUTS)) rows; may have zero rows.
    last : ndarray
        (1, len(OUTPUTS)): the outputs of the state reached.
    top_mode : int
        TOP_SPEED: node 0 turns at `command` (the paper's imposed speed). TOP_INERTIA: node 0 is
        the top drive's inertia J_TD [kg m^2], J_TD omega_0' = tau_m - k_1 (Phi_0 - Phi_1),
        symplectic Euler like the chain's nodes (stable: J_TD is far heavier than any node).
        TOP_DAMPER: omega_0 = command - k_1 (Phi_0 - Phi_1) / damping [N m s/rad], implicit in
        Phi_0 (unconditionally stable).

    Returns
    -------
    int
        Steps completed: n_steps, or the index of the step whose state stopped being finite or
        whose bit turned a whole blade sector (then `ax` holds that step's values).
    """
    n = phi.shape[0] - 1
    t, U, v = ax[0], ax[1], ax[2]
    d, W, T = ax[3], ax[4], ax[5]
    row = 0
    # the motor torque output: held (TOP_INERTIA), the string's torque at the top (TOP_SPEED:
    # the torque that keeps the imposed speed, set at the rows), or J_TD omega_0' + that (DAMPER)
    tau_m = command if top_mode == TOP_INERTIA else kel[1] * (phi[0] - phi[1])
    om_old = om[0]
    for step in range(n_steps):
        d = depth_of_cut(scheme, surf, cut, sector, phi[n], om[n], U)
        F_el = kel[n] * (phi[n - 1] - phi[n])
        for i in range(1, n):
            torque = kel[i] * (phi[i - 1] - phi[i]) - kel[i + 1] * (phi[i] - phi[i + 1])
            om[i] += dt / mass[i] * torque
        # m_n (om_b - om_n) = dt (F_el - T) as m_n (om_b - om_star) = -dt T
        om_b, v_new, W, T = bit_solve(mass[n], om[n] + dt * F_el / mass[n], M, v, W0, d, dt, law,
                                      om[n], v)
        om[n] = om_b
        if top_mode == TOP_SPEED:
            om[0] = command
        elif top_mode == TOP_INERTIA:
            om[0] += dt / J_TD * (command - kel[1] * (phi[0] - phi[1]))
        else:   # omega_0 = ref - k1 (Phi_0 + dt omega_0 - Phi_1 - dt omega_1) / D
            om_old = om[0]
            om[0] = ((command - kel[1] * (phi[0] - phi[1] - dt * om[1]) / damping)
                     / (1.0 + dt * kel[1] / damping))
        phi_bit_old = phi[n]
        for i in range(n + 1):
            phi[i] += dt * om[i]
        if top_mode == TOP_SPEED:
            tau_m = kel[1] * (phi[0] - phi[1])
        elif top_mode == TOP_DAMPER:
            tau_m = kel[1] * (phi[0] - phi[1]) + J_TD * (om[0] - om_old) / dt
        U_new = U + dt * v_new
        t += dt
        # Stop on a non-finite state, or a bit that turns a whole blade sector in one step (the
        # step is then far too long for the cutting, and the surface update would never end).
        if not (math.isfinite(om_b) and math.isfinite(v_new) and math.isfinite(U_new)
                and math.isfinite(T) and math.isfinite(W) and abs(dt * om_b) < sector
                and math.isfinite(om[0])):
            ax[0], ax[1], ax[2], ax[3], ax[4], ax[5] = t, U_new, v_new, d, W, T
            store_row(last, 0, t, om_b, T, d, W, v_new, U_new, phi[n], phi[0], om[0],
                      kel[1] * (phi[0] - phi[1]), W0, tau_m)
            return step
        advance_surface(scheme, surf, cut, sector, phi_bit_old, phi[n], U, U_new)
        U, v = U_new, v_new
        if out_every > 0 and (step + 1) % out_every == 0 and row < out.shape[0]:
            store_row(out, row, t, om[n], T, d, W, v, U, phi[n], phi[0], om[0],
                      kel[1] * (phi[0] - phi[1]), W0, tau_m)
            row += 1
    ax[0], ax[1], ax[2], ax[3], ax[4], ax[5] = t, U, v, d, W, T
    if top_mode == TOP_SPEED or (top_mode == TOP_DAMPER and n_steps == 0):
        tau_m = kel[1] * (phi[0] - phi[1])
    store_row(last, 0, t, om[n], T, d, W, v, U, phi[n], phi[0], om[0], kel[1] * (phi[0] - phi[1]),
              W0, tau_m)
    return n_steps
