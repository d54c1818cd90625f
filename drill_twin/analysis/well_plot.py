"""The real-well figure: surface torque and bit speed in rpm against time (Aarsnes & Shor style)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ['plot_well']

_RPM = 30.0 / math.pi   # [rpm per rad/s]


def plot_well(t: np.ndarray, surface_torque: np.ndarray, omega_bit: np.ndarray,
              omega_top: np.ndarray, path: str | Path, title: str) -> Path:
    """Draw surface torque [kN m] and bit and top-drive speeds [rpm] against time [s] to `path`.

    `t` [s], `surface_torque` [N m], `omega_bit` and `omega_top` [rad/s] of equal length.
    """
    fig = Figure(figsize=(8.0, 5.5), dpi=120)
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ax1.plot(t, surface_torque / 1e3, linewidth=0.8, color='tab:red')
    ax1.set(ylabel='surface torque [kN m]')
    ax1.set_title(title, fontsize=9)
    ax2.plot(t, omega_bit * _RPM, linewidth=0.8, label='bit')
    ax2.plot(t, omega_top * _RPM, linewidth=0.8, label='top drive', color='tab:gray')
    ax2.set(xlabel='t [s]', ylabel='speed [rpm]')
    ax2.legend(loc='upper left')
    for ax in (ax1, ax2):
        ax.grid(True, linewidth=0.3)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    return path
