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
from scipy.optimize import fsolve

from drill_twin.errors import DrillTwinError
from drill_twin.model.params import Params

__all__ = ['axial_chatter_root', 'measured_growth_rate']


def axial_chatter_root(p: Params) -> complex:
    """Return the unstable root s [1/s] of M s^2 + K (1 - exp(-s t_n0)) = 0 (rate: s.real)."""
    K = p.eps1 * p.zeta * p.a * p.nb
    tau = p.derived.t_n0

    def residual(x):
        s = complex(x[0], x[1])
        r = p.M * s * s + K * (1.0 - np.exp(-s * tau))
        return [r.real, r.imag]

    x, _, ok, msg = fsolve(residual, [1.0, math.sqrt(K / p.M)], full_output=True, xtol=1e-12)
    if ok != 1:
        raise DrillTwinError(f'the axial chatter root did not converge: {msg}')
    return complex(x[0], x[1])


def measured_growth_rate(t: np.ndarray, deviation: np.ndarray, low: float = 1e-7,
                         high: float = 1e-3) -> float:
    """Exponential growth rate [1/s] of |deviation| while its running maximum is in (low, high)."""
    envelope = np.maximum.accumulate(np.abs(deviation))
    sel = (envelope > low) & (envelope < high)
    if sel.sum() < 10:
        return math.nan
    return float(np.polyfit(t[sel], np.log(envelope[sel]), 1)[0])
