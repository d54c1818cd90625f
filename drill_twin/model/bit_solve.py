"""The implicit bit step of both torsion schemes: one solver for the bit's two equations.

Over a step dt [s] the bit's speed omega_b [rad/s] and the axial speed v [m/s] solve

    m (omega_b - omega_star) = -dt T(d, omega_b, v),
    M (v - v_star)          = dt (W0 - W(d, omega_b, v)),

with m [kg m^2] the bit's (effective) inertia, M [kg] the axial mass, W0 [N] the weight on bit,
d [m] the depth of cut and W, T the rock's reactions (`bit_rock.contact`). The characteristics
scheme (`characteristics.advance_waves`) calls it (through `bit_solve_switched`, which switches
the depth of cut off while the bit turns backward) once per bit sub-step with its BDF2 or
backward-Euler omega_star, v_star; the element kernel (`schemes.elements.advance`) once per step
for the bit node's backward Euler step m (omega_b - omega_0) = dt (F_el - T), F_el [N m] the elastic
torque of the element above the bit: the same equation with omega_star = omega_0 + dt F_el / m.

`bit_solve` is Newton in (omega, v) that switches to asinh(omega / c3), asinh(v / c1)
coordinates where the law's regularisations are steep, warm-started from a guess, with a
bracketed safeguarded Newton (`bit_bracketed`) as the guaranteed fall-back; both stop at the
relative tolerance 1e-13 (`_TOL`). The functions are numba-compiled (`_jit.njit`, cached on disk).
"""
from __future__ import annotations

import math

from drill_twin.model._jit import njit
from drill_twin.model.bit_rock import (A, C1, C3, EPS1, GAMMA, L, MU, NB, SIGMA1, SIGMA2,
                                       contact)

__all__ = ['bit_solve', 'bit_bracketed', 'bit_solve_switched']

_TOL = 1e-13           # relative convergence of the bit solve
_V_SCALE = 1e-3        # [m/s] floor of the axial-speed tolerance scale
_OMEGA_SCALE = 1.0     # [rad/s] floor of the bit-speed tolerance scale
_PLAIN = 2             # Newton iterations in (omega, v) before switching to asinh coordinates
_NEWTON_ITER = 12      # then the bracketed path takes over
_MAX_ITER = 200
_OMEGA_STEEP = 1.0     # [rad/s] below: the bit-speed unknown starts in asinh coordinates
_V_STEEP = 1e-3        # [m/s] below: the axial-speed unknown starts in asinh coordinates
_ASINH_MAX = 33.0      # |asinh coordinate| beyond which Newton has diverged
_ASINH_STEP = 3.0      # largest Newton step in asinh coordinates (a factor e^3 in |x|)
_SATURATED = 20.0      # |x| / c beyond which tanh(x / c) is 1 to the last bit


@njit
def _bracketed_newton_step(x, f, df, lo, hi, step_old, step):
    """One safeguarded Newton step on an increasing f(x) bracketed by [lo, hi].

    Shrinks the bracket to the side of x that f's sign rules out, then takes the Newton step
    f / df, or bisects when that step would leave the bracket or is not halving (|2 f| >
    |step_old df|). Returns (x, lo, hi, step_old, step).
    """
    if f < 0.0:
        lo = x
    else:
        hi = x
    if ((x - hi) * df - f) * ((x - lo) * df - f) > 0.0 or abs(2.0 * f) > abs(step_old * df):
        step_old, step = step, 0.5 * (hi - lo)
        x = lo + step
    else:
        step_old, step = step, f / df
        x -= step
    return x, lo, hi, step_old, step


@njit
def _axial(M, v_star, W0, d, omega, dt, law, v):
    """Return v solving M (v - v_star) = dt (W0 - W(d, omega, v)), W increasing with v.

    Safeguarded Newton (Newton inside a shrinking bracket, bisection when it leaves it or
    stalls) from v.
    """
    lo = v_star + dt * (W0 - contact(d, omega, 1.0e3, law)[0]) / M
    hi = v_star + dt * (W0 - contact(d, omega, -1.0e3, law)[0]) / M
    if not lo < hi:
        return lo
    v = min(max(v, lo), hi)
    step_old = step = hi - lo
    for _ in range(_MAX_ITER):
        W, T, W_om, W_v, T_om, T_v = contact(d, omega, v, law)
        f = M * (v - v_star) - dt * (W0 - W)
        if f == 0.0:
            return v
        v, lo, hi, step_old, step = _bracketed_newton_step(v, f, M + dt * W_v, lo, hi,
                                                           step_old, step)
        if abs(step) <= _TOL * max(abs(v), _V_SCALE):
            return v
    return v


@njit
def bit_bracketed(m, omega_star, M, v_star, W0, d, dt, law, om, v):
    """Solve the bit step the guaranteed way (the fall-back of `bit_solve`).

    Safeguarded Newton in omega over the bracket the law's torque bounds give, v(omega) from
    `_axial` (f(omega) increases: the root is unique).
    """
    sigma_max = max(law[SIGMA1], law[SIGMA2])
    T_max = 0.5 * law[A] ** 2 * law[NB] * (law[EPS1] * d + law[MU] * law[GAMMA] * sigma_max
                                           * law[L])
    lo, hi = omega_star - dt * T_max / m, omega_star + dt * T_max / m
    om = min(max(om, lo), hi)
    step_old = step = hi - lo
    for _ in range(_MAX_ITER):
        v = _axial(M, v_star, W0, d, om, dt, law, v)
        W, T, W_om, W_v, T_om, T_v = contact(d, om, v, law)
        f = m * (om - omega_star) + dt * T
        if f == 0.0:
            return om, v, W, T
        df = m + dt * (T_om - T_v * dt * W_om / (M + dt * W_v))
        om, lo, hi, step_old, step = _bracketed_newton_step(om, f, df, lo, hi, step_old, step)
        if abs(step) <= _TOL * max(abs(om), _OMEGA_SCALE):
            break
    v = _axial(M, v_star, W0, d, om, dt, law, v)
    W, T, W_om, W_v, T_om, T_v = contact(d, om, v, law)
    return om, v, W, T


@njit
def _step(x, w, ew, transformed, step, scale, c, stay):
    """One Newton update of an unknown x (w = asinh(x / c) and ew = exp(w) while `transformed`).

    `step` is the Newton step in the current coordinate, `scale` = dx/dw (1 if not transformed).
    A step of more than `_ASINH_STEP` in w overshoots when the root lies where the law is
    saturated (Newton on an exponential from below): then the plain step is taken if it lands
    there (|x| >= `_SATURATED` c, unless `stay`), else the step is capped. Returns (x, w, ew,
    transformed).
    """
    if not transformed:
        return x - step, w, ew, False
    if abs(step) > _ASINH_STEP:
        x_plain = x - step * scale
        if not stay and abs(x_plain) >= _SATURATED * c:
            return x_plain, w, ew, False
        step = math.copysign(_ASINH_STEP, step)
    w -= step
    if not abs(w) < _ASINH_MAX:
        return math.nan, w, ew, True   # diverged: the bracketed path takes over
    ew = math.exp(w)
    return 0.5 * c * (ew - 1.0 / ew), w, ew, True


@njit
def bit_solve(m, omega_star, M, v_star, W0, d, dt, law, om, v):
    """Return (omega_b, v, W, T) at the end of an implicit bit step, from the guess (om, v).

    The equations:

        m (omega_b - omega_star) = -dt T(d, omega_b, v),
        M (v - v_star) = dt (W0 - W(d, omega_b, v)),

    the law from `bit_rock.contact` (the element kernel's bit step with the elastic torque F_el:
    omega_star = omega_0 + dt F_el / m). Newton in (omega, v), after
    `_PLAIN` iterations in (asinh(omega/c3), asinh(v/c1)), coordinates in which the regularised
    law's steps (widths c3, c2, c1) are smooth; if that has not converged within `_NEWTON_ITER`
    iterations, `bit_bracketed`, which always converges. Both stop at the relative tolerance
    `_TOL`.
    """
    c_om, c_v = law[C3], law[C1]
    # Per unknown, Newton in the variable itself where the law is saturated (slip, cutting) and in
    # asinh coordinates where its regularisation is steep (stick, wearflat contact), switching by
    # where the iterate is (`_step`).
    tz, ty = abs(om) < _OMEGA_STEEP, abs(v) < _V_STEEP
    z = math.asinh(om / c_om) if tz else 0.0
    y = math.asinh(v / c_v) if ty else 0.0
    ez = math.exp(z)
    ey = math.exp(y)
    size_old = math.inf
    for it in range(_NEWTON_ITER):
        if it == _PLAIN:   # not converged yet: both in asinh coordinates from here on
            if not tz:
                z = math.asinh(om / c_om)
                ez = math.exp(z)
            if not ty:
                y = math.asinh(v / c_v)
                ey = math.exp(y)
            tz = ty = True
        W, T, W_om, W_v, T_om, T_v = contact(d, om, v, law)
        f1 = m * (om - omega_star) + dt * T
        f2 = M * (v - v_star) - dt * (W0 - W)
        a, b = m + dt * T_om, dt * T_v
        c, e = dt * W_om, M + dt * W_v
        # chain rule: d omega / dz = c3 cosh z, d v / dy = c1 cosh y (cosh, sinh from one exp)
        sz = 0.5 * c_om * (ez + 1.0 / ez) if tz else 1.0
        sy = 0.5 * c_v * (ey + 1.0 / ey) if ty else 1.0
        a, c, b, e = a * sz, c * sz, b * sy, e * sy
        det = a * e - b * c
        om_new, z, ez, tz = _step(om, z, ez, tz, (f1 * e - b * f2) / det, sz, c_om, it >= _PLAIN)
        v_new, y, ey, ty = _step(v, y, ey, ty, (a * f2 - c * f1) / det, sy, c_v, it >= _PLAIN)
        if not (math.isfinite(om_new) and math.isfinite(v_new)):
            break
        size = max(abs(om_new - om) / max(abs(om_new), _OMEGA_SCALE),
                   abs(v_new - v) / max(abs(v_new), _V_SCALE))
        if size <= _TOL:
            return om, v, W, T   # the point evaluated: within the tolerance of the root
        if (size_old <= 1e-3 and size <= 1e-3 * size_old
                and size * size * size <= _TOL * size_old * size_old):
            # converging quadratically close to the root, and the next step (size^2 / size_old^2
            # times this one) would be below the tolerance:
            # the updated point is the root to the tolerance; W, T there to first order in the
            # step (the error, quadratic in it, is below the tolerance too)
            d_om, d_v = om_new - om, v_new - v
            return (om_new, v_new, W + W_om * d_om + W_v * d_v, T + T_om * d_om + T_v * d_v)
        size_old = size
        om, v = om_new, v_new
    if not (math.isfinite(om) and math.isfinite(v)):
        om, v = omega_star, v_star
    return bit_bracketed(m, omega_star, M, v_star, W0, d, dt, law, om, v)


@njit
def bit_solve_switched(m, omega_star, M, v_star, W0, d, dt, law, om, v):
    """`bit_solve` with the depth of cut switched off by the sign of the solved bit speed.

    Returns (omega_b, v, W, T, d_cut), d_cut [m] the depth of cut the step used. `d` [m] is the
    geometric depth of the uncut rock ahead of the blades (`cutting.depth_ahead`). The paper's
    inflow rule (8) makes the depth of cut zero while the bit turns backward (NOTES.md erratum 2),
    so at omega = 0 the law's torque jumps from T(0-) = 0 to T(d, 0+) = a^2 nb eps1 d / 4 (the
    friction term vanishes there; the cutting term is eps1 H(0; c3) = eps1 / 2). The switch is
    taken at the end of the step, where the law is evaluated, not at its start:

    * with the depth d: accepted if omega_b >= 0 (or not finite: the caller stops the run);
    * else with d = 0: accepted if omega_b < 0 (turning backward, no cutting);
    * else neither side has a root: the bit is held at omega_b = 0 exactly (Filippov: the
      string's torque lies inside the jump), T = m omega_star / dt, the torque that keeps it
      still, borne by the cutting face at omega = 0 as the depth d_cut = T / (a^2 nb eps1 / 4)
      in [0, d]; v from the axial equation with that cutting force.

    Switching on the sign at the start of the step (as before) cannot hold the bit there: at
    alpha = 1 the bit speed is algebraic, and the step map alternates between a backward creep
    (cutting on) and a forward jump (cutting off), a period-2 chatter at the grid's Nyquist
    frequency that sends spurious waves up the string.
    """
    om1, v1, W1, T1 = bit_solve(m, omega_star, M, v_star, W0, d, dt, law, om, v)
    if not om1 < 0.0 or d <= 0.0:
        return om1, v1, W1, T1, d
    om2, v2, W2, T2 = bit_solve(m, omega_star, M, v_star, W0, 0.0, dt, law, om, v)
    if not om2 >= 0.0:
        return om2, v2, W2, T2, 0.0
    T_hold = m * omega_star / dt
    per_d = 0.25 * law[A] * law[A] * law[NB] * law[EPS1]   # T(d, 0+) / d [N m / m]
    d_cut = min(max(T_hold / per_d, 0.0), d)
    v0 = _axial(M, v_star, W0, d_cut, 0.0, dt, law, v)
    W, T, W_om, W_v, T_om, T_v = contact(d_cut, 0.0, v0, law)
    return 0.0, v0, W, T, d_cut
