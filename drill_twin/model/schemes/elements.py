"""The element scheme: M1 and M2 as one chain of lumped nodes, stepped by one compiled loop.

Each step of length dt [s] (from t to t + dt):

1. the depth of the uncut rock ahead of the blades from the rock surface, the bit position U and
   the bit angle (explicit); the implicit step switches it off if the bit turns backward
   (`bit_solve.bit_solve_switched`);
2. chain nodes 1..n-1: symplectic Euler, omega += dt F(Phi) / m, then Phi += dt omega;
3. bit node n and axial speed v: implicit (backward Euler) in (omega_b, v) because the regularised
   law is stiff (c1 = 1e-5 m/s gives an axial time constant near 4 us, c2 and c3 a torsional one of
   microseconds at the bit):
       m_n (omega_b - omega_b0) = dt (k_n (Phi_n-1 - Phi_n) - T(d, omega_b, v))      [eq. 2 / 4]
       M (v - v0)              = dt (W0 - W(d, omega_b, v))                          [eq. 1]
   by `bit_solve.bit_solve_switched` (the solver of the characteristics scheme too) with
   omega_star = omega_b0 + dt k_n (Phi_n-1 - Phi_n) / m_n, from the guess (omega_b0, v0);
4. the top drive turns at the commanded speed (or, with the drive in the loop, its inertia moves
   under the held motor torque, or the matched damper of impedance matching sets its speed: the
   `top_mode` of `advance`); U += dt v; the rock surface advances (`cutting`).

Signs follow NOTES.md erratum 1: W and T are the rock's reactions, M U'' = W0 - W and
I Phi'' + C (Phi - Theta) = -T.
"""
from __future__ import annotations

import math

import numpy as np

from drill_twin.model._jit import njit
from drill_twin.model.bit_rock import law_vector
from drill_twin.model.bit_solve import bit_solve_switched
from drill_twin.model.cutting import SCHEMES, advance_surface, depth_ahead, initial_surface
from drill_twin.model.params import Params
from drill_twin.model.schemes.base import TOP_DAMPER, TOP_INERTIA, TOP_SPEED, TorsionScheme
from drill_twin.model.signals import column
from drill_twin.model.torsion import build_chain

__all__ = ['Elements', 'advance']

_STABILITY_MARGIN = 0.9   # keep the step this far below the explicit stability limit
# output columns, by name from the signal table (module constants: numba compiles them in)
_C_T, _C_OMEGA, _C_TORQUE, _C_D = column('t'), column('omega'), column('T'), column('d')
_C_W, _C_V, _C_U, _C_PHI = column('W'), column('v'), column('U'), column('phi')
_C_THETA, _C_THETA_DOT = column('theta'), column('theta_dot')
_C_SURFACE, _C_W0, _C_MOTOR = column('surface_torque'), column('W0'), column('motor_torque')


@njit
def _write_row(out, row, t, phi, om, kel, T, d, W, v, U, W0, tau_m):
    """Write the outputs of the chain into out[row]: one line per signal of `signals.SIGNALS`."""
    n = phi.shape[0] - 1
    out[row, _C_T] = t
    out[row, _C_OMEGA] = om[n]
    out[row, _C_TORQUE] = T
    out[row, _C_D] = d
    out[row, _C_W] = W
    out[row, _C_V] = v
    out[row, _C_U] = U
    out[row, _C_PHI] = phi[n]
    out[row, _C_THETA] = phi[0]
    out[row, _C_THETA_DOT] = om[0]
    out[row, _C_SURFACE] = kel[1] * (phi[0] - phi[1])
    out[row, _C_W0] = W0
    out[row, _C_MOTOR] = tau_m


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
        d = depth_ahead(scheme, surf, cut, sector, phi[n], U)
        F_el = kel[n] * (phi[n - 1] - phi[n])
        for i in range(1, n):
            torque = kel[i] * (phi[i - 1] - phi[i]) - kel[i + 1] * (phi[i] - phi[i + 1])
            om[i] += dt / mass[i] * torque
        # m_n (om_b - om_n) = dt (F_el - T) as m_n (om_b - om_star) = -dt T
        om_b, v_new, W, T, d = bit_solve_switched(mass[n], om[n] + dt * F_el / mass[n], M, v, W0,
                                                  d, dt, law, om[n], v)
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
            _write_row(last, 0, t, phi, om, kel, T, d, W, v_new, U_new, W0, tau_m)
            return step
        advance_surface(scheme, surf, cut, sector, phi_bit_old, phi[n], U, U_new)
        U, v = U_new, v_new
        if out_every > 0 and (step + 1) % out_every == 0 and row < out.shape[0]:
            _write_row(out, row, t, phi, om, kel, T, d, W, v, U, W0, tau_m)
            row += 1
    ax[0], ax[1], ax[2], ax[3], ax[4], ax[5] = t, U, v, d, W, T
    if top_mode == TOP_SPEED or (top_mode == TOP_DAMPER and n_steps == 0):
        tau_m = kel[1] * (phi[0] - phi[1])
    _write_row(last, 0, t, phi, om, kel, T, d, W, v, U, W0, tau_m)
    return n_steps


class ChainScheme(TorsionScheme):
    """What a lumped chain state answers alike (paper string and well): nodes 0..n from the top.

    A subclass holds `chain` (a `torsion.Chain`: x, mass, stiffness, n), the nodes' angles `phi`
    and speeds `om` [rad, rad/s], `ax` ([t, U, v, d, W, T]), the rock surface `surf`, `cut` and
    its largest step `_max_step` [s].
    """

    @property
    def max_step(self) -> float:
        """The largest step [s]."""
        return self._max_step

    @property
    def top_inertia(self) -> float:
        """J_TD plus the top node's half element [kg m^2]: node 0 carries both."""
        return self.params.J_TD + self.chain.mass[0]

    @property
    def axial(self) -> np.ndarray:
        """[t, U, v, d, W, T] (SI)."""
        return self.ax

    @property
    def bit_angle(self) -> float:
        """The bit node's angle [rad]."""
        return float(self.phi[-1])

    def rock_surface(self) -> tuple[np.ndarray, np.ndarray]:
        """(surf, cut) of the rock surface."""
        return self.surf, self.cut

    def profile(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return the chain's nodes; tau the mean of its two elements' torques (ends: one)."""
        element = self.chain.stiffness[1:] * (self.phi[1:] - self.phi[:-1])
        tau = np.concatenate(([element[0]], 0.5 * (element[:-1] + element[1:]), [element[-1]]))
        return self.chain.x.copy(), self.om.copy(), tau

    def string_energy(self) -> float:
        """Sum 1/2 m_i omega_i^2 over nodes 1..n plus sum 1/2 k_e (Phi_e-1 - Phi_e)^2 [J]."""
        dphi = self.phi[:-1] - self.phi[1:]
        return float(0.5 * np.sum(self.chain.mass[1:] * self.om[1:] ** 2)
                     + 0.5 * np.sum(self.chain.stiffness[1:] * dphi ** 2))

    def top_speed(self) -> float:
        """Node 0's speed [rad/s]."""
        return float(self.om[0])

    @property
    def node_inertia(self) -> np.ndarray:
        """The chain's node inertias 1..n [kg m^2]."""
        return self.chain.mass[1:]

    def node_torques(self, T: float) -> np.ndarray:
        """Spring torques in minus out at nodes 1..n [N m], the torque on bit `T` out of the bit.

        Side friction and damping (a well's) are not included.
        """
        n, phi, k = self.chain.n, self.phi, np.append(self.chain.stiffness, 0.0)
        torque_in = k[1:n + 1] * (phi[:n] - phi[1:])
        torque_out = np.append(k[2:n + 1] * (phi[1:n] - phi[2:]), T)
        return torque_in - torque_out


class Elements(ChainScheme):
    """M1 (one element: the spring C and the bit inertia I) and M2 by N1 lumped elements.

    The chain of `torsion.build_chain` stepped by `advance` (module docstring) with any step up
    to 0.9 of the explicit stability limit (and at most `dt`).
    """

    name = 'elements'
    models = ('M1', 'M2')
    fixed_step = False
    step_key = 'dt'
    modes = 'chain'

    def __init__(self, params: Params, start: str = 'paper', perturbation: float = 0.0) -> None:
        super().__init__(params, start, perturbation)
        p, d = params, params.derived
        self.chain = build_chain(p)
        self.law = law_vector(p)
        self.cutting = SCHEMES[p.cutting_scheme]
        self._max_step = min(p.dt, _STABILITY_MARGIN * self.chain.stable_step())
        n = self.chain.n
        if start == 'nominal':
            self.phi = self.chain.nominal_twist(d.T0)
            self.om = np.full(n + 1, p.Omega0)
        else:  # (18), (19): untwisted, speed rising linearly with depth to (1 + dOmega0) Omega0
            self.phi = np.zeros(n + 1)
            self.om = p.Omega0 * (1.0 + p.dOmega0 * self.chain.x / (p.L1 + p.L2))
        self.om[n] *= 1.0 + perturbation
        self.ax = np.array([0.0, 0.0, d.V0 * (1.0 + perturbation), d.d0, p.W0, d.T0])
        self.surf, self.cut = initial_surface(self.cutting, p.N2, d.sector, self.phi[n], 0.0,
                                              d.d0)
        self.damping = 0.0

    @classmethod
    def step_for(cls, params: Params) -> float:
        """min(dt, 0.9 x the chain's stable step) [s]."""
        return min(params.dt, _STABILITY_MARGIN * build_chain(params).stable_step())

    @classmethod
    def grid_points(cls, params: Params) -> int:
        """Return the chain's nodes below the top (1 for M1, N1 for M2)."""
        return build_chain(params).n

    @classmethod
    def describe(cls, params: Params) -> str:
        """'elements, N1 = 64' (M2); M1 is one element."""
        return f'elements, N1 = {params.N1}' if params.model == 'M2' else 'one element'

    def advance(self, n_steps: int, dt: float, top_mode: int, command: float, W0: float,
                out: np.ndarray, out_every: int, last: np.ndarray) -> int:
        """`advance` of the chain over `n_steps` steps of `dt` [s]."""
        p = self.params
        return advance(self.phi, self.om, self.chain.mass, self.chain.stiffness, self.ax,
                       self.surf, self.cut, self.law, self.cutting, p.derived.sector, p.M,
                       command, W0, dt, n_steps, out_every, out, last, top_mode,
                       self.top_inertia, self.damping)

    def set_damping(self, damping: float) -> None:
        """Set the damper's impedance [N m s/rad]."""
        self.damping = damping
