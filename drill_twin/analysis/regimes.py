"""The regimes of the bit, defined once for the whole twin: stick, backward rotation, bit bounce.

Defined from data alone (bit speed, weight on bit and the weight-on-bit set-point in force, all
outputs of the simulator), so batch runs, live metrics, bags and reports flag the same samples.
"""
from __future__ import annotations

import numpy as np

__all__ = ['regime_flags']


def regime_flags(omega, W, W0, *, omega_stick: float, bounce_W: float):
    """Flag the regimes of the bit, for scalars or arrays.

    Parameters
    ----------
    omega : float or array
        Bit speed [rad/s].
    W : float or array
        Weight on bit, the rock's reaction [N].
    W0 : float or array
        Weight-on-bit set-point in force (the ``W0`` output) [N].
    omega_stick : float
        Stuck while |omega| <= omega_stick; backward while omega < -omega_stick [rad/s].
    bounce_W : float
        Off bottom (bit bounce) while W < bounce_W * W0 [-].

    Returns
    -------
    (stick, backward, bounce) : bool arrays (or numpy bools for scalars)
    """
    omega, W, W0 = np.asarray(omega), np.asarray(W), np.asarray(W0)
    return np.abs(omega) <= omega_stick, omega < -omega_stick, W < bounce_W * W0
