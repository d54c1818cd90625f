"""Linearised natural frequencies of the torsional structure: top drive held, bit free (T = 0).

For M1 and M2 with `torsion_scheme: elements` the frequencies are those of the same chain the
simulator steps (`torsion.build_chain`), so they converge to the continuous ones of M2 as N1 grows
(second order, from below, with lumped inertia). M2 with `torsion_scheme: characteristics` steps
the continuous wave equation exactly (test_characteristics: its free vibration rings at these
roots), so its natural frequencies are the continuous ones with the bit inertia I2 = (1 - alpha) I:
`continuous_frequencies(p, count, I2=p.derived.I2)`. For the continuous M2 at alpha = 1 (I2 = 0)
they solve tan(w L1 / c) tan(w L2 / c) = J1 / J2, independent of the polar-moment convention.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg import eigh_tridiagonal
from scipy.optimize import brentq

from drill_twin.errors import ConfigError
from drill_twin.model.params import Params
from drill_twin.model.schemes import scheme_class
from drill_twin.model.torsion import build_chain

__all__ = ['natural_frequencies', 'continuous_frequencies']


def natural_frequencies(p: Params, count: int | None = None) -> np.ndarray:
    """Natural frequencies [Hz] of the torsion the simulator steps for `p`, lowest first.

    The element chain (M1, M2 elements): solves K q = w^2 M q for nodes 1..n (node 0 held) with M
    the diagonal node inertias, in the symmetric form M^-1/2 K M^-1/2 (tridiagonal); `count` None
    gives all n. M2 by characteristics: the continuous string's, with the bit inertia I2
    (`continuous_frequencies`), as many as the wave grid carries (one per cell: those below its
    Nyquist frequency 1 / (2 dt); 384 at the default grid); `count` None gives all of them.
    """
    if count is not None and count < 1:
        raise ConfigError('count', count, 'an integer >= 1')
    scheme = scheme_class(p)
    if scheme.modes == 'continuous':
        cells = scheme.grid_points(p)
        return continuous_frequencies(p, cells if count is None else min(count, cells),
                                      I2=p.derived.I2)
    chain = build_chain(p)
    k = np.append(chain.stiffness[1:], 0.0)   # k[e-1] joins nodes e-1 and e; past the bit: nothing
    m = chain.mass[1:]
    diag = (k[:-1] + k[1:]) / m
    off = -k[1:-1] / np.sqrt(m[:-1] * m[1:])
    w2 = eigh_tridiagonal(diag, off, eigvals_only=True)
    f = np.sqrt(np.clip(w2, 0.0, None)) / (2 * math.pi)
    return f if count is None else f[:count]


def continuous_frequencies(p: Params, count: int = 6, I2: float = 0.0) -> np.ndarray:
    """Natural frequencies [Hz] of the continuous M2 shaft, top held, bit free (any alpha).

    With a bit inertia I2 [kg m^2] (default 0; the model's is p.derived.I2 = (1 - alpha) I) the
    bit end condition G J2 Phi_x = I2 w^2 Phi gives, with a_j = w L_j / c, c = sqrt(G / (alpha
    rho)), r = J1 / J2 and Z2 = J2 sqrt(G alpha rho),

        Z2 (r cos a1 cos a2 - sin a1 sin a2) = I2 w (sin a1 cos a2 + r cos a1 sin a2),

    at I2 = 0 cos(a1) cos(a2) (tan(a1) tan(a2) - J1/J2) = 0, written without tangents so that the
    function is continuous.
    """
    if not (math.isfinite(I2) and I2 >= 0.0):
        raise ConfigError('I2', I2, 'a bit inertia >= 0 kg m^2')
    d = p.derived
    c = d.wave_speed
    ratio = d.J1 / d.J2
    z2 = d.J2 * math.sqrt(p.G * p.alpha * p.rho)

    def g(w: float) -> float:
        a1, a2 = w * p.L1 / c, w * p.L2 / c
        s1, c1, s2, c2 = math.sin(a1), math.cos(a1), math.sin(a2), math.cos(a2)
        return s1 * s2 - ratio * c1 * c2 + I2 * w / z2 * (s1 * c2 + ratio * c1 * s2)

    roots = []
    step = 0.01 * c / (p.L1 + p.L2)   # far below the root spacing ~ pi c / (L1 + L2)
    w = step
    while len(roots) < count:
        if g(w) * g(w + step) < 0:
            roots.append(brentq(g, w, w + step, xtol=1e-14, rtol=1e-15))
        w += step
    return np.array(roots) / (2 * math.pi)
