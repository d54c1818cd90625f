"""A real well: survey, string sections, mud, side friction, and their arrays on a grid (numpy).

The ``well:`` mapping of the parameter YAML (`parse_well`, refused with one-line reasons):

    md: 2500.0                          # measured depth of the bit [m]
    survey: [[0, 0], [500, 0], [1600, 60], [2500, 60]]   # md [m] -> inclination [deg]
    sections:                           # from the bit upward; lengths add up to md
      - {name: BHA, length: 230, area: 2.286619e-2, J: 1.498193e-4, r_contact: 0.097129,
         G: 67.0e+9, rho: 7850}
      - {name: pipe, length: 2270, OD: 0.146529, ID: 0.123024, G: 61.0e+9, rho: 7850}
    mud_density: 0.0                    # [kg/m^3]: buoyancy factor 1 - mud_density / rho
    c_v: 0.0833                         # viscous damping rate [1/s]: omega' = -c_v omega
    mu_s: 0.3                           # side (static) friction coefficient [-]
    ratio: 0.65                         # dynamic / static friction, in (0, 1]
    omega_th: 1.5                       # static below |omega| < omega_th [rad/s]
    bit: off_bottom                     # off_bottom | on_bottom (the paper's bit-rock law)
    start: rest                         # rest | paper | nominal
    drive: {Kp: 38.0e+3, Ki: 100.0e+3, period: 0.01, setpoint: 4.18879, lag: 1.0}

The survey is interpolated linearly (azimuth is not read: the soft-string torque model uses the
inclination only). A section is given by OD and ID [m] or by area [m^2], polar moment J [m^4] and
contact radius r_contact [m] (an equivalent, averaged section). Side friction (soft string): the
contact force per metre is the buoyed weight per metre rho A g (1 - mud_density / rho) sin(inc),
the limit torque per metre f_s = mu_s x that x the contact radius. ``drive`` (optional) is a PI on
the top-drive speed, tau_m = Kp e + Ki int e dt at a period, e = sp - omega_TD, the set-point sp
rising from 0 to ``setpoint`` [rad/s] through a first-order lag of ``lag`` [s] (0: a step); it
runs when the parameters' top_drive is 'inertia', clipped to tau_min, tau_max.

`grid_arrays` puts the well on the characteristic grid of one step dt (`grid_step`: the largest
<= wave_dt on which the sections fit exactly if their travel times are commensurate, else the one
that divides the longest travel time): section k gets n_k = max(1, round(L_k / (c_k dt))) cells
of dx_k = c_k dt (c_k = sqrt(G_k / rho_k)), so its length is rounded to the grid by at most half a
cell (`WellGrid.rounding` reports it), while its friction and damping keep the given length's
totals; the nodes carry the impedances on each side, the lumped static friction limit f_s dx
(f_s at the cell's midpoint) and damping c_v rho J dx, half a cell's each side.
"""
from __future__ import annotations

import math
from fractions import Fraction
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from drill_twin.errors import ConfigError
from drill_twin.model.spec import check_number

__all__ = ['GRAVITY', 'Section', 'PIDrive', 'Well', 'WellGrid', 'parse_well', 'grid_arrays',
           'grid_step', 'WELL_NUMBERS',
           'friction_per_metre', 'inclination', 'static_torque', 'dynamic_torque', 'BITS',
           'WELL_STARTS']

#: gravity [m/s^2] (as Aarsnes & Shor's code)
GRAVITY = 9.81
BITS = ('off_bottom', 'on_bottom')
WELL_STARTS = ('rest', 'paper', 'nominal')
_KEYS = ('md', 'survey', 'sections', 'mud_density', 'c_v', 'mu_s', 'ratio', 'omega_th', 'bit',
         'start', 'drive')
_SECTION_KEYS = ('name', 'length', 'OD', 'ID', 'area', 'J', 'r_contact', 'G', 'rho')
#: the well's scalar physical keys: (unit, low, high, low end open, default), checked by
#: `parse_well` and bounding a calibration's fit (`drill_twin.calibration`)
WELL_NUMBERS = {'mud_density': ('kg/m^3', 0.0, 3e3, False, 0.0),
                'c_v': ('1/s', 0.0, 1e3, False, 0.0),
                'mu_s': ('-', 0.0, 5.0, False, 0.0),
                'ratio': ('-', 0.0, 1.0, True, 1.0),
                'omega_th': ('rad/s', 0.0, 100.0, True, 1.0)}


@dataclass(frozen=True)
class Section:
    """A string section: length [m], area [m^2], polar moment J [m^4], r_contact [m], G, rho."""

    name: str
    length: float
    area: float
    J: float
    r_contact: float
    G: float
    rho: float

    @property
    def wave_speed(self) -> float:
        """sqrt(G / rho) [m/s]."""
        return math.sqrt(self.G / self.rho)

    @property
    def impedance(self) -> float:
        """J sqrt(G rho) [N m s/rad]."""
        return self.J * math.sqrt(self.G * self.rho)


@dataclass(frozen=True)
class PIDrive:
    """The well's top-drive PI (module docstring): gains [N m s/rad, N m/rad], period, lag [s]."""

    Kp: float
    Ki: float
    period: float
    setpoint: float
    lag: float


@dataclass(frozen=True)
class Well:
    """A parsed, checked `well:` mapping (module docstring); `raw` is the mapping itself."""

    md: float
    survey_md: tuple[float, ...]
    survey_inc: tuple[float, ...]   # [deg]
    sections: tuple[Section, ...]   # from the bit upward
    mud_density: float
    c_v: float
    mu_s: float
    ratio: float
    omega_th: float
    bit: str
    start: str
    drive: PIDrive | None
    raw: Mapping[str, Any]

    def from_top(self) -> tuple[Section, ...]:
        """Return the sections from the top down."""
        return tuple(reversed(self.sections))


def _number(key: str, value: Any, low: float, high: float = math.inf, *, low_open: bool = False,
            unit: str = '') -> float:
    return check_number(key, value, unit or '-', low, high, low_open=low_open)


def _section(i: int, raw: Any) -> Section:
    where = f'well.sections[{i}]'
    if not isinstance(raw, Mapping):
        raise ConfigError(where, raw, 'a mapping of ' + ', '.join(_SECTION_KEYS))
    for k in raw:
        if k not in _SECTION_KEYS:
            raise ConfigError(f'{where}.{k}', raw[k], 'a key of ' + ', '.join(_SECTION_KEYS))
    name = str(raw.get('name', f'section {i}'))
    for k in ('length', 'G', 'rho'):
        if k not in raw:
            raise ConfigError(f'{where}.{k}', None, 'a value (the key is missing)')
    length = _number(f'{where}.length', raw['length'], 0.0, 2e4, low_open=True, unit='m')
    G = _number(f'{where}.G', raw['G'], 1e8, 1e12, unit='Pa')
    rho = _number(f'{where}.rho', raw['rho'], 100.0, 3e4, unit='kg/m^3')
    if 'OD' in raw or 'ID' in raw:
        if any(k in raw for k in ('area', 'J', 'r_contact')):
            raise ConfigError(where, name, 'either OD and ID or area, J and r_contact, not both')
        od = _number(f'{where}.OD', raw.get('OD'), 0.0, 2.0, low_open=True, unit='m')
        idia = _number(f'{where}.ID', raw.get('ID'), 0.0, 2.0, unit='m')
        if idia >= od:
            raise ConfigError(f'{where}.ID', idia, f'< OD = {od:g} m (inner below outer)')
        ro, ri = od / 2, idia / 2
        return Section(name, length, math.pi * (ro ** 2 - ri ** 2),
                       math.pi / 2 * (ro ** 4 - ri ** 4), ro, G, rho)
    area = _number(f'{where}.area', raw.get('area'), 0.0, 3.0, low_open=True, unit='m^2')
    J = _number(f'{where}.J', raw.get('J'), 0.0, 1.0, low_open=True, unit='m^4')
    r = _number(f'{where}.r_contact', raw.get('r_contact'), 0.0, 1.0, low_open=True, unit='m')
    return Section(name, length, area, J, r, G, rho)


def parse_well(raw: Any) -> Well:
    """Check a `well:` mapping and return the `Well`; ConfigError (one line) if it is refused."""
    if not isinstance(raw, Mapping):
        raise ConfigError('well', raw, 'a mapping of ' + ', '.join(_KEYS))
    for k in raw:
        if k not in _KEYS:
            raise ConfigError(f'well.{k}', raw[k], 'a key of ' + ', '.join(_KEYS))
    for k in ('md', 'survey', 'sections'):
        if k not in raw:
            raise ConfigError(f'well.{k}', None, 'a value (the key is missing)')
    md = _number('well.md', raw['md'], 0.0, 2e4, low_open=True, unit='m')
    survey = raw['survey']
    if not isinstance(survey, (list, tuple)) or len(survey) < 1:
        raise ConfigError('well.survey', survey, 'a list of [md m, inclination deg] pairs')
    s_md, s_inc = [], []
    for i, row in enumerate(survey):
        if not isinstance(row, (list, tuple)) or len(row) not in (2, 3):
            raise ConfigError(f'well.survey[{i}]', row, '[md m, inclination deg] (azimuth, a '
                              'third value, is not used)')
        m = _number(f'well.survey[{i}].md', row[0], 0.0, 2e4, unit='m')
        if s_md and m <= s_md[-1]:
            raise ConfigError(f'well.survey[{i}].md', m, f'> {s_md[-1]:g} m (the survey must '
                              'increase in depth)')
        s_md.append(m)
        s_inc.append(_number(f'well.survey[{i}].inclination', row[1], 0.0, 180.0, unit='deg'))
    sections_raw = raw['sections']
    if not isinstance(sections_raw, (list, tuple)) or not sections_raw:
        raise ConfigError('well.sections', sections_raw, 'a list of sections from the bit up')
    sections = tuple(_section(i, s) for i, s in enumerate(sections_raw))
    total = sum(s.length for s in sections)
    if abs(total - md) > 1e-6 * md:
        raise ConfigError('well.sections', f'lengths adding up to {total:g} m',
                          f'lengths adding up to md = {md:g} m')
    num = {k: _number(f'well.{k}', raw.get(k, default), low, high, low_open=low_open, unit=unit)
           for k, (unit, low, high, low_open, default) in WELL_NUMBERS.items()}
    mud, c_v, mu_s, ratio, omega_th = (num[k] for k in ('mud_density', 'c_v', 'mu_s', 'ratio',
                                                        'omega_th'))
    if any(mud >= s.rho for s in sections):
        raise ConfigError('well.mud_density', mud, '< the density of every section (buoyancy)')
    bit = raw.get('bit', 'off_bottom')
    if bit not in BITS:
        raise ConfigError('well.bit', bit, ' | '.join(BITS))
    start = raw.get('start', 'rest')
    if start not in WELL_STARTS:
        raise ConfigError('well.start', start, ' | '.join(WELL_STARTS))
    drive = None
    if raw.get('drive') is not None:
        d = raw['drive']
        if not isinstance(d, Mapping):
            raise ConfigError('well.drive', d, 'a mapping of Kp, Ki, period, setpoint, lag')
        for k in d:
            if k not in ('Kp', 'Ki', 'period', 'setpoint', 'lag'):
                raise ConfigError(f'well.drive.{k}', d[k], 'a key of Kp, Ki, period, setpoint, '
                                  'lag')
        drive = PIDrive(_number('well.drive.Kp', d.get('Kp'), 0.0, 1e9, unit='N m s/rad'),
                        _number('well.drive.Ki', d.get('Ki'), 0.0, 1e9, unit='N m/rad'),
                        _number('well.drive.period', d.get('period'), 1e-5, 1.0, unit='s'),
                        _number('well.drive.setpoint', d.get('setpoint'), -100.0, 100.0,
                                unit='rad/s'),
                        _number('well.drive.lag', d.get('lag', 0.0), 0.0, 1e3, unit='s'))
    return Well(md, tuple(s_md), tuple(s_inc), sections, mud, c_v, mu_s, ratio, omega_th, bit,
                start, drive, dict(raw))


def inclination(well: Well, x: np.ndarray) -> np.ndarray:
    """Inclination [rad] at measured depths `x` [m] (linear in the survey, held beyond it)."""
    return np.radians(np.interp(x, well.survey_md, well.survey_inc))


def friction_per_metre(well: Well, section: Section, x: np.ndarray) -> np.ndarray:
    """Return the static limit torque per metre f_s [N m/m] of `section` at depths `x` [m]."""
    weight = section.rho * section.area * GRAVITY * (1.0 - well.mud_density / section.rho)
    return well.mu_s * weight * np.abs(np.sin(inclination(well, x))) * section.r_contact


def _section_tops(well: Well) -> list[tuple[Section, float, float]]:
    out, top = [], 0.0
    for s in well.from_top():
        out.append((s, top, top + s.length))
        top += s.length
    return out


def static_torque(well: Well, points: int = 200_001) -> float:
    """Return the breakaway torque int f_s dx of the string as given [N m] (fine trapezoid)."""
    total = 0.0
    for s, top, bottom in _section_tops(well):
        x = np.linspace(top, bottom, points)
        f = friction_per_metre(well, s, x)
        total += float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(x)))
    return total


def dynamic_torque(well: Well, omega: float) -> float:
    """Steady torque at the top of a string turning uniformly at `omega` [rad/s] >= omega_th [N m].

    ratio int f_s dx + c_v omega int rho J dx.
    """
    damping = sum(well.c_v * s.rho * s.J * s.length for s in well.sections)
    return well.ratio * static_torque(well) + damping * omega


@dataclass(frozen=True)
class WellGrid:
    """The well on a characteristic grid of step dt: nodes 0 (top) .. N (bit), per-node arrays.

    Arrays of N + 1 nodes: ``x`` depth [m], ``Z_up`` / ``Z_down`` the impedance of the section
    above / below the node (0 beyond the ends) [N m s/rad], ``F_s`` the lumped static friction
    limit f_s dx [N m], ``D`` the lumped damping c_v rho J dx [N m s/rad], ``inertia`` rho J dx
    [kg m^2] (dx the node's share: half a cell each side). ``cells`` per section from the top,
    ``rounding`` the length change of each section [m] (grid length - given length).
    """

    dt: float
    x: np.ndarray
    Z_up: np.ndarray
    Z_down: np.ndarray
    F_s: np.ndarray
    D: np.ndarray
    inertia: np.ndarray
    cells: tuple[int, ...]
    rounding: tuple[float, ...]

    @property
    def n(self) -> int:
        """Cells (nodes below the top)."""
        return self.x.size - 1


def grid_step(well: Well, wave_dt: float) -> float:
    """Return the common step [s]: the largest <= `wave_dt` on which every section fits.

    If the sections' travel times L_k / c_k are commensurate (ratios of integers below 10 000,
    as the paper's string), dt = g / ceil(g / wave_dt) with g their largest common divisor: the
    lengths are then exact. Else the longest travel time is divided into whole steps
    (dt = tau_max / ceil(tau_max / wave_dt)) and the other sections are rounded to it.
    """
    if not (math.isfinite(wave_dt) and wave_dt > 0.0):
        raise ConfigError('wave_dt', wave_dt, 'a finite step > 0 s')
    times = [s.length / s.wave_speed for s in well.sections]
    g = times[0]
    for t in times[1:]:
        ratio = Fraction(g / t).limit_denominator(10_000)
        if abs(float(ratio) - g / t) > 1e-12 * (g / t):
            longest = max(times)
            return longest / max(1, math.ceil(longest / wave_dt * (1.0 - 1e-12)))
        g = t / ratio.denominator
    return g / max(1, math.ceil(g / wave_dt * (1.0 - 1e-12)))


def grid_arrays(well: Well, wave_dt: float) -> WellGrid:
    """Put `well` on the grid of `grid_step` <= `wave_dt` [s] (module docstring: the rule)."""
    dt = grid_step(well, wave_dt)
    cells, rounding, xs, zs, fs, ds, ms = [], [], [0.0], [], [], [], []
    top = 0.0
    for s in well.from_top():
        dx0 = s.wave_speed * dt
        n = max(1, int(round(s.length / dx0)))
        cells.append(n)
        rounding.append(n * dx0 - s.length)
        # node positions on the grid; friction read at the given well's depth (scaled)
        scale = s.length / (n * dx0)
        x_cell = top + (np.arange(n) + 0.5) * dx0 * scale
        # friction and damping of the given length (the section's totals kept under rounding)
        f = friction_per_metre(well, s, x_cell) * dx0 * scale
        xs.extend((xs[-1] + (np.arange(1, n + 1)) * dx0).tolist())
        zs.append(np.full(n, s.impedance))
        fs.append(f)
        ds.append(np.full(n, well.c_v * s.rho * s.J * dx0 * scale))
        ms.append(np.full(n, s.rho * s.J * dx0))
        top += s.length
    z_cell, f_cell = np.concatenate(zs), np.concatenate(fs)
    d_cell, m_cell = np.concatenate(ds), np.concatenate(ms)
    N = z_cell.size

    def to_nodes(c: np.ndarray) -> np.ndarray:
        node = np.zeros(N + 1)
        node[:-1] += 0.5 * c
        node[1:] += 0.5 * c
        return node

    Z_up, Z_down = np.zeros(N + 1), np.zeros(N + 1)
    Z_up[1:], Z_down[:-1] = z_cell, z_cell
    return WellGrid(dt, np.array(xs), Z_up, Z_down, to_nodes(f_cell), to_nodes(d_cell),
                    to_nodes(m_cell), tuple(cells), tuple(rounding))
