"""Figures of a run, after the paper's Figs. 5-9, and omega(x, t) along the string.

omega(t), zoom, overlays, spectra, bit forces, and the space-time picture of the string.

Drawing only: every function takes arrays in SI units (or a `Spectrum`), draws one figure and
saves it to `path` (format from the suffix, PNG by default). Figures are `matplotlib.figure.Figure`
objects on an Agg canvas: no pyplot, no screen, no global figure registry to close, safe on headless
machines and threads. Parent directories of `path` are created.
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from drill_twin.analysis import _validate as check
from drill_twin.analysis.errors import AnalysisError
from drill_twin.analysis.results import Spectrum

__all__ = ['plot_omega', 'plot_spectrum', 'plot_compare', 'plot_forces', 'plot_panels',
           'plot_space_time', 'new_figure', 'new_grid', 'save_figure']

_SIZE = (8.0, 4.5)    # figure size [in]
_DPI = 120            # raster resolution [dots/in]
_LABEL_T = 't [s]'
_LABEL_OMEGA = 'ω [rad/s]'


def new_figure(rows: int = 1, size: tuple[float, float] = _SIZE, sharex: bool = True
               ) -> tuple[Figure, list[Axes]]:
    """Return a figure of `rows` axes one above the other (sharing x); `size` [in], no pyplot."""
    fig = Figure(figsize=size, layout='constrained')
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, 1, sharex=sharex, squeeze=False)[:, 0]
    return fig, list(axes)


def new_grid(rows: int, cols: int, size: tuple[float, float]) -> tuple[Figure, np.ndarray]:
    """Return a figure of `rows` x `cols` axes (a 2-D array of them); `size` [in], no pyplot."""
    fig = Figure(figsize=size, layout='constrained')
    FigureCanvasAgg(fig)
    return fig, fig.subplots(rows, cols, squeeze=False)


def save_figure(fig: Figure, path: str | Path, dpi: int = _DPI) -> Path:
    """Write `fig` as a PNG at `path` (its folder made) at `dpi` [dots/in]; free it; the path."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    with matplotlib.rc_context({'agg.path.chunksize': 20000}):  # long dense lines render in chunks
        fig.savefig(out, dpi=dpi)
    fig.clear()
    return out


def _series(t: object, x: object, name: str) -> tuple[np.ndarray, np.ndarray]:
    tt = check.signal('t', t)
    return tt, check.signal(name, x, tt.size, tt)


def _crop(t: np.ndarray, t_range: tuple[float, float] | None) -> slice:
    """Select samples inside `t_range` [s] plus one on each side, so lines reach the axis edges."""
    if t_range is None:
        return slice(0, t.size)
    t0 = check.scalar('t_range[0]', t_range[0])
    t1 = check.scalar('t_range[1]', t_range[1], low=t0, low_open=True)
    i0 = max(int(np.searchsorted(t, t0, side='left')) - 1, 0)
    i1 = min(int(np.searchsorted(t, t1, side='right')) + 1, t.size)
    if i1 - i0 < 2:
        raise AnalysisError('t_range', f'({t0:g}, {t1:g}) s holds no data of t in '
                                       f'[{t[0]:g}, {t[-1]:g}] s')
    return slice(i0, i1)


def _nominal(ax: Axes, omega_nominal: float) -> None:
    value = check.scalar('omega_nominal', omega_nominal)
    ax.axhline(value, color='k', linestyle='--', linewidth=1.0,
               label=f'nominal Ω₀ = {value:.2f} rad/s')


def _limits(ax: Axes, t: np.ndarray, t_range: tuple[float, float] | None) -> None:
    ax.set_xlim(*(t_range if t_range is not None else (t[0], t[-1])))


def plot_omega(t: np.ndarray, omega: np.ndarray, path: str | Path, *, omega_nominal: float,
               title: str, t_range: tuple[float, float] | None = None) -> Path:
    """Bit speed against time with the nominal speed dashed (Fig. 5; Fig. 7 with `t_range`).

    Parameters
    ----------
    t : numpy.ndarray
        Sample times [s].
    omega : numpy.ndarray
        Bit speed [rad/s].
    path : str or pathlib.Path
        Output file (PNG unless the suffix says otherwise).
    omega_nominal : float
        Nominal bit speed, drawn dashed [rad/s].
    title : str
        Figure title; should name the model and alpha.
    t_range : tuple of float, optional
        Time span shown (t0, t1) [s]; the whole run by default.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    tt, om = _series(t, omega, 'omega')
    sel = _crop(tt, t_range)
    fig, (ax,) = new_figure()
    ax.plot(tt[sel], om[sel], linewidth=0.8, label='bit ω(t)')
    _nominal(ax, omega_nominal)
    _limits(ax, tt, t_range)
    ax.set(xlabel=_LABEL_T, ylabel=_LABEL_OMEGA, title=title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc='upper right')
    return save_figure(fig, path)


def plot_compare(runs: Sequence[tuple[str, np.ndarray, np.ndarray]], path: str | Path, *,
                 omega_nominal: float, title: str,
                 t_range: tuple[float, float] | None = None) -> Path:
    """Overlay the bit speed of several runs with the nominal speed dashed (Figs. 6 and 7).

    Parameters
    ----------
    runs : sequence of (str, numpy.ndarray, numpy.ndarray)
        (label, t [s], omega [rad/s]) per run; drawn in order, later runs on top.
    path : str or pathlib.Path
        Output file.
    omega_nominal : float
        Nominal bit speed, drawn dashed [rad/s].
    title : str
        Figure title.
    t_range : tuple of float, optional
        Time span shown (t0, t1) [s]; the union of the runs by default.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    if len(runs) == 0:
        raise AnalysisError('runs', 'is empty; pass at least one (label, t, omega)')
    fig, (ax,) = new_figure()
    lo, hi = np.inf, -np.inf
    for i, run in enumerate(runs):
        if len(run) != 3:
            raise AnalysisError(f'runs[{i}]', 'expected a (label, t, omega) triple')
        label, t, omega = run
        tt, om = _series(t, omega, f'runs[{i}] omega')
        sel = _crop(tt, t_range)
        ax.plot(tt[sel], om[sel], linewidth=0.8, label=str(label))
        lo, hi = min(lo, tt[0]), max(hi, tt[-1])
    _nominal(ax, omega_nominal)
    ax.set_xlim(*(t_range if t_range is not None else (lo, hi)))
    ax.set(xlabel=_LABEL_T, ylabel=_LABEL_OMEGA, title=title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc='upper right')
    return save_figure(fig, path)


def plot_spectrum(spectrum_or_list: Spectrum | Sequence[Spectrum], path: str | Path, *,
                  f_max: float = 20.0, title: str, labels: Sequence[str] | None = None,
                  ylabel: str = 'amplitude of ω [rad/s]') -> Path:
    """Amplitude spectra from 0 to `f_max` (Fig. 8 with 20 Hz, Fig. 9 with 2 Hz).

    Parameters
    ----------
    spectrum_or_list : Spectrum or sequence of Spectrum
        One spectrum, or several to overlay.
    path : str or pathlib.Path
        Output file.
    f_max : float
        Upper end of the frequency axis [Hz].
    title : str
        Figure title.
    labels : sequence of str, optional
        Legend entries, one per spectrum (required for several spectra to get a legend).
    ylabel : str
        Amplitude axis label with its unit.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    specs = [spectrum_or_list] if isinstance(spectrum_or_list, Spectrum) else list(spectrum_or_list)
    if not specs or not all(isinstance(s, Spectrum) for s in specs):
        raise AnalysisError('spectrum_or_list', 'expected a Spectrum or a non-empty list of them')
    if labels is not None and len(labels) != len(specs):
        raise AnalysisError('labels', f'has {len(labels)} entries for {len(specs)} spectra')
    f_max = check.scalar('f_max', f_max, low=0.0, low_open=True)
    fig, (ax,) = new_figure()
    same_window = len({s.window for s in specs}) == 1
    for i, spec in enumerate(specs):
        keep = spec.freq <= f_max * 1.001 + spec.resolution
        label = labels[i] if labels is not None else None
        if label is not None and not same_window:
            label = f'{label}, t ∈ [{spec.window[0]:.0f}, {spec.window[1]:.0f}] s'
        ax.plot(spec.freq[keep], spec.amplitude[keep], linewidth=0.9, label=label)
    first = specs[0]
    if same_window:
        ax.text(0.99, 0.97, f't ∈ [{first.window[0]:.1f}, {first.window[1]:.1f}] s, '
                f'Δf = {first.resolution:.4f} Hz', transform=ax.transAxes, ha='right', va='top',
                fontsize='small')
    ax.set_xlim(0.0, f_max)
    ax.set_ylim(bottom=0.0)
    ax.set(xlabel='f [Hz]', ylabel=ylabel, title=title)
    ax.grid(True, alpha=0.3)
    if labels is not None:
        ax.legend(loc='center right')
    return save_figure(fig, path)


def plot_forces(t: np.ndarray, W: np.ndarray, T: np.ndarray, path: str | Path, title: str, *,
                t_range: tuple[float, float] | None = None) -> Path:
    """Weight on bit and torque on bit against time, two stacked panels sharing t.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times [s].
    W : numpy.ndarray
        Weight on bit [N] (drawn in kN).
    T : numpy.ndarray
        Torque on bit [N m] (drawn in kN m).
    path : str or pathlib.Path
        Output file.
    title : str
        Figure title.
    t_range : tuple of float, optional
        Time span shown (t0, t1) [s].

    Returns
    -------
    pathlib.Path
        The file written.
    """
    tt, weight = _series(t, W, 'W')
    torque = check.signal('T', T, tt.size, tt)
    sel = _crop(tt, t_range)
    fig, (top, bottom) = new_figure(2, (8.0, 6.0))
    top.plot(tt[sel], weight[sel] * 1e-3, linewidth=0.8, color='tab:blue')
    bottom.plot(tt[sel], torque[sel] * 1e-3, linewidth=0.8, color='tab:red')
    top.set(ylabel='W [kN]', title=title)
    bottom.set(xlabel=_LABEL_T, ylabel='T [kN·m]')
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
    _limits(bottom, tt, t_range)
    return save_figure(fig, path)


def plot_panels(panels: Sequence[tuple[str, np.ndarray, np.ndarray]], path: str | Path, *,
                omega_nominal: float, title: str) -> Path:
    """Draw bit speeds in stacked panels (a), (b), ... on shared axes, like the paper's Fig. 5.

    Parameters
    ----------
    panels : sequence of (label, t, omega)
        One panel each: its label, sample times [s] and bit speed [rad/s].
    path : str or pathlib.Path
        Output file.
    omega_nominal : float
        Nominal bit speed, drawn dashed in every panel [rad/s].
    title : str
        Figure title.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    if not panels:
        raise AnalysisError('panels', 'is empty; give at least one (label, t, omega)')
    fig, axes = new_figure(len(panels), size=(_SIZE[0], 2.25 * len(panels)))
    for letter, ax, (label, t, omega) in zip('abcdefghijklmnopqrstuvwxyz', axes, panels):
        tt, om = _series(t, omega, 'omega')
        ax.plot(tt, om, linewidth=0.6, color='tab:blue', antialiased=False)  # dense: small PNG
        _nominal(ax, omega_nominal)
        ax.set_title(f'({letter}) {label}', loc='left', fontsize='medium')
        ax.set_ylabel(_LABEL_OMEGA)
        ax.grid(True, alpha=0.3)
    for ax in axes[1:]:
        ax.sharey(axes[0])
    axes[0].legend(loc='upper right', fontsize='small')
    axes[-1].set_xlabel(_LABEL_T)
    axes[-1].set_xlim(0.0, max(float(np.max(p[1])) for p in panels))
    fig.suptitle(title)
    return save_figure(fig, path)


def plot_space_time(t: np.ndarray, x: np.ndarray, omega: np.ndarray, path: str | Path, *,
                    title: str, omega_nominal: float | None = None) -> Path:
    """Angular speed along the string against time: depth down, time across, omega as colour.

    Torsional waves show as slanted stripes (slope the wave speed c); stick at the bit as the
    dark band at the bottom. Drawn as an image on the sample grid (nearest value per cell).

    Parameters
    ----------
    t : numpy.ndarray
        Profile times [s], increasing (nearly uniform: the image spans t[0] .. t[-1]).
    x : numpy.ndarray
        Depths of the grid points [m], increasing from 0 (top drive) to L1 + L2 (bit).
    omega : numpy.ndarray
        Angular speed [rad/s], shape (len(t), len(x)).
    path : str or pathlib.Path
        Output file.
    title : str
        Figure title.
    omega_nominal : float, optional
        Nominal speed [rad/s]: the colour scale spans 0 .. 3 omega_nominal (backward rotation
        and faster speeds saturate), as the live markers; else the data's range.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    tt = check.signal('t', t)
    xx = check.signal('x', x)
    if tt.size < 2 or xx.size < 2:
        raise AnalysisError('omega(x, t)', f'{tt.size} profiles of {xx.size} points: at least '
                                           '2 of 2 are needed')
    if np.any(np.diff(tt) <= 0) or np.any(np.diff(xx) <= 0):
        raise AnalysisError('omega(x, t)', 't and x must increase')
    om = np.asarray(omega, dtype=np.float64)
    if om.shape != (tt.size, xx.size):
        raise AnalysisError('omega', f'has shape {om.shape}, expected {(tt.size, xx.size)} '
                                     '(profiles, grid points)')
    if not np.isfinite(om).all():
        raise AnalysisError('omega', 'holds non-finite values')
    if omega_nominal is not None:
        low, high = 0.0, 3.0 * check.scalar('omega_nominal', omega_nominal)
    else:
        low, high = float(om.min()), float(om.max())
        high = high if high > low else low + 1.0
    half_t, half_x = 0.5 * (tt[-1] - tt[0]) / (tt.size - 1), 0.5 * (xx[-1] - xx[0]) / (xx.size - 1)
    fig, (ax,) = new_figure(1, (8.0, 5.0))
    image = ax.imshow(om.T, aspect='auto', origin='upper', interpolation='nearest',
                      cmap='coolwarm', vmin=low, vmax=high,
                      extent=(tt[0] - half_t, tt[-1] + half_t, xx[-1] + half_x, xx[0] - half_x))
    fig.colorbar(image, ax=ax, label=_LABEL_OMEGA)
    ax.set(xlabel=_LABEL_T, ylabel='depth x [m]', title=title)
    return save_figure(fig, path)
