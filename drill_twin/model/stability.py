"""Linear stability of the nominal state: the regenerative (delay) chatter of the axial motion.

With the bit turning at Omega0 and the wearflats saturated (v >> c1), a small axial perturbation u
obeys M u'' = -K (u(t) - u(t - t_n0)), K = eps1 zeta a nb [N/m]: the depth of cut feeds back the bit
position one blade period t_n0 earlier. Its characteristic equation M s^2 + K (1 - exp(-s t_n0)) = 0
has a root with positive real part, so the nominal state is unstable; the torsion, far slower in
M1, hardly changes that root. `measured_growth_rate` reads the rate off a simulated run.
"""
from __future__ import annotations

import math

import numpy as np

from drill_twin.errors import DrillTwinError
from drill_twin.model.params import Params

__all__ = ['axial_chatter_root', 'measured_growth_rate']

_GRID_RE, _GRID_IM = 9, 24     # Newton starts over the region the rightmost root lies in
_NEWTON_ITER, _TOL = 60, 1e-12


def axial_chatter_root(p: Params) -> complex:
    """Return the rightmost root s [1/s] of M s^2 + K (1 - exp(-s t_n0)) = 0 (rate: s.real).

    s = 0 is a root of every case and is left out. A root with Re s >= 0 has |s| <= sqrt(2 K / M)
    (|M s^2| = K |1 - e^(-s t_n0)| <= 2 K), so Newton's method (analytic derivative) started from
    a grid over Re s in [-w0, w0] and Im s in (0, 2 w0 + 4 pi / t_n0], w0 = sqrt(K / M), finds it
    when it exists; otherwise the rightmost (least damped) of the roots found. One start per
    cell, so no root of the region is missed for a lack of a good first guess (a single fsolve
    from one guess failed above Omega0 = 38 rad/s and could return a non-dominant root).
    """
    M, K, tau = p.M, p.eps1 * p.zeta * p.a * p.nb, p.derived.t_n0
    w0 = math.sqrt(K / M)
    re = np.linspace(-w0, w0, _GRID_RE)
    im = np.linspace(0.05 * w0, 2.0 * w0 + 4.0 * math.pi / tau, _GRID_IM)
    s = (re[:, None] + 1j * im[None, :]).ravel()
    with np.errstate(over='ignore', invalid='ignore'):
        for _ in range(_NEWTON_ITER):
            e = np.exp(-s * tau)
            f = M * s * s + K * (1.0 - e)
            df = 2.0 * M * s + K * tau * e
            s = s - f / df
        residual = np.abs(M * s * s + K * (1.0 - np.exp(-s * tau)))
    ok = (np.isfinite(s) & (residual <= _TOL * K * max(1.0, 1.0 / (tau * w0)))
          & (np.abs(s) > 1e-6 * w0) & (s.imag >= 0.0))
    if not ok.any():
        raise DrillTwinError('the axial chatter root did not converge from any start')
    roots = s[ok]
    return complex(roots[np.argmax(roots.real)])


def measured_growth_rate(t: np.ndarray, deviation: np.ndarray, low: float = 1e-7,
                         high: float = 1e-3) -> float:
    """Exponential growth rate [1/s] of |deviation| while its running maximum is in (low, high)."""
    envelope = np.maximum.accumulate(np.abs(deviation))
    sel = (envelope > low) & (envelope < high)
    if sel.sum() < 10:
        return math.nan
    return float(np.polyfit(t[sel], np.log(envelope[sel]), 1)[0])
