"""Which parameters a calibration may fit, their names and their bounds.

A fit key is a physical parameter: a well key (``mu_s``, ``ratio``, ``omega_th``, ``c_v``,
``mud_density``, named ``well.mu_s`` or plainly ``mu_s``: reported as ``well.KEY``) or a float of
the schema that describes the string, the bit, the rock or the drive (J_TD, eps1, sigma1, W0,
...). Structural keys (integers and choices: N1, model, torsion_scheme), the numerics (dt,
wave_dt, alpha), the geometry (L1, L2, the radii, the well's sections and survey) and the
limits and metrics (omega_stick, W0_max, settle_time, ...) are refused with one line. Bounds are
the schema's range (`model.params.SPECS`, `model.well.WELL_NUMBERS`), narrowed by the user's.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from drill_twin.errors import ConfigError
from drill_twin.model.params import SPECS, Params
from drill_twin.model.spec import check_number
from drill_twin.model.well import WELL_NUMBERS

__all__ = ['FitKey', 'fit_keys', 'parse_bounds', 'NOT_FITTED', 'fittable']

#: schema floats a fit may not move: numerics, geometry, limits, regimes and metrics
NOT_FITTED = ('alpha', 'dt', 'wave_dt', 'L1', 'L2', 'r_po', 'r_pi', 'r_co', 'r_ci',
              'top_drive_speed_max', 'W0_max', 'omega_stick', 'bounce_W', 'settle_time',
              'severity_window')


def fittable() -> tuple[str, ...]:
    """Every key a calibration may fit (well keys as ``well.KEY``)."""
    return tuple(f'well.{k}' for k in WELL_NUMBERS) + tuple(
        k for k, s in SPECS.items() if s.kind == 'float' and k not in NOT_FITTED)


@dataclass(frozen=True)
class FitKey:
    """A fitted parameter: its name (``well.mu_s``, ``J_TD``), unit and bounds [SI]."""

    name: str
    unit: str
    low: float
    high: float

    @property
    def is_well(self) -> bool:
        """A key of the `well:` mapping."""
        return self.name.startswith('well.')

    def value(self, p: Params) -> float:
        """Return this key's value in `p`."""
        if self.is_well:
            if p.well is None:
                raise ConfigError('--fit', self.name, 'a key of a config with a well: mapping')
            return float(getattr(p.well, self.name[5:]))
        return float(getattr(p, self.name))


def _schema_spec(name: str) -> tuple[str, float, float, bool, bool]:
    """Return (unit, low, high, low end open, high end open) of a fittable key, as declared."""
    if name.startswith('well.'):
        unit, low, high, low_open, _ = WELL_NUMBERS[name[5:]]
        return unit, low, high, low_open, False
    s = SPECS[name]
    return s.unit, s.low, s.high, s.low_open, s.high_open


def _schema_range(name: str) -> tuple[str, float, float]:
    """Return (unit, low, high) of a fittable key; open ends nudged inside by 1e-9 (relative)."""
    unit, low, high, low_open, high_open = _schema_spec(name)
    if low_open:
        low = low + 1e-9 * max(1.0, abs(high - low))
    if high_open:
        high = high - 1e-9 * max(1.0, abs(high - low))
    return unit, float(low), float(high)


def _canonical(key: str) -> str:
    key = key.strip()
    if key in WELL_NUMBERS:
        return 'well.' + key
    if key.startswith('well.') and key[5:] in WELL_NUMBERS:
        return key
    if key in SPECS and SPECS[key].kind == 'float' and key not in NOT_FITTED:
        return key
    allowed = ', '.join(fittable())
    if key in SPECS or key.startswith('well.') or key in ('md', 'survey', 'sections'):
        raise ConfigError('--fit', key, f'a physical parameter, not a structural, numerical or '
                          f'geometric key: {allowed}')
    raise ConfigError('--fit', key, f'a parameter key: {allowed}')


def fit_keys(text: str, bounds: dict[str, tuple[float, float]] | None = None) -> list[FitKey]:
    """Return the keys of ``--fit KEY[,KEY...]`` with their bounds (ConfigError if refused).

    `bounds` (`parse_bounds`) narrow the schema's range; they must lie inside it.
    """
    names = [k for k in (text or '').split(',') if k.strip()]
    if not names:
        raise ConfigError('--fit', text, 'one or more keys, comma-separated: ' +
                          ', '.join(fittable()))
    out, seen = [], set()
    bounds = {_canonical(k): v for k, v in (bounds or {}).items()}
    for raw in names:
        name = _canonical(raw)
        if name in seen:
            raise ConfigError('--fit', raw, 'each key once')
        seen.add(name)
        unit, low, high = _schema_range(name)
        if name in bounds:
            lo, hi = bounds.pop(name)
            _, a, b, a_open, b_open = _schema_spec(name)
            for end, v in (('low', lo), ('high', hi)):
                check_number(f'--bounds {name} ({end} end)', v, unit, a, b, low_open=a_open,
                             high_open=b_open)
            low, high = lo, hi
        out.append(FitKey(name, unit, low, high))
    if bounds:
        key = next(iter(bounds))
        raise ConfigError('--bounds', key, 'bounds of a key given to --fit: '
                          + ', '.join(k.name for k in out))
    return out


def parse_bounds(items: list[str] | None) -> dict[str, tuple[float, float]]:
    """``KEY=LO:HI`` strings as {key: (lo, hi)} (LO < HI, finite numbers)."""
    out: dict[str, tuple[float, float]] = {}
    for item in items or []:
        key, sep, text = item.partition('=')
        lo_text, sep2, hi_text = text.partition(':')
        try:
            lo, hi = float(lo_text), float(hi_text)
        except ValueError:
            lo = hi = math.nan
        if not sep or not sep2 or not key.strip() or not (math.isfinite(lo) and math.isfinite(hi)):
            raise ConfigError('--bounds', item, 'KEY=LO:HI with finite numbers, e.g. '
                              'mu_s=0.1:0.6')
        if lo >= hi:
            raise ConfigError('--bounds', item, 'LO < HI')
        out[key.strip()] = (lo, hi)
    return out
