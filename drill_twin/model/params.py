"""Typed drill-string parameters from YAML, validated once, with derived quantities computed once.

The keys are the paper's symbols (Table 1) plus W0 and nb (NOTES.md). SI units throughout.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

import yaml

from drill_twin.errors import ConfigError

__all__ = ['Params', 'Derived', 'load_params', 'default_config_path', 'parse_overrides',
           'read_yaml', 'yaml_number']

_POSITIVE = 'a finite number > 0'
_CHOICES = {
    'model': ('M1', 'M2'),
    'cutting_scheme': ('characteristic', 'upwind'),
    'M1_stiffness': ('printed', 'series'),
}


@dataclass(frozen=True)
class Derived:
    """Quantities derived from `Params` (computed once, at construction)."""

    J1: float          # polar moment of the drill pipe [m^4]
    J2: float          # polar moment of the BHA [m^4]
    k_pipe: float      # torsional stiffness of the pipe G J1 / L1 [N m/rad]
    k_bha: float       # torsional stiffness of the BHA G J2 / L2 [N m/rad]
    k_series: float    # pipe and BHA in series [N m/rad]
    C: float           # the M1 spring in use (printed C, or k_series) [N m/rad]
    I2: float          # M2 lumped inertia at the bit (1 - alpha) I [kg m^2]
    wave_speed: float  # torsional wave speed sqrt(G / (alpha rho)) [m/s]
    W_contact: float   # weight the wearflats carry when cutting forward, sigma1 a l nb [N]
    d0: float          # nominal depth of cut per blade, (14) [m]
    V0: float          # nominal rate of penetration, (15) [m/s]
    T0: float          # nominal torque on bit, (15) [N m]
    t_n0: float        # nominal time between blades 2 pi / (nb Omega0) [s]
    sector: float      # angle between blades 2 pi / nb [rad]


@dataclass(frozen=True)
class Params:
    """Drill-string, bit, rock and numerics parameters (the keys of `config/paper.yaml`)."""

    model: str
    alpha: float
    N1: int
    N2: int
    cutting_scheme: str
    M1_stiffness: str
    dt: float
    L1: float
    L2: float
    r_po: float
    r_pi: float
    r_co: float
    r_ci: float
    rho: float
    G: float
    M: float
    I: float  # noqa: E741 (the paper's symbol)
    C: float
    nb: int
    a: float
    l: float  # noqa: E741 (the paper's symbol)
    eps1: float
    eps2: float
    sigma1: float
    sigma2: float
    zeta: float
    mu: float
    gamma: float
    c1: float
    c2: float
    c3: float
    Omega0: float
    W0: float
    dOmega0: float
    top_drive_speed_max: float
    W0_max: float
    omega_stick: float
    bounce_W: float
    settle_time: float
    severity_window: float
    derived: Derived = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _validate(self)
        object.__setattr__(self, 'derived', _derive(self))

    @classmethod
    def from_dict(cls, raw: Mapping[str, Any]) -> Params:
        """Build from a mapping of the config keys: all are required, unknown keys are errors."""
        names = [f.name for f in fields(cls) if f.init]
        for key in raw:
            if key not in names:
                raise ConfigError(key, raw[key], 'a key of config/paper.yaml: ' + ', '.join(names))
        missing = [n for n in names if n not in raw]
        if missing:
            raise ConfigError(missing[0], None, 'a value (the key is missing from the config)')
        return cls(**{n: _coerce(n, raw[n], cls.__dataclass_fields__[n].type) for n in names})

    def replace(self, **changes: Any) -> Params:
        """Return a copy with some keys changed (validated again)."""
        return Params.from_dict({**self.as_dict(), **changes})

    def as_dict(self) -> dict[str, Any]:
        """Return the config keys and their values (no derived quantities)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.init}


def _coerce(key: str, value: Any, type_name: str) -> Any:
    if type_name == 'int':
        if isinstance(value, bool) or not isinstance(value, (int, float)) or value != int(value):
            raise ConfigError(key, value, 'an integer')
        return int(value)
    if type_name == 'float':
        value = yaml_number(value)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(key, value, _POSITIVE if key != 'alpha' else 'a number in (0, 1]')
        return float(value)
    if not isinstance(value, str) or value not in _CHOICES[key]:
        raise ConfigError(key, value, ' | '.join(_CHOICES[key]))
    return value


def _validate(p: Params) -> None:
    if not 0.0 < p.alpha <= 1.0:
        raise ConfigError('alpha', p.alpha, 'a number in (0, 1]')
    ints = {'N1': 2, 'N2': 2, 'nb': 1}
    for key, least in ints.items():
        if getattr(p, key) < least:
            raise ConfigError(key, getattr(p, key), f'an integer >= {least}')
    nonneg = {'dOmega0', 'W0', 'omega_stick', 'eps2', 'sigma2', 'mu', 'gamma'}
    for f in fields(p):
        if f.type != 'float':
            continue
        v = getattr(p, f.name)
        if not math.isfinite(v):
            raise ConfigError(f.name, v, 'a finite number')
        if f.name in nonneg:
            if v < 0:
                raise ConfigError(f.name, v, 'a finite number >= 0')
        elif v <= 0:
            raise ConfigError(f.name, v, _POSITIVE)
    if p.r_pi >= p.r_po:
        raise ConfigError('r_pi', p.r_pi, f'< r_po = {p.r_po} m (inner radius below outer)')
    if p.r_ci >= p.r_co:
        raise ConfigError('r_ci', p.r_ci, f'< r_co = {p.r_co} m (inner radius below outer)')
    if p.W0 > p.W0_max:
        raise ConfigError('W0', p.W0, f'<= W0_max = {p.W0_max:g} N')
    if p.Omega0 > p.top_drive_speed_max:
        raise ConfigError('Omega0', p.Omega0,
                          f'<= top_drive_speed_max = {p.top_drive_speed_max:g} rad/s')
    if p.bounce_W >= 1.0:
        raise ConfigError('bounce_W', p.bounce_W, 'a fraction in (0, 1)')
    w_contact = p.sigma1 * p.a * p.l * p.nb
    if p.W0 <= w_contact:
        raise ConfigError('W0', p.W0, f'> sigma1 a l nb = {w_contact:.1f} N: below it the '
                          'wearflats carry all the weight and the bit cannot cut (nominal depth '
                          'of cut d0 <= 0)')


def _derive(p: Params) -> Derived:
    J1 = math.pi / 2 * (p.r_po ** 4 - p.r_pi ** 4)
    J2 = math.pi / 2 * (p.r_co ** 4 - p.r_ci ** 4)
    k_pipe, k_bha = p.G * J1 / p.L1, p.G * J2 / p.L2
    k_series = 1.0 / (1.0 / k_pipe + 1.0 / k_bha)
    w_contact = p.sigma1 * p.a * p.l * p.nb
    d0 = (p.W0 - w_contact) / (p.eps1 * p.a * p.zeta * p.nb)
    t_n0 = 2 * math.pi / (p.nb * p.Omega0)
    T0 = 0.5 * (p.eps1 * d0 + p.mu * p.gamma * p.sigma1 * p.l) * p.a ** 2 * p.nb
    return Derived(
        J1=J1, J2=J2, k_pipe=k_pipe, k_bha=k_bha, k_series=k_series,
        C=p.C if p.M1_stiffness == 'printed' else k_series,
        I2=(1.0 - p.alpha) * p.I, wave_speed=math.sqrt(p.G / (p.alpha * p.rho)),
        W_contact=w_contact, d0=d0, V0=d0 / t_n0, T0=T0, t_n0=t_n0, sector=2 * math.pi / p.nb)


def default_config_path() -> Path:
    """`config/paper.yaml` of the source tree, else of the installed package share directory."""
    candidates = [Path(__file__).resolve().parents[2] / 'config' / 'paper.yaml',
                  Path(sys.prefix) / 'share' / 'drill_twin' / 'config' / 'paper.yaml']
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(Path(get_package_share_directory('drill_twin')) / 'config' / 'paper.yaml')
    except Exception:  # no ament index (plain venv): the other candidates stand
        pass
    for path in candidates:
        if path.is_file():
            return path
    raise ConfigError('config', str(candidates[0]), 'an existing file (no config/paper.yaml found)')


def parse_overrides(items: list[str] | None) -> dict[str, Any]:
    """Parse `KEY=VALUE` strings (values read as YAML scalars: 896.1, 64, M1)."""
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, text = item.partition('=')
        if not sep or not key.strip():
            raise ConfigError('--set', item, 'KEY=VALUE, e.g. --set C=896.1')
        try:
            out[key.strip()] = yaml.safe_load(text)
        except yaml.YAMLError:
            raise ConfigError(key.strip(), text, 'a number or a word') from None
    return out


def yaml_number(value: Any) -> Any:
    """Return `value` as a float if it is a numeric string, else unchanged.

    YAML 1.1 (PyYAML) reads 77.0e9, without a sign in the exponent, as the string '77.0e9'.
    """
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


def read_yaml(path: str | Path, key: str) -> Any:
    """Read a YAML file; a missing, unreadable or malformed file is a ConfigError naming `key`."""
    try:
        return yaml.safe_load(Path(path).read_text())
    except OSError as exc:
        raise ConfigError(key, str(path), f'a readable YAML file ({exc.strerror})') from None
    except yaml.YAMLError as exc:
        raise ConfigError(key, str(path), f'valid YAML ({str(exc).splitlines()[0]})') from None


def load_params(path: str | Path | None = None,
                overrides: Mapping[str, Any] | None = None) -> Params:
    """Read a YAML config (default `config/paper.yaml`), apply overrides, validate.

    Raises
    ------
    ConfigError
        The file is missing or not YAML, a key is unknown or missing, or a value is out of range.
    """
    path = Path(path) if path is not None else default_config_path()
    raw = read_yaml(path, 'config')
    if not isinstance(raw, dict):
        raise ConfigError('config', str(path), 'a YAML mapping of parameter keys')
    return Params.from_dict({**raw, **dict(overrides or {})})
