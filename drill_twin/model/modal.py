"""Linearised natural frequencies of the torsional structure: top drive held, bit free (T = 0).

The frequencies are those of the same chain the simulator steps (`torsion.build_chain`), so they
converge to the continuous ones of M2 as N1 grows (second order, from below, with lumped inertia).
For the continuous M2 at alpha = 1 they solve tan(w L1 / c) tan(w L2 / c) = J1 / J2
(`continuous_frequencies`), independent of the polar-moment convention.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg import eigh_tridiagonal
from scipy.optimize import brentq

from drill_twin.errors import ConfigError
from drill_twin.model.params import Params
from drill_twin.model.torsion import build_chain

__all__ = ['natural_frequencies', 'continuous_frequencies']


def natural_frequencies(p: Params, count: int | None = None) -> np.ndarray:
    """Natural frequencies [Hz] of the discretised chain of `p.model`, lowest first.

    Solves K q = w^2 M q for nodes 1..n (node 0 held) with M the diagonal node inertias, in the
    symmetric form M^-1/2 K M^-1/2 (tridiagonal).
    """
    if count is not None and count < 1:
        raise ConfigError('count', count, 'an integer >= 1')
    chain = build_chain(p)
    k = np.append(chain.stiffness[1:], 0.0)   # k[e-1] joins nodes e-1 and e; past the bit: nothing
    m = chain.mass[1:]
    diag = (k[:-1] + k[1:]) / m
    off = -k[1:-1] / np.sqrt(m[:-1] * m[1:])
    w2 = eigh_tridiagonal(diag, off, eigvals_only=True)
    f = np.sqrt(np.clip(w2, 0.0, None)) / (2 * math.pi)
    return f if count is None else f[:count]


def continuous_frequencies(p: Params, count: int = 6) -> np.ndarray:
    """Natural frequencies [Hz] of the continuous M2 shaft with I2 = 0 (any alpha, bit free).

    Roots of cos(a1) cos(a2) (tan(a1) tan(a2) - J1/J2) = 0 with a_j = w L_j / c and
    c = sqrt(G / (alpha rho)), written without tangents so that the function is continuous.
    """
    d = p.derived
    c = d.wave_speed
    ratio = d.J1 / d.J2

    def g(w: float) -> float:
        a1, a2 = w * p.L1 / c, w * p.L2 / c
        return math.sin(a1) * math.sin(a2) - ratio * math.cos(a1) * math.cos(a2)

    roots = []
    step = 0.01 * c / (p.L1 + p.L2)   # far below the root spacing ~ pi c / (L1 + L2)
    w = step
    while len(roots) < count:
        if g(w) * g(w + step) < 0:
            roots.append(brentq(g, w, w + step, xtol=1e-14, rtol=1e-15))
        w += step
    return np.array(roots) / (2 * math.pi)
