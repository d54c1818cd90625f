"""The impedance view of a top drive: what a law presents to the string, and what it reflects.

Linearised about a steady state with a fixed set-point, a drive law relates the perturbations of
the torque it delivers into the string and of its speed by dtau = -Z_TD(s) domega_TD: a stiff
speed loop is a large Z_TD (the fixed-speed end of the paper, Theta = Omega0 t, is Z_TD = inf),
a matched damper is Z_TD = Z_p. A torsional wave arriving from the string is reflected with

    r_TD = (Z_TD - Z_p) / (Z_TD + Z_p)     (torque; the speed reflection is -r_TD)

(anchors section 2). A law that reflects |r| ~ 1 at a mode cannot damp that mode. The laws
(`drill_twin.control.laws`) give Z_TD through their ``impedance(s)``.
"""
from __future__ import annotations

import math

import numpy as np

from drill_twin.model.params import check_number

__all__ = ['pipe_impedance', 'two_inertia_first_mode', 'held_top_first_mode',
           'string_first_mode', 'drive_impedance', 'reflection_coefficient']


def pipe_impedance(params) -> float:
    """Torsional impedance of the drill pipe Z_p = J1 sqrt(G rho alpha) [N m s/rad].

    298.57 N m s/rad for the paper's pipe at alpha = 1 (alpha scales the density, so
    Z_alpha = sqrt(alpha) Z).
    """
    return params.derived.J1 * math.sqrt(params.G * params.rho * params.alpha)


def _positive(key: str, value: float) -> float:
    return check_number(key, value, low=0.0, low_open=True)


def two_inertia_first_mode(J_TD: float, k_series: float, I: float) -> float:  # noqa: E741
    """First mode [Hz] of the top drive J_TD on a spring k_series to the bit inertia I.

    f = sqrt(k (1/J_TD + 1/I)) / 2 pi: 0.4575 Hz for J_TD = 2900 kg m^2, k = 896.1 N m/rad,
    I = 112.67 kg m^2 (the drive free to turn, no control). `held_top_first_mode` is the limit
    J_TD -> inf.
    """
    J, k, i = (_positive('J_TD', J_TD), _positive('k_series', k_series), _positive('I', I))
    return math.sqrt(k * (1.0 / J + 1.0 / i)) / (2.0 * math.pi)


def held_top_first_mode(k_series: float, I: float) -> float:  # noqa: E741
    """First mode [Hz] with the top held: sqrt(k / I) / 2 pi (0.4488 Hz for the paper)."""
    return math.sqrt(_positive('k_series', k_series) / _positive('I', I)) / (2.0 * math.pi)


def string_first_mode(params) -> float:
    """First torsional mode [Hz] of the wave-equation string, top held, bit free (M2, I2 = 0).

    The lowest root of tan(w L1 / c) tan(w L2 / c) = J1 / J2 (anchors section 4): 0.4534 Hz for
    the paper at alpha = 1 (c = wave speed at `params.alpha`).
    """
    from scipy.optimize import brentq

    d = params.derived
    c, ratio = d.wave_speed, d.J1 / d.J2

    def g(w: float) -> float:
        return math.tan(w * params.L1 / c) * math.tan(w * params.L2 / c) - ratio

    # below the first pole of either tangent the product rises from 0 to +inf
    w_pole = 0.5 * math.pi * c / max(params.L1, params.L2)
    return brentq(g, 1e-9, w_pole * (1.0 - 1e-12)) / (2.0 * math.pi)


def drive_impedance(law, s, sampled: bool = False):
    """Z_TD(s) [N m s/rad] the linearised `law` presents to the string, at complex `s` [1/s].

    PI-type laws: (J_TD - J_c) s + Kp + Ki / s; Z-Torque its linearisation with its filters
    (`ZTorque.impedance`); impedance matching Z_p / (k HP(s)). `law` is any object with an
    ``impedance(s, sampled)`` method (the laws of `drill_twin.control.laws`); `s` a number or an
    array. ``sampled=True`` gives the law as coded at its period (discrete integrator, filters
    and differences, the zero-order hold as a half-period delay): the continuous form is the
    limit Ts -> 0.
    """
    s = np.asarray(s, dtype=complex) if np.ndim(s) else complex(s)
    return law.impedance(s, sampled)


def reflection_coefficient(law, f, Z_p: float, sampled: bool = False):
    """Complex torque reflection (Z_TD - Z_p) / (Z_TD + Z_p) at frequency `f` [Hz] (abs: |r|)."""
    s = 2j * np.pi * np.asarray(f, dtype=float)
    Z = drive_impedance(law, s, sampled)
    Z_p = _positive('Z_p', Z_p)
    return (Z - Z_p) / (Z + Z_p)
