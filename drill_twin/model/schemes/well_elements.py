"""A real well by lumped elements, the cross-check of `well_characteristics`.

``torsion_scheme: elements`` with a ``well:``.

The chain (`well_chain`): N1 elements shared among the sections in proportion to their lengths
(largest remainders, at least one each), each section split into equal elements of its exact
length (no rounding); element e joining nodes e-1 and e has stiffness G J / h, and half its
inertia rho J h, its side friction (f_s at the element's middle times h) and its damping (c_v
rho J h) go to each of its nodes; the bit node carries the bit inertia (1 - alpha) I as well.

Each step of dt (at most 0.9 of the explicit stability limit and `dt`): the nodes' speeds by
symplectic Euler from the spring torques, with the damping implicit and the set-valued side
friction solved exactly per node, the law of `well_characteristics` (Aarsnes & Shor's): with
B = m omega / dt + (spring torque) and A = m / dt + D, omega = (B - clip(B, -lim, lim)) / A, lim
the static limit while the node turned slower than omega_th at the last step, ratio times it
otherwise (omega = 0 exactly where friction takes the whole torque); then the angles. The top
node (J_TD plus its half element) by the same law under TOP_INERTIA, with the well's PI
(``drive:``) updated at the first step at or after each multiple of its period; TOP_SPEED and
TOP_DAMPER as `elements`. The bit: off bottom the free end by the law above; on bottom the
paper's bit-rock law as `elements` solves it, without side friction or damping at the bit node.
The surface torque is the top element's spring torque.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drill_twin.errors import ConfigError
from drill_twin.model._jit import njit
from drill_twin.model.bit_rock import law_vector
from drill_twin.model.bit_solve import bit_solve_switched
from drill_twin.model.cutting import SCHEMES, advance_surface, depth_ahead, initial_surface
from drill_twin.model.params import Params
from drill_twin.model.schemes.base import TOP_INERTIA, TOP_SPEED
from drill_twin.model.schemes.elements import ChainScheme, _write_row
from drill_twin.model.torsion import Chain
from drill_twin.model.well import Well, friction_per_metre

__all__ = ['WellElements', 'WellChain', 'well_chain', 'advance_well_chain']

_STABILITY_MARGIN = 0.9
(_B_TAU_M, _B_SP, _B_INTEG, _B_PI_NEXT) = range(4)
_N_BND = 4
(_K_JTD, _K_DAMP, _K_TH, _K_RATIO, _K_ONB, _K_PI, _K_KP, _K_KI, _K_PERIOD, _K_SP, _K_LAG,
 _K_TMIN, _K_TMAX) = range(13)
_N_COEF = 13


@dataclass(frozen=True)
class WellChain(Chain):
    """A `Chain` with the well's lumped side friction and damping at its nodes."""

    F_s: np.ndarray               # static friction limit at the nodes [N m]
    D: np.ndarray                 # damping at the nodes [N m s/rad]
    elements: tuple[int, ...]     # elements per section, from the top


def well_chain(well: Well, n_elements: int, I2: float = 0.0) -> WellChain:
    """Build the lumped chain of `well` with `n_elements` elements (module docstring).

    `I2` [kg m^2] is added at the bit node.
    """
    sections = well.from_top()
    if n_elements < len(sections):
        raise ConfigError('N1', n_elements, f'>= {len(sections)} (an element per section)')
    share = [n_elements * s.length / well.md for s in sections]
    counts = [max(1, int(x)) for x in share]
    while sum(counts) < n_elements:   # the largest remainders get the elements left over
        k = max(range(len(counts)), key=lambda j: share[j] - counts[j])
        counts[k] += 1
    while sum(counts) > n_elements:   # the sections lifted to one element take them back
        k = max(range(len(counts)), key=lambda j: counts[j])
        counts[k] -= 1
    hs, Js, Gs, rhos, fs, ds = [], [], [], [], [], []
    top = 0.0
    for s, n in zip(sections, counts):
        h = s.length / n
        mid = top + (np.arange(n) + 0.5) * h
        hs.append(np.full(n, h))
        Js.append(np.full(n, s.J))
        Gs.append(np.full(n, s.G))
        rhos.append(np.full(n, s.rho))
        fs.append(friction_per_metre(well, s, mid) * h)
        ds.append(np.full(n, well.c_v * s.rho * s.J * h))
        top += s.length
    h, J, G, rho = (np.concatenate(a) for a in (hs, Js, Gs, rhos))
    f_el, d_el = np.concatenate(fs), np.concatenate(ds)

    def to_nodes(c: np.ndarray) -> np.ndarray:
        node = np.zeros(c.size + 1)
        node[:-1] += 0.5 * c
        node[1:] += 0.5 * c
        return node

    mass = to_nodes(rho * J * h)
    mass[-1] += I2
    return WellChain(mass, np.concatenate(([0.0], G * J / h)),
                     np.concatenate(([0.0], np.cumsum(h))), to_nodes(f_el), to_nodes(d_el),
                     tuple(counts))


@njit
def _held(B, A, lim):
    """(B - clip(B, -lim, lim)) / A: the node's speed under set-valued friction |F| <= lim."""
    return (B - min(max(B, -lim), lim)) / A


@njit
def advance_well_chain(phi, om, mass, kel, Fs, Fd, D, bnd, ax, surf, cut, law, scheme, sector, M,
                       coef, top_mode, command, W0, dt, n_steps, out_every, out, last):
    """Advance the well's chain `n_steps` steps of `dt` [s] in place (module docstring).

    Outputs as `elements.advance`: a row of `out` every `out_every` steps, the state reached in
    `last`. Returns the steps completed (fewer if the state stopped being finite or the bit
    turned a blade sector in one step).
    """
    n = phi.shape[0] - 1
    t, U, v, d, W, T = ax[0], ax[1], ax[2], ax[3], ax[4], ax[5]
    J_TD, damping, th = coef[_K_JTD], coef[_K_DAMP], coef[_K_TH]   # ratio: in F_d already
    on_bottom = coef[_K_ONB] > 0.0
    pi_on = coef[_K_PI] > 0.0 and top_mode == TOP_INERTIA
    Kp, Ki, period = coef[_K_KP], coef[_K_KI], coef[_K_PERIOD]
    target, lag, tmin, tmax = coef[_K_SP], coef[_K_LAG], coef[_K_TMIN], coef[_K_TMAX]
    tau_m, sp, integ, pi_next = bnd[_B_TAU_M], bnd[_B_SP], bnd[_B_INTEG], bnd[_B_PI_NEXT]
    if top_mode == TOP_INERTIA and not pi_on:
        tau_m = command
    row = 0
    done = n_steps
    for step in range(n_steps):
        if pi_on and t >= pi_next - 0.5 * dt:   # the PI at each multiple of its period
            sp = sp + (target - sp) * period / lag if lag > 0.0 else target
            e = sp - om[0]
            integ += e * period
            tau_m = min(max(Kp * e + Ki * integ, tmin), tmax)
            pi_next += period
        for i in range(1, n):
            torque = kel[i] * (phi[i - 1] - phi[i]) - kel[i + 1] * (phi[i] - phi[i + 1])
            lim = Fs[i] if abs(om[i]) < th else Fd[i]
            m = mass[i] / dt
            om[i] = _held(m * om[i] + torque, m + D[i], lim)
        F_el = kel[n] * (phi[n - 1] - phi[n])
        if on_bottom:
            d = depth_ahead(scheme, surf, cut, sector, phi[n], U)
            om_b, v_new, W, T, d = bit_solve_switched(mass[n], om[n] + dt * F_el / mass[n], M,
                                                      v, W0, d, dt, law, om[n], v)
        else:
            lim = Fs[n] if abs(om[n]) < th else Fd[n]
            m = mass[n] / dt
            om_b = _held(m * om[n] + F_el, m + D[n], lim)
            v_new, W, T, d = 0.0, 0.0, 0.0, 0.0
        om[n] = om_b
        spring = kel[1] * (phi[0] - phi[1])
        if top_mode == TOP_SPEED:
            om[0] = command
        elif top_mode == TOP_INERTIA:
            lim = Fs[0] if abs(om[0]) < th else Fd[0]
            m = J_TD / dt
            om[0] = _held(m * om[0] + tau_m - spring, m + D[0], lim)
        else:
            om[0] = ((command - kel[1] * (phi[0] - phi[1] - dt * om[1]) / damping)
                     / (1.0 + dt * kel[1] / damping))
        phi_bit_old = phi[n]
        for i in range(n + 1):
            phi[i] += dt * om[i]
        if top_mode != TOP_INERTIA:
            tau_m = kel[1] * (phi[0] - phi[1])
        U_new = U + dt * v_new
        t += dt
        if not (math.isfinite(om_b) and math.isfinite(v_new) and math.isfinite(U_new)
                and math.isfinite(T) and math.isfinite(W) and abs(dt * om_b) < sector
                and math.isfinite(om[0])):
            U, v = U_new, v_new
            done = step
            break
        if on_bottom:
            advance_surface(scheme, surf, cut, sector, phi_bit_old, phi[n], U, U_new)
        U, v = U_new, v_new
        if out_every > 0 and (step + 1) % out_every == 0 and row < out.shape[0]:
            _write_row(out, row, t, phi, om, kel, T, d, W, v, U, W0, tau_m)
            row += 1
    ax[0], ax[1], ax[2], ax[3], ax[4], ax[5] = t, U, v, d, W, T
    bnd[_B_TAU_M], bnd[_B_SP], bnd[_B_INTEG], bnd[_B_PI_NEXT] = tau_m, sp, integ, pi_next
    _write_row(last, 0, t, phi, om, kel, T, d, W, v, U, W0, tau_m)
    return done


class WellElements(ChainScheme):
    """The well by lumped elements (module docstring): `advance_well_chain` on `well_chain`."""

    name = 'elements'
    models = ('M2',)
    fixed_step = False
    step_key = 'dt'
    modes = 'chain'

    def __init__(self, params: Params, start: str = 'paper', perturbation: float = 0.0) -> None:
        super().__init__(params, start, perturbation)
        p, der = params, params.derived
        well = self.well = params.well
        self.start = start = well.start
        ch = self.chain = well_chain(well, p.N1, der.I2)
        self.law = law_vector(p)
        self.cutting = SCHEMES[p.cutting_scheme]
        self._max_step = min(p.dt, _STABILITY_MARGIN * ch.stable_step())
        self.F_d = well.ratio * ch.F_s
        on_bottom = well.bit == 'on_bottom'
        n = ch.n
        if start == 'rest':
            self.phi, self.om = np.zeros(n + 1), np.zeros(n + 1)
        elif start == 'paper':
            self.phi = np.zeros(n + 1)
            self.om = p.Omega0 * (1.0 + p.dOmega0 * ch.x / ch.x[-1])
        elif start == 'nominal':
            w = p.Omega0
            lim = np.where(abs(w) < well.omega_th, ch.F_s, self.F_d)
            load = lim * np.sign(w) + ch.D * w
            if on_bottom:
                load[-1] += der.T0
            torque = np.cumsum(load[::-1])[::-1][1:]   # element e carries the nodes below it
            self.phi = ch.nominal_twist(torque)
            self.om = np.full(n + 1, w)
        else:
            raise ConfigError('well.start', start, 'rest | paper | nominal')
        if on_bottom:
            self.om[n] *= 1.0 + perturbation
            self.ax = np.array([0.0, 0.0, der.V0 * (1.0 + perturbation), der.d0, p.W0, der.T0])
        else:
            self.ax = np.zeros(6)
        self.surf, self.cut = initial_surface(self.cutting, p.N2, der.sector, self.phi[n], 0.0,
                                              der.d0)
        self.bnd = np.zeros(_N_BND)
        self.bnd[_B_TAU_M] = ch.stiffness[1] * (self.phi[0] - self.phi[1])
        c = self.coef = np.zeros(_N_COEF)
        c[_K_JTD] = self.top_inertia
        c[_K_TH], c[_K_RATIO], c[_K_ONB] = well.omega_th, well.ratio, float(on_bottom)
        c[_K_TMIN], c[_K_TMAX] = p.tau_min, p.tau_max
        if well.drive is not None:
            dr = well.drive
            c[_K_PI], c[_K_KP], c[_K_KI], c[_K_PERIOD] = 1.0, dr.Kp, dr.Ki, dr.period
            c[_K_SP], c[_K_LAG] = dr.setpoint, dr.lag

    @classmethod
    def step_for(cls, params: Params) -> float:
        """min(dt, 0.9 x the chain's stable step) [s]."""
        chain = well_chain(params.well, params.N1, params.derived.I2)
        return min(params.dt, _STABILITY_MARGIN * chain.stable_step())

    @classmethod
    def grid_points(cls, params: Params) -> int:
        """Return the chain's nodes below the top."""
        return well_chain(params.well, params.N1).n

    @classmethod
    def describe(cls, params: Params) -> str:
        """'elements, N = ... (per section from the top)'."""
        chain = well_chain(params.well, params.N1)
        return f'elements, {chain.n} ({" + ".join(map(str, chain.elements))})'

    @property
    def own_drive(self) -> bool:
        """True with a well's ``drive:`` (its PI runs in the kernel under TOP_INERTIA)."""
        return self.coef[_K_PI] > 0.0

    def advance(self, n_steps: int, dt: float, top_mode: int, command: float, W0: float,
                out: np.ndarray, out_every: int, last: np.ndarray) -> int:
        """`advance_well_chain` over `n_steps` steps of `dt` [s]."""
        ch, p = self.chain, self.params
        return advance_well_chain(self.phi, self.om, ch.mass, ch.stiffness, ch.F_s, self.F_d,
                                  ch.D, self.bnd, self.ax, self.surf, self.cut, self.law,
                                  self.cutting, p.derived.sector, p.M, self.coef, top_mode,
                                  float(command), float(W0), float(dt), int(n_steps),
                                  int(out_every), out, last)

    def set_damping(self, damping: float) -> None:
        """Set the damper's impedance [N m s/rad]."""
        self.coef[_K_DAMP] = damping

    def stuck(self) -> np.ndarray:
        """Mark the nodes side friction holds still now (a limit > 0, omega exactly 0)."""
        return (self.om == 0.0) & (self.chain.F_s > 0.0)
