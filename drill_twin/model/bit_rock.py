"""The bit-rock interaction law: weight W and torque T on the bit from d, omega and v.

Equations (5)-(6) of the paper with the regularised functions of NOTES.md section 7, where
H(x; c) = (1 + tanh(x / c)) / 2:

    eps(omega)      = eps1 H(omega; c3)                       cutting only turning forward
    sigma*(omega)   = sigma2 + (sigma1 - sigma2) H(omega; c2)  contact strength forward / backward
    sigma(omega, v) = sigma*(omega) H(v; c1)                   the wearflat bears only while v > 0
    W = eps zeta a d nb + sigma a l nb
    T = (a / (2 zeta)) W_c + (a mu gamma / 2) W_f tanh(omega / c2)

This module is the one place the law lives. `contact` is compiled with numba (the stepping kernel
calls it) and also works from plain Python; to try another law, replace `contact` (same signature,
same law-parameter vector from `law_vector`).
"""
from __future__ import annotations

import math

import numpy as np

from drill_twin.model._jit import njit
from drill_twin.model.params import Params

__all__ = ['law_vector', 'contact', 'forces']

# Indices into the law-parameter vector (kept positional for the compiled kernel).
EPS1, SIGMA1, SIGMA2, ZETA, MU, GAMMA, A, L, NB, C1, C2, C3 = range(12)


def law_vector(p: Params) -> np.ndarray:
    """Pack the law's parameters into the float64 vector `contact` reads."""
    return np.array([p.eps1, p.sigma1, p.sigma2, p.zeta, p.mu, p.gamma, p.a, p.l, float(p.nb),
                     p.c1, p.c2, p.c3], dtype=np.float64)


@njit
def contact(d, omega, v, law):
    """Weight and torque on bit and their partial derivatives.

    Parameters
    ----------
    d : float
        Depth of cut per blade [m], >= 0.
    omega : float
        Bit angular speed [rad/s].
    v : float
        Bit axial speed, positive into the rock [m/s].
    law : ndarray
        From `law_vector`.

    Returns
    -------
    W, T, W_omega, W_v, T_omega, T_v : float
        W [N] and T [N m], both reactions of the rock opposing the motion, and their derivatives
        with respect to omega [per rad/s] and v [per m/s] (for the implicit bit solve).
    """
    a, nb, zeta = law[A], law[NB], law[ZETA]
    t3 = math.tanh(omega / law[C3])
    t2 = math.tanh(omega / law[C2])
    tv = math.tanh(v / law[C1])
    h3, h3p = 0.5 * (1.0 + t3), 0.5 * (1.0 - t3 * t3) / law[C3]
    h2, h2p = 0.5 * (1.0 + t2), 0.5 * (1.0 - t2 * t2) / law[C2]
    hv, hvp = 0.5 * (1.0 + tv), 0.5 * (1.0 - tv * tv) / law[C1]
    s_star = law[SIGMA2] + (law[SIGMA1] - law[SIGMA2]) * h2
    s_star_p = (law[SIGMA1] - law[SIGMA2]) * h2p
    cut = zeta * a * d * nb * law[EPS1]
    Wc, Wc_om = cut * h3, cut * h3p
    flat = a * law[L] * nb
    Wf, Wf_om, Wf_v = flat * s_star * hv, flat * s_star_p * hv, flat * s_star * hvp
    kc = 0.5 * a / zeta
    kf = 0.5 * a * law[MU] * law[GAMMA]
    W = Wc + Wf
    T = kc * Wc + kf * Wf * t2
    T_om = kc * Wc_om + kf * (Wf_om * t2 + Wf * (1.0 - t2 * t2) / law[C2])
    return W, T, Wc_om + Wf_om, Wf_v, T_om, kf * Wf_v * t2


def forces(d, omega, v, p: Params):
    """W [N] and T [N m] for arrays (or scalars) of d [m], omega [rad/s], v [m/s]."""
    law = law_vector(p)
    d, omega, v = np.broadcast_arrays(*(np.asarray(x, dtype=np.float64) for x in (d, omega, v)))
    triples = zip(d.ravel(), omega.ravel(), v.ravel())
    out = np.array([contact(di, wi, vi, law)[:2] for di, wi, vi in triples])
    return out[:, 0].reshape(d.shape), out[:, 1].reshape(d.shape)
