"""Torsional structure of M1 and M2 as one chain of nodes: masses, springs, nominal twist.

Node 0 is the top drive (angle imposed), node n the bit. Element e (1..n) joins nodes e-1 and e with
stiffness k_e [N m/rad]; node i has inertia m_i [kg m^2].

* M1 (eq. 2): one element, the spring C, and the bit inertia I.
* M2 (eqs. 3-4): the wave equation alpha rho J Phi_tt = G J Phi_xx over the pipe (L1) and the BHA
  (L2), N1 linear finite elements with lumped (diagonal) inertia: k_e = G J_e / h_e and each element
  puts alpha rho J_e h_e / 2 on both its nodes; the bit node carries I2 = (1 - alpha) I as well.
  Lumped mass makes the natural frequencies converge at second order in the element length, from
  below (section `modal`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drill_twin.model.params import Params

__all__ = ['Chain', 'build_chain']


@dataclass(frozen=True)
class Chain:
    """A torsional chain: node inertias, element stiffnesses, node depths."""

    mass: np.ndarray       # inertia of nodes 0..n [kg m^2] (mass[0], the top drive, is not used)
    stiffness: np.ndarray  # k of element e, joining nodes e-1 and e (stiffness[0] unused) [N m/rad]
    x: np.ndarray          # depth of nodes 0..n [m] (M1: 0 and L1 + L2)

    @property
    def n(self) -> int:
        """Index of the bit node (= number of elements)."""
        return len(self.mass) - 1

    def nominal_twist(self, torque: float) -> np.ndarray:
        """Node angles relative to the top [rad] (<= 0) while `torque` [N m] passes through."""
        return -np.concatenate(([0.0], np.cumsum(torque / self.stiffness[1:])))

    def stable_step(self) -> float:
        """Largest step of the explicit (symplectic Euler) update that stays stable [s].

        Gershgorin bound on the highest frequency: omega_max^2 <= max_i 2 (k_i + k_i+1) / m_i.
        """
        k = np.append(self.stiffness, 0.0)
        bound = np.max(2.0 * (k[1:-1] + k[2:]) / self.mass[1:])
        return 2.0 / np.sqrt(bound)


def _element_split(p: Params) -> tuple[int, int]:
    """Elements in the pipe and in the BHA: N1 shared in proportion to length, at least one each."""
    n_pipe = int(round(p.N1 * p.L1 / (p.L1 + p.L2)))
    n_pipe = min(max(n_pipe, 1), p.N1 - 1)
    return n_pipe, p.N1 - n_pipe


def build_chain(p: Params) -> Chain:
    """Build the chain of `p.model` (M1 or M2) with the parameters `p`."""
    d = p.derived
    if p.model == 'M1':
        return Chain(mass=np.array([0.0, p.I]), stiffness=np.array([0.0, d.C]),
                     x=np.array([0.0, p.L1 + p.L2]))
    n_pipe, n_bha = _element_split(p)
    h = np.concatenate((np.full(n_pipe, p.L1 / n_pipe), np.full(n_bha, p.L2 / n_bha)))
    J = np.concatenate((np.full(n_pipe, d.J1), np.full(n_bha, d.J2)))
    element_mass = p.alpha * p.rho * J * h
    mass = np.zeros(p.N1 + 1)
    mass[:-1] += element_mass / 2
    mass[1:] += element_mass / 2
    mass[-1] += d.I2
    stiffness = np.concatenate(([0.0], p.G * J / h))
    x = np.concatenate(([0.0], np.cumsum(h)))
    return Chain(mass=mass, stiffness=stiffness, x=x)
