"""Operating maps of a sweep (PNG, matplotlib Agg): severity, stick fraction, ROP and MSE.

Over two numeric axes, one figure per facet (each case, and each value of the other axes): four
heat maps of the ensemble means, the stick-slip boundary (where half the ensemble sticks) drawn
solid, and the linear stability boundary of the nominal state (Re s = 0 of the axial chatter root,
`model/stability.py`, evaluated on a fine grid) drawn dashed. Over one numeric axis: the four
metrics against it, mean with the standard deviation as error bars and the min-max band.
"""
from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from drill_twin.apps.sweep import run as core

__all__ = ['PANELS', 'draw_maps', 'is_geometric']

# column, title, unit, scale from SI
PANELS = (('severity', 'stick-slip severity (max - min) / (2 mean)', '-', 1.0),
          ('stick_fraction', 'stick fraction', '-', 1.0),
          ('rop_mean', 'rate of penetration', 'm/h', 3600.0),
          ('mse_mean', 'mechanical specific energy', 'MPa', 1e-6))
_FINE = 60   # fine grid for the linear stability boundary, per axis


def is_geometric(values) -> bool:
    """Whether sorted `values` (3 or more, positive) are evenly spaced in log, not linearly."""
    v = np.sort(np.asarray(values, dtype=float))
    if v.size < 3 or v[0] <= 0:
        return False
    lin, log = np.diff(v), np.diff(np.log(v))
    return bool(np.allclose(log, log[0], rtol=1e-6) and not np.allclose(lin, lin[0], rtol=1e-6))


def _edges(v: np.ndarray, log: bool) -> np.ndarray:
    if v.size == 1:
        return np.array([v[0] * 0.9, v[0] * 1.1]) if log else np.array([v[0] - 0.5, v[0] + 0.5])
    w = np.log(v) if log else v
    mid = 0.5 * (w[1:] + w[:-1])
    e = np.concatenate([[w[0] - (mid[0] - w[0])], mid, [w[-1] + (w[-1] - mid[-1])]])
    return np.exp(e) if log else e


def _slug(text: str) -> str:
    return re.sub(r'[^A-Za-z0-9.=-]+', '_', text).strip('_') or 'all'


def _facets(spec, points) -> list[tuple[str, Any]]:
    """(title, point rows) per case and per combination of the axes that are not mapped."""
    keys = (['case'] if spec.cases else []) + [k for k in spec.axes if k not in (spec.maps or ())]
    if not keys:
        return [('', points)]
    out = []
    for values, group in points.groupby(keys, sort=False, dropna=False):
        values = values if isinstance(values, tuple) else (values,)
        out.append((', '.join(f'{v}' if k == 'case' else f'{k} = {v:g}'
                              if isinstance(v, float) else f'{k} = {v}'
                              for k, v in zip(keys, values)), group))
    return out


def _label_axis(ax, which: str, key: str) -> None:
    from matplotlib.ticker import EngFormatter

    unit = core.unit_of(key)
    getattr(ax, f'set_{which}label')(f'{key} [{unit}]' if unit else key)
    axis = ax.xaxis if which == 'x' else ax.yaxis
    if unit == 'N':   # 150 k rather than 150000
        axis.set_major_formatter(EngFormatter(sep=' '))


def _limits(data: np.ndarray) -> tuple[float, float, str]:
    """Colour limits that an outlier cell cannot squash the rest of the map into."""
    finite = data[np.isfinite(data)]
    if finite.size == 0:
        return 0.0, 1.0, 'neither'
    q1, q3 = np.percentile(finite, [25, 75])
    lo = max(finite.min(), q1 - 3 * (q3 - q1))   # Tukey's far-out fences
    hi = min(finite.max(), q3 + 3 * (q3 - q1))
    if hi <= lo:
        lo, hi = finite.min(), finite.max() if finite.max() > finite.min() else finite.min() + 1
    extend = {(False, False): 'neither', (True, False): 'min', (False, True): 'max',
              (True, True): 'both'}[(bool(finite.min() < lo), bool(finite.max() > hi))]
    return float(lo), float(hi), extend


def _stability(spec, group, x: str, y: str, xs, ys, log_x: bool, log_y: bool):
    base = spec.points[int(group['point'].iloc[0])].params
    fx = (np.geomspace if log_x else np.linspace)(min(xs), max(xs), _FINE)
    fy = (np.geomspace if log_y else np.linspace)(min(ys), max(ys), _FINE)
    rate = np.full((fy.size, fx.size), np.nan)
    for j, yv in enumerate(fy):
        for i, xv in enumerate(fx):
            try:
                rate[j, i] = core.growth_rate(core.vary(base, {x: float(xv), y: float(yv)}))
            except Exception:  # a point the parameters refuse: no boundary there
                pass
    return fx, fy, rate


def _heat_maps(spec, df, directory: Path, plt) -> list[Path]:
    from matplotlib.lines import Line2D

    x, y = spec.maps
    points = df[df['kind'] == 'point']
    paths = []
    xs, ys = np.array(sorted(set(spec.axes[x]))), np.array(sorted(set(spec.axes[y])))
    log_x, log_y = is_geometric(xs), is_geometric(ys)
    for title, group in _facets(spec, points):
        fig, axes = plt.subplots(2, 2, figsize=(12, 9), constrained_layout=True)
        share = np.full((ys.size, xs.size), np.nan)
        fields = {c: np.full((ys.size, xs.size), np.nan) for c, *_ in PANELS}
        for _, row in group.iterrows():
            i, j = int(np.searchsorted(xs, row[x])), int(np.searchsorted(ys, row[y]))
            for c, _t, _u, scale in PANELS:
                fields[c][j, i] = row[c] * scale
            if row['n_ok'] > 0:
                share[j, i] = row['n_stick'] / row['n_ok']
        fx, fy, rate = _stability(spec, group, x, y, xs, ys, log_x, log_y)
        for ax, (c, label, unit, _scale) in zip(axes.flat, PANELS):
            data = np.ma.masked_invalid(fields[c])
            lo, hi, extend = _limits(fields[c])
            mesh = ax.pcolormesh(_edges(xs, log_x), _edges(ys, log_y), data, cmap='viridis',
                                 shading='flat', vmin=lo, vmax=hi)
            ax.set_facecolor('0.85')   # cells without a value (every run failed, or undefined)
            fig.colorbar(mesh, ax=ax, label='' if unit == '-' else unit, extend=extend)
            handles = []
            if xs.size >= 2 and ys.size >= 2 and np.nanmin(share) < 0.5 < np.nanmax(share):
                ax.contour(xs, ys, share, levels=[0.5], colors='white', linewidths=2.0)
                handles.append(Line2D([], [], color='white', lw=2,
                                      label='stick-slip boundary (half the runs stick)'))
            if np.isfinite(rate).any() and np.nanmin(rate) < 0 < np.nanmax(rate):
                ax.contour(fx, fy, rate, levels=[0.0], colors='red', linestyles='--',
                           linewidths=1.5)
                handles.append(Line2D([], [], color='red', ls='--', lw=1.5,
                                      label='linear stability boundary of the nominal state'))
                _label_regions(ax, fx, fy, rate)
            if log_x:
                ax.set_xscale('log')
            if log_y:
                ax.set_yscale('log')
            _label_axis(ax, 'x', x)
            _label_axis(ax, 'y', y)
            ax.set_title(label)
            if handles:
                ax.legend(handles=handles, loc='upper right', fontsize=7, facecolor='0.6',
                          framealpha=0.8)
        verdict = _verdict(rate)
        finite = share[np.isfinite(share)]
        if finite.size and (finite >= 0.5).all():
            verdict += ('; ' if verdict else '\n') + 'at least half the runs stick at every point'
        elif finite.size and (finite < 0.5).all():
            verdict += ('; ' if verdict else '\n') + 'fewer than half the runs stick anywhere'
        paths.append(_finish(fig, directory / f'map_{_slug(title or spec.name)}.png',
                             f'{spec.name}{": " + title if title else ""} — '
                             f'{spec.runs_per_point} runs per point, {spec.duration:g} s from the '
                             f'{spec.start} state, metrics over t > settle time{verdict}'))
    return paths


def _label_regions(ax, fx, fy, rate) -> None:
    """Write 'linearly unstable' / 'stable' at the middle of each side of the boundary."""
    gx, gy = np.meshgrid(fx, fy)
    for sign, text in ((1, 'linearly\nunstable'), (-1, 'linearly\nstable')):
        sel = np.isfinite(rate) & (np.sign(rate) == sign)
        if sel.sum() < 4:
            continue
        ax.text(np.median(gx[sel]), np.median(gy[sel]), text, color='red', fontsize=8,
                ha='center', va='center',
                bbox={'facecolor': 'white', 'alpha': 0.6, 'lw': 0, 'pad': 1})


def _verdict(rate: np.ndarray) -> str:
    finite = rate[np.isfinite(rate)]
    if finite.size == 0:
        return ''
    if (finite > 0).all():
        return '\nlinear analysis: the nominal state is unstable over the whole map'
    if (finite < 0).all():
        return '\nlinear analysis: the nominal state is stable over the whole map'
    return ''


def _line_plots(spec, df, key: str, directory: Path, plt) -> list[Path]:
    points = df[df['kind'] == 'point']
    fig, axes = plt.subplots(2, 2, figsize=(12, 8), constrained_layout=True)
    groups = points.groupby('case', sort=False) if spec.cases else [('', points)]
    log = is_geometric(points[key])
    for case, group in groups:
        group = group.sort_values(key)
        xv = group[key].to_numpy(float)
        for ax, (c, label, unit, scale) in zip(axes.flat, PANELS):
            mean = group[c].to_numpy(float) * scale
            std = group[c + '_std'].to_numpy(float) * scale
            ax.errorbar(xv, mean, yerr=np.nan_to_num(std), marker='o', ms=3, capsize=2,
                        label=str(case) or None)
            ax.fill_between(xv, group[c + '_min'].to_numpy(float) * scale,
                            group[c + '_max'].to_numpy(float) * scale, alpha=0.15)
    for ax, (c, label, unit, scale) in zip(axes.flat, PANELS):
        if log:
            ax.set_xscale('log')
        _label_axis(ax, 'x', key)
        ax.set_ylabel('' if unit == '-' else unit)
        ax.set_title(label)
        if spec.cases:
            ax.legend(fontsize=8)
    return [_finish(fig, directory / f'metrics_{_slug(key)}.png',
                    f'{spec.name} — mean, standard deviation (bars) and min-max (band) over '
                    f'{spec.runs_per_point} runs per point, {spec.duration:g} s from the '
                    f'{spec.start} state')]


def _finish(fig, path: Path, title: str) -> Path:
    """Title, save (PNG, 90 dpi) and close a figure; return its path."""
    import matplotlib.pyplot as plt
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def draw_maps(spec, df, directory: str | Path) -> list[Path]:
    """Draw what the axes allow: heat maps over two, line plots over one; return the files."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    directory = Path(directory)
    points = df[df['kind'] == 'point']
    if points.empty:
        return []
    if spec.maps:
        return _heat_maps(spec, df, directory, plt)
    numeric = [k for k in spec.varied
               if points[k].nunique() >= 2 and all(isinstance(v, (int, float))
                                                   and not isinstance(v, bool)
                                                   and math.isfinite(v) for v in points[k])]
    if len(numeric) >= 1:
        return _line_plots(spec, df, numeric[0], directory, plt)
    return []
