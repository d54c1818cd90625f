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
import copy
import dataclasses
import math
import time
from pathlib import Path

import numpy as np

from drill_twin.model.params import Params, load_params, parse_overrides
from drill_twin.model.schemes import scheme_class
from drill_twin.model.simulator import Simulator
from drill_twin.model.well import dynamic_torque, parse_well, static_torque

__all__ = ['well_statistics', 'trace_statistics', 'peer_statistics', 'VARIANTS', 'main']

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
    sp = p.well.drive.setpoint if p.well.drive is not None else p.Omega0
    stats = trace_statistics(traj['t'], traj['omega'], traj['surface_torque'],
                             p.well.omega_th, sp, t_stats)
    return {'cells': float(scheme_class(p).grid_points(p)), 'dt_ms': sim.max_step * 1e3, **stats,
            'static_torque': static_torque(p.well), 'dynamic_torque': dynamic_torque(p.well, sp),
            'speed_factor': duration / wall}


def trace_statistics(t: np.ndarray, omega: np.ndarray, surface_torque: np.ndarray,
                     omega_th: float, setpoint: float, t_stats: float = 30.0) -> dict[str, float]:
    """Return the start-up statistics of a bit-speed [rad/s], surface-torque [N m] trace on t [s].

    First motion (|omega| > 1e-3 rad/s) and first slip (|omega| >= omega_th) [s], the peak surface
    torque [N m], the period [s] (mean time between the bit's rises through `setpoint` after
    `t_stats`, each after a stick) and the ranges after `t_stats` (speed in rpm, torque in N m).
    Any solver's trace fits (the peer code's CSV: ``--peer``).
    """
    t, om, ts = (np.asarray(a, dtype=float) for a in (t, omega, surface_torque))
    moving = np.nonzero(np.abs(om) > 1e-3)[0]
    slip = np.nonzero(np.abs(om) >= omega_th)[0]
    late = t > t_stats
    # slip onsets: rises through the set-point speed with the bit stuck since the last one (or
    # since the start), counted from the start so that a rise late in a slip is not an onset
    stuck = np.abs(om) < 1e-3
    onsets, last = [], 0
    for i in np.nonzero((om[1:] >= setpoint) & (om[:-1] < setpoint))[0]:
        if np.any(stuck[last:i + 1]):
            if t[i] > t_stats:
                onsets.append(t[i])
            last = i
    period = float(np.mean(np.diff(onsets))) if len(onsets) > 1 else math.nan
    return {
        'first_motion_s': float(t[moving[0]]) if moving.size else math.nan,
        'first_slip_s': float(t[slip[0]]) if slip.size else math.nan,
        'peak_surface_torque': float(np.max(ts)),
        'period_s': period,
        'bit_rpm_min': float(np.min(om[late])) * _RPM,
        'bit_rpm_max': float(np.max(om[late])) * _RPM,
        'surface_min': float(np.min(ts[late])), 'surface_max': float(np.max(ts[late])),
    }


def _bha(raw: dict, **changes: float) -> dict:
    """Return a copy of a raw `well:` mapping with its bottom section (the BHA) changed."""
    out = copy.deepcopy(dict(raw))
    out['sections'][0].update(changes)
    return out


def _their_bha_J(raw: dict) -> dict:
    return _bha(raw, J=raw['sections'][0]['J'] * math.pi)


def _their_collar(raw: dict) -> dict:
    # the pipe's wave speed in the collars: rho_c G_p / G_c, area scaled to keep the weight
    bha, pipe = raw['sections'][0], raw['sections'][-1]
    rho = bha['rho'] * bha['G'] / pipe['G']
    return _bha(raw, rho=rho, area=bha['area'] * bha['rho'] / rho)


#: the peer code's four differences (docs/well.md), as changes of Well B's raw `well:` mapping
VARIANTS = {
    'physical': lambda raw: dict(raw),
    'BHA J x pi (their averaged polar moment)': _their_bha_J,
    "their collar (the pipe's wave speed, their joint ratio)": _their_collar,
    "both (their code's string)": lambda raw: _their_collar(_their_bha_J(raw)),
    'c_v = 0 (no damping)': lambda raw: {**raw, 'c_v': 0.0},
    'c_v x 2': lambda raw: {**raw, 'c_v': 2.0 * raw['c_v']},
}


def peer_statistics(csv: str | Path, omega_th: float, setpoint: float,
                    t_stats: float = 30.0) -> dict[str, float]:
    """Return the statistics of a peer's trace (`trace_statistics`).

    A CSV with columns t [s], omega [rad/s] (the bit) and surface_torque [N m] (the string at
    the top; scripts/peer/run_wellb.m writes one).
    """
    with open(csv) as f:
        names = [c.split('[')[0].strip() for c in f.readline().split(',')]
    data = np.loadtxt(csv, delimiter=',', skiprows=1)
    col = {n: data[:, k] for k, n in enumerate(names)}
    return trace_statistics(col['t'], col['omega'], col['surface_torque'], omega_th, setpoint,
                            t_stats)


def _row(label: str, r: dict) -> str:
    return (f"| {label} | {r['first_motion_s']:.2f} | {r['first_slip_s']:.2f} | "
            f"{r['peak_surface_torque']:.0f} | {r['period_s']:.2f} | {r['bit_rpm_min']:.1f} .. "
            f"{r['bit_rpm_max']:.1f} | {r['surface_min']:.0f} .. {r['surface_max']:.0f} |")


def main(argv: list[str] | None = None) -> int:
    """Print the statistics table for each wave step (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('config', nargs='?',
                    default=str(Path(__file__).resolve().parents[2] / 'config' / 'well_b.yaml'))
    ap.add_argument('--duration', type=float, default=60.0)
    ap.add_argument('--grids', default='1.6e-3,8e-4,4e-4', help='wave_dt values [s]')
    ap.add_argument('--set', action='append', metavar='KEY=VALUE', help='override (repeatable)')
    ap.add_argument('--variants', action='store_true',
                    help="run the peer code's differences one by one (VARIANTS) at --grids' first")
    ap.add_argument('--peer', metavar='CSV', help='add the row of a peer trace (peer_statistics)')
    args = ap.parse_args(argv)
    if args.variants:
        dt = float(args.grids.split(',')[0])
        base = load_params(args.config, {**parse_overrides(args.set), 'wave_dt': dt})
        sp = base.well.drive.setpoint if base.well.drive is not None else base.Omega0
        print('| run | first motion [s] | first slip [s] | peak surface torque [N m] | period [s] '
              '| bit speed after 30 s [rpm] | surface torque after 30 s [N m] |')
        print('|---|---|---|---|---|---|---|')
        for label, change in VARIANTS.items():
            p = dataclasses.replace(base, well=parse_well(change(dict(base.well.raw))))
            print(_row(label, well_statistics(p, args.duration)), flush=True)
        if args.peer:
            print(_row(f'peer code ({Path(args.peer).name})',
                       peer_statistics(args.peer, base.well.omega_th, sp)))
        return 0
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
