"""The two estimates a driller has today, for comparison with the virtual sensor.

* `surface_speed`: the bit turns as the top drive does (omega_b = theta_dot).
* `TwoInertiaObserver`: a steady-state Kalman filter on the lumped model of the string's first
  mode, the top drive's speed as input and the torque sub as measurement:

      delta' = omega_TD - omega_b,   I omega_b' = k delta - T_b,   T_b' = noise,   y = k delta,

  k the series stiffness of pipe and BHA (`Derived.k_series`), I the string's lumped inertia (the
  paper's I: alpha rho (J1 L1 / 3 + J2 L2) + I2 at alpha = 1, and about I at any alpha), the
  torque on bit a random walk of intensity `torque_rate` [N m / sqrt(s)]. Discretised exactly
  (zero-order hold of omega_TD) at the stream's step.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import expm, solve_discrete_are

from drill_twin.model.params import Params

__all__ = ['surface_speed', 'TwoInertiaObserver', 'TORQUE_RATE']

#: the torque on bit's random-walk intensity, in T0 per sqrt(s): the best of 0.03 .. 3 on the
#: first-mode case (M2 alpha = 0.05, no noise: 11.7 % RMS at 0.03, 44 % at 1, 89 % at 3)
TORQUE_RATE = 0.03


def surface_speed(theta_dot: np.ndarray) -> np.ndarray:
    """Return the bit speed [rad/s] as 'bit speed = surface speed' has it."""
    return np.asarray(theta_dot, dtype=np.float64).copy()


class TwoInertiaObserver:
    """Lumped two-inertia observer (module docstring); `run` gives (omega_b, T_b) per sample."""

    def __init__(self, p: Params, dt: float, torque_noise: float,
                 torque_rate: float | None = None, speed_rate: float = 1.0) -> None:
        d = p.derived
        self.k, self.I = d.k_series, p.I  # noqa: E741 (the paper's symbol)
        q_T = TORQUE_RATE * d.T0 if torque_rate is None else torque_rate
        A = np.array([[0.0, -1.0, 0.0], [self.k / self.I, 0.0, -1.0 / self.I],
                      [0.0, 0.0, 0.0]])
        B = np.array([[1.0], [0.0], [0.0]])
        M = np.zeros((4, 4))
        M[:3, :3], M[:3, 3:] = A * dt, B * dt
        E = expm(M)
        self.Ad, self.Bd = E[:3, :3], E[:3, 3]
        self.C = np.array([[self.k, 0.0, 0.0]])
        Q = np.diag([1e-12, (speed_rate ** 2) * dt, (q_T ** 2) * dt])
        R = np.array([[max(torque_noise, 1e-3 * d.T0) ** 2]])
        P = solve_discrete_are(self.Ad.T, self.C.T, Q, R)
        S = self.C @ P @ self.C.T + R
        self.L = (P @ self.C.T / S).ravel()
        self.x0 = np.array([d.T0 / self.k, p.Omega0, d.T0])

    def run(self, theta_dot: np.ndarray, surface_torque: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:
        """(omega_b [rad/s], T_b [N m]) per sample of the speed [rad/s] and tau_s [N m]."""
        w = np.asarray(theta_dot, dtype=np.float64)
        y = np.asarray(surface_torque, dtype=np.float64)
        x = self.x0.copy()
        om, T = np.empty(w.size), np.empty(w.size)
        Ad, Bd, L, k = self.Ad, self.Bd, self.L, self.k
        for i in range(w.size):
            x = Ad @ x + Bd * w[i - 1 if i else 0]
            x = x + L * (y[i] - k * x[0])
            om[i], T[i] = x[1], x[2]
        return om, T
