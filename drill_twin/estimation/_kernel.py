"""Compiled loops of the estimator: the bit boundary stepped on the incoming wave, and prediction.

The bit is stepped exactly as the twin's characteristics scheme steps it
(`drill_twin.model.schemes.characteristics.advance_waves` with one bit sub-step): BDF2 after the
first step, the depth of cut from the angle and position extrapolated to the end of the step, one
implicit solve of the bit's two equations (`model.bit_solve.bit_solve_switched`), the rock surface
swept (`model.cutting`). The law, the solver and the cutting are the model's own; only the sub-
step's bookkeeping is repeated here (the model exposes it inside `advance_waves` only).

Bit state vector ``s`` (float64): the indices below. Times are grid steps of h [s].
"""
from __future__ import annotations

import math

import numpy as np

from drill_twin.model._jit import njit
from drill_twin.model.bit_solve import bit_solve_switched
from drill_twin.model.cutting import CHARACTERISTIC, advance_surface, depth_ahead

__all__ = ['S_OM', 'S_V', 'S_U', 'S_PHI', 'S_D', 'S_W', 'S_T', 'S_HIST', 'N_STATE',
           'bit_step', 'shadow_run', 'predict']

(S_OM, S_V, S_U, S_PHI, S_D, S_W, S_T, S_HIST, S_OMP, S_PHIP, S_VP, S_UP) = range(12)
N_STATE = 12


@njit
def bit_step(s, surf, cut, law, scheme, sector, M, h, Zc, I2, W0, down_b, prescribed, om_pre):
    """Advance the bit state `s` one step h [s] on the incoming invariant `down_b` [rad/s].

    With `prescribed` the bit speed is held at `om_pre` [rad/s] (the axial state and the rock
    follow it): the bit's inertia is made huge. Returns False if the state stopped being finite.
    """
    om_b, v, U, phi = s[S_OM], s[S_V], s[S_U], s[S_PHI]
    if s[S_HIST] > 0.0:
        k = 2.0 * h / 3.0
        v_star = (4.0 * v - s[S_VP]) / 3.0
        U_bar, phi_bar = (4.0 * U - s[S_UP]) / 3.0, (4.0 * phi - s[S_PHIP]) / 3.0
        om_bar = (4.0 * om_b - s[S_OMP]) / 3.0
        if scheme == CHARACTERISTIC:
            d = depth_ahead(scheme, surf, cut, sector, 2.0 * phi - s[S_PHIP], 2.0 * U - s[S_UP])
        else:
            d = depth_ahead(scheme, surf, cut, sector, phi, U)
    else:
        k = h
        v_star, U_bar, phi_bar, om_bar = v, U, phi, om_b
        d = depth_ahead(scheme, surf, cut, sector, phi, U)
    if prescribed:
        m_eff, om_star = 1.0e12, om_pre
    elif I2 > 0.0:
        m_eff = I2 + k * Zc
        om_star = (I2 * om_bar + k * Zc * down_b) / m_eff
    else:
        m_eff, om_star = k * Zc, down_b
    om_new, v_new, W, T, d = bit_solve_switched(m_eff, om_star, M, v_star, W0, d, k, law, om_b,
                                                v)
    phi_new = phi_bar + k * om_new
    U_new = U_bar + k * v_new
    if not (math.isfinite(om_new) and math.isfinite(v_new) and math.isfinite(U_new)
            and math.isfinite(T) and abs(phi_new - phi) < sector):
        return False
    advance_surface(scheme, surf, cut, sector, phi, phi_new, U, U_new)
    s[S_OMP], s[S_PHIP], s[S_VP], s[S_UP] = om_b, phi, v, U
    s[S_OM], s[S_V], s[S_U], s[S_PHI] = om_new, v_new, U_new, phi_new
    s[S_D], s[S_W], s[S_T] = d, W, T
    s[S_HIST] = 1.0
    return True


@njit
def shadow_run(s, surf, cut, law, scheme, sector, M, h, Zc, I2, W0, down, om_hind, gain,
               out_om, out_T):
    """Step the bit over the incoming invariants `down` (one per step), in place.

    `gain` in [0, 1] blends the model's own bit speed with the hindcast one `om_hind` after each
    step (0: the free model on the measured wave; 1: the speed prescribed). The bit speed and
    torque after each step go to `out_om`, `out_T`. Returns the steps done (fewer if it failed).
    """
    for i in range(down.shape[0]):
        if not bit_step(s, surf, cut, law, scheme, sector, M, h, Zc, I2, W0, down[i],
                        gain >= 1.0, om_hind[i]):
            return i
        if 0.0 < gain < 1.0 and math.isfinite(om_hind[i]):
            s[S_OM] += gain * (om_hind[i] - s[S_OM])
        out_om[i], out_T[i] = s[S_OM], s[S_T]
    return down.shape[0]


@njit
def predict(s, surf, cut, law, scheme, sector, M, h, Zc, Zp, I2, W0, down_known, down_pipe,
            n2, n_steps, out_om, out_T, work):
    """Predict the bit `n_steps` steps ahead of the state `s` (changed in place: pass a copy).

    `down_known[i]` is the down-going BHA invariant arriving at the bit at step i + 1, known from
    the surface for i < len(down_known) (2 n2 steps: the BHA's round trip); beyond, the joint
    forms it from the down-going pipe wave `down_pipe[j]` (arriving at the joint at step j + 1 -
    n2 ... see `Estimator`) and the bit's own up-going wave n2 steps earlier, reflected:
    down = (2 Zp down_pipe + (Zc - Zp) up_bit) / (Zp + Zc). `work` holds the bit's emitted
    up-going waves (length >= n_steps). Returns the steps done.
    """
    nk = down_known.shape[0]
    for i in range(n_steps):
        if i < nk:
            down = down_known[i]
        else:
            down = (2.0 * Zp * down_pipe[i - nk] + (Zc - Zp) * work[i - 2 * n2]) / (Zp + Zc)
        if not bit_step(s, surf, cut, law, scheme, sector, M, h, Zc, I2, W0, down, False, 0.0):
            return i
        work[i] = 2.0 * s[S_OM] - down
        out_om[i], out_T[i] = s[S_OM], s[S_T]
    return n_steps


def new_state(omega: float, v: float, U: float, phi: float, d: float, W: float, T: float
              ) -> np.ndarray:
    """Return a bit state vector without history (the first step is backward Euler)."""
    s = np.zeros(N_STATE)
    s[S_OM], s[S_V], s[S_U], s[S_PHI], s[S_D], s[S_W], s[S_T] = omega, v, U, phi, d, W, T
    return s


@njit
def run_segment(m_all, q_all, first, down_bit, om_bit, down_joint, down_top, n1, n2, h, Zc,
                Zp, I2, nudge, sig, smooth, S, SURF, CUT, LAW, W0, M, scheme, sector, horizon,
                every, now_om, now_T, at, alive, resid, k0):
    """Run the shadow bits and their predictions over every sample of a stretch, every member.

    Sample k: the hindcast reaches bit step m_all[k]; the nowcast is at the fractional step
    q_all[k]. Member j's state is S[j], SURF[j], CUT[j] (its law LAW[j], weight W0[j]).
    down_bit / om_bit are the hindcast's incoming invariant and bit speed from step `first`,
    down_joint the BHA's down-going invariant at the joint from step n1, down_top the surface's
    down-going invariant from step 0. Members j >= 1 predict every `every`-th sample only.
    The shadow's speed is nudged towards the hindcast by up to `nudge` of the residual per step,
    where the residual smoothed over `smooth` steps exceeds the hindcast's std `sig` [rad/s].
    Writes now_om[k, j], now_T[k, j] (NaN if none). The shadows' progress is the caller's, kept
    between calls: at[j] the bit step member j stands at (first - 1 at the start), alive[j],
    resid[j] the smoothed residual; k0 the index of sample 0 in the stretch (for `every`).
    """
    n_mem = S.shape[0]
    s = np.empty(S.shape[1])
    surf = np.empty(SURF.shape[1])
    cut = np.empty(CUT.shape[1])
    pred_om, pred_T, work = np.empty(horizon), np.empty(horizon), np.empty(horizon)
    for k in range(m_all.shape[0]):
        m = m_all[k]
        if m < first + 2:
            for j in range(n_mem):
                now_om[k, j] = np.nan
                now_T[k, j] = np.nan
            continue
        q = q_all[k]
        steps = min(int(math.ceil(q - 1e-9)) - m, horizon)
        frac = q - (m + steps - 1)
        w = min(max(frac, 0.0), 1.0)
        for j in range(n_mem):
            now_om[k, j] = np.nan
            now_T[k, j] = np.nan
            if not alive[j]:
                continue
            Sj, SURFj, CUTj = S[j], SURF[j], CUT[j]
            while at[j] < m:
                i = at[j] + 1 - first
                if not bit_step(Sj, SURFj, CUTj, LAW[j], scheme, sector, M, h, Zc, I2, W0[j],
                                down_bit[i], False, 0.0):
                    alive[j] = False
                    break
                # the residual to the hindcast, smoothed over `smooth` steps; nudged only where
                # it stands out of the hindcast's noise (sig), at most by `nudge` per step
                r = om_bit[i] - Sj[S_OM]
                resid[j] += (r - resid[j]) / smooth
                if nudge > 0.0:
                    g = min(max(abs(resid[j]) / sig - 1.0, 0.0), 1.0) if sig > 0.0 else 1.0
                    Sj[S_OM] += nudge * g * r
                at[j] += 1
            if not alive[j] or steps < 1 or (j > 0 and (k0 + k) % every):
                continue
            s[:] = Sj
            surf[:] = SURFj
            cut[:] = CUTj
            ok = True
            for i in range(steps):
                if i < 2 * n2:
                    down = down_joint[m + 1 + i - n2 - n1]
                else:
                    down = (2.0 * Zp * down_top[m + 1 + i - n2 - n1]
                            + (Zc - Zp) * work[i - 2 * n2]) / (Zp + Zc)
                if not bit_step(s, surf, cut, LAW[j], scheme, sector, M, h, Zc, I2, W0[j],
                                down, False, 0.0):
                    ok = False
                    break
                work[i] = 2.0 * s[S_OM] - down
                pred_om[i], pred_T[i] = s[S_OM], s[S_T]
            if not ok:
                continue
            if steps >= 2:
                now_om[k, j] = pred_om[steps - 2] + w * (pred_om[steps - 1] - pred_om[steps - 2])
                now_T[k, j] = pred_T[steps - 2] + w * (pred_T[steps - 1] - pred_T[steps - 2])
            else:
                now_om[k, j], now_T[k, j] = pred_om[0], pred_T[0]
