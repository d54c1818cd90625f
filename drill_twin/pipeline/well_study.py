"""Well B figures and their convergence under grid refinement (docs/well.md).

``python -m drill_twin.pipeline.well_study [CONFIG] [--duration 60] [--grids 1.6e-3,8e-4,4e-4]``
runs the well config (default config/well_b.yaml) at each wave step and prints, per grid: cells,
the bit's first motion (|omega| > 1e-3 rad/s) and first slip (|omega| >= omega_th), the peak
surface torque, the stick-slip period (mean time between the bit's rises through the set-point
speed after t_stats = 30 s, each after a stick), the ranges of bit speed and surface torque
after t_stats, and the analytic int f_s dx and steady dynamic torque at the set-point.
"""
from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from drill_twin.model.params import Params, load_params, parse_overrides
from drill_twin.model.schemes import scheme_class
from drill_twin.model.simulator import Simulator
from drill_twin.model.well import dynamic_torque, static_torque

__all__ = ['well_statistics', 'main']

_RPM = 30.0 / math.pi


def well_statistics(p: Params, duration: float = 60.0, t_stats: float = 30.0,
                    sample_period: float = 1e-3) -> dict[str, float]:
    """Run `p` (a well config) for `duration` [s]; return the statistics of the module docstring.

    Times [s], torques [N m], speeds [rpm]; 'speed_factor' is simulated over wall time.
    """
    sim = Simulator(p)
    sim.run(0.01)                       # compile outside the timing
    sim = Simulator(p)
    t0 = time.perf_counter()
    traj = sim.run(duration, sample_period=sample_period)
    wall = time.perf_counter() - t0
    t, om, ts = traj['t'], traj['omega'], traj['surface_torque']
    th = p.well.omega_th
    moving = np.nonzero(np.abs(om) > 1e-3)[0]
    slip = np.nonzero(np.abs(om) >= th)[0]
    late = t > t_stats
    sp = p.well.drive.setpoint if p.well.drive is not None else p.Omega0
    # slip onsets: rises through the set-point speed with the bit stuck since the last one
    stuck = np.abs(om) < 1e-3
    onsets, last = [], -1
    for i in np.nonzero((om[1:] >= sp) & (om[:-1] < sp) & late[1:])[0]:
        if last < 0 or np.any(stuck[last:i]):
            onsets.append(t[i])
            last = i
    period = float(np.mean(np.diff(onsets))) if len(onsets) > 2 else math.nan
    return {
        'cells': float(scheme_class(p).grid_points(p)), 'dt_ms': sim.max_step * 1e3,
        'first_motion_s': float(t[moving[0]]) if moving.size else math.nan,
        'first_slip_s': float(t[slip[0]]) if slip.size else math.nan,
        'peak_surface_torque': float(np.max(ts)),
        'period_s': period,
        'bit_rpm_min': float(np.min(om[late])) * _RPM,
        'bit_rpm_max': float(np.max(om[late])) * _RPM,
        'surface_min': float(np.min(ts[late])), 'surface_max': float(np.max(ts[late])),
        'static_torque': static_torque(p.well), 'dynamic_torque': dynamic_torque(p.well, sp),
        'speed_factor': duration / wall,
    }


def main(argv: list[str] | None = None) -> int:
    """Print the statistics table for each wave step (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('config', nargs='?',
                    default=str(Path(__file__).resolve().parents[2] / 'config' / 'well_b.yaml'))
    ap.add_argument('--duration', type=float, default=60.0)
    ap.add_argument('--grids', default='1.6e-3,8e-4,4e-4', help='wave_dt values [s]')
    ap.add_argument('--set', action='append', metavar='KEY=VALUE', help='override (repeatable)')
    args = ap.parse_args(argv)
    rows = []
    for dt in (float(x) for x in args.grids.split(',')):
        p = load_params(args.config, {**parse_overrides(args.set), 'wave_dt': dt})
        rows.append(well_statistics(p, args.duration))
    r0 = rows[0]
    print(f"int f_s dx = {r0['static_torque']:.0f} N m; steady dynamic torque at the set-point "
          f"= {r0['dynamic_torque']:.0f} N m")
    print('| cells | dt [ms] | first motion [s] | first slip [s] | peak surface torque [N m] | '
          'period [s] | bit speed after 30 s [rpm] | surface torque after 30 s [N m] | '
          'speed [x real time] |')
    print('|---|---|---|---|---|---|---|---|---|')
    for r in rows:
        print(f"| {r['cells']:.0f} | {r['dt_ms']:.3f} | {r['first_motion_s']:.2f} | "
              f"{r['first_slip_s']:.2f} | {r['peak_surface_torque']:.0f} | {r['period_s']:.3f} | "
              f"{r['bit_rpm_min']:.1f} .. {r['bit_rpm_max']:.1f} | {r['surface_min']:.0f} .. "
              f"{r['surface_max']:.0f} | {r['speed_factor']:.0f} |")
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
