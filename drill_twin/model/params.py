"""Typed drill-string parameters, declared once: type, unit, range, live or structural, description.

Each field of `Params` carries its `Spec` (dataclass field metadata). Everything else derives from
it: validation of YAML configs and ``--set`` overrides (`Params.from_dict`), the ROS parameter
descriptors of the sim node, the live/structural key lists (`LIVE_KEYS`, `STRUCTURAL_KEYS`), the
``--set`` help (`describe_keys`) and the README's parameter table. The surface-command limits are
declared here too (`check_command`). A value is accepted or refused with the same reason
everywhere. Rules that join two fields (an inner radius below the outer one, W0 above the weight
the wearflats carry) are in `_cross_check`.

The keys are the paper's symbols (Table 1) plus W0 and nb (NOTES.md). SI units throughout.
"""
from __future__ import annotations

import math
import sys
from fractions import Fraction
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping, Optional

import yaml

from drill_twin.errors import ConfigError
from drill_twin.model.spec import Spec, check_number, yaml_number
from drill_twin.model.well import Well, parse_well

__all__ = ['Spec', 'Params', 'Derived', 'Command', 'SPECS', 'LIVE_KEYS', 'STRUCTURAL_KEYS',
           'check_command', 'describe_keys', 'load_params', 'default_config_path',
           'parse_overrides', 'read_yaml', 'yaml_number', 'common_divisor', 'check_number',
           'check_as']


def check_as(name: str, key: str, value: Any) -> Any:
    """`value` checked by the schema's rule for parameter `name` (reported as `key`).

    For the same quantity in another file: a drive file's J_TD and motor limits, say.
    """
    return SPECS[name].check(key, value)


def _num(unit: str, description: str, low: float, high: float, *, low_open: bool = False,
         high_open: bool = False, live: bool = False, legacy: Any = None) -> Any:
    return field(metadata={'spec': Spec('float', unit, description, low, high, low_open,
                                        high_open, live=live, legacy=legacy)})


def _int(unit: str, description: str, low: int, high: int, *, legacy: Any = None) -> Any:
    return field(metadata={'spec': Spec('int', unit, description, low, high, legacy=legacy)})


def _word(description: str, *choices: str, legacy: Any = None) -> Any:
    return field(metadata={'spec': Spec('choice', '', description, choices=choices,
                                        legacy=legacy)})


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
    """Drill-string, bit, rock and numerics parameters (the keys of `config/paper.yaml`).

    Ranges bound every value to what is physical and what a run can afford (N1, N2, dt): a value
    outside them is refused before anything runs.
    """

    # model and numerics
    model: str = _word('M1 (2-DOF: spring C + inertia I) | M2 (torsional wave equation)',
                       'M1', 'M2')
    alpha: float = _num('-', 'M2 wave-speed parameter; the bit carries I2 = (1 - alpha) I',
                        0.01, 1.0)
    N1: int = _int('-', 'M2 torsional finite elements over pipe + BHA', 2, 4096)
    N2: int = _int('-', 'nodes of the depth-of-cut grid over one blade sector', 2, 4096)
    cutting_scheme: str = _word('depth of cut: characteristic (exact transport) | upwind '
                                '(first order)', 'characteristic', 'upwind')
    M1_stiffness: str = _word('M1 spring: printed (C of Table 1) | series (pipe + BHA, the '
                              'alpha -> 0 limit of M2)', 'printed', 'series')
    dt: float = _num('s', 'largest physics step', 1e-6, 1e-2)
    # (legacy: runs recorded before these keys existed were stepped by the elements)
    torsion_scheme: str = _word('M2 torsion: characteristics (exact delay lines of the wave '
                                'equation, wave_dt) | elements (lumped finite elements, N1, dt) '
                                '| well (a well: on its grid; chosen with a well)', 'well',
                                'characteristics', 'elements', legacy='elements')
    wave_dt: float = _num('s', 'M2 characteristics: largest wave step dt = dx / c (the cell dx is '
                          'the largest dividing both L1 and L2)', 1e-6, 1e-2, legacy=1e-3)
    bit_substeps: int = _int('-', 'M2 characteristics: implicit bit steps per wave step', 1, 64,
                             legacy=1)
    # structure (Table 1)
    L1: float = _num('m', 'drill-pipe length', 1.0, 2e4)
    L2: float = _num('m', 'BHA length', 1.0, 5e3)
    r_po: float = _num('m', 'drill-pipe outer radius', 1e-3, 1.0)
    r_pi: float = _num('m', 'drill-pipe inner radius', 0.0, 1.0)
    r_co: float = _num('m', 'collar (BHA) outer radius', 1e-3, 1.0)
    r_ci: float = _num('m', 'collar (BHA) inner radius', 0.0, 1.0)
    rho: float = _num('kg/m^3', 'density', 100.0, 3e4)
    G: float = _num('Pa', 'shear modulus', 1e8, 1e12)
    M: float = _num('kg', 'lumped axial mass (the BHA)', 1.0, 1e7)
    I: float = _num('kg m^2', 'M1 lumped inertia; M2 puts (1 - alpha) I at the bit',  # noqa: E741
                    1e-12, 1e6)
    C: float = _num('N m/rad', 'M1 torsional spring as printed (see M1_stiffness)', 1.0, 1e8)
    # bit and rock (Table 1; nb from NOTES.md)
    nb: int = _int('-', 'number of blades', 1, 16)
    a: float = _num('m', 'bit radius', 0.01, 1.0)
    l: float = _num('m', 'wearflat length', 1e-6, 0.1)  # noqa: E741 (the paper's symbol)
    eps1: float = _num('Pa', 'rock intrinsic specific energy', 1e6, 1e11)
    eps2: float = _num('Pa', 'listed in Table 1, used by no equation of the paper', 0.0, 1e11)
    sigma1: float = _num('Pa', 'contact strength, forward rotation', 1e6, 1e11)
    sigma2: float = _num('Pa', 'contact strength, backward rotation', 0.0, 1e11)
    zeta: float = _num('-', 'cutter inclination coefficient', 0.01, 10.0)
    mu: float = _num('-', 'friction coefficient', 0.0, 5.0)
    gamma: float = _num('-', 'bit geometry parameter', 0.0, 10.0)
    c1: float = _num('m/s', 'regularisation of the wearflat contact in axial speed', 1e-9, 1.0)
    c2: float = _num('rad/s', 'regularisation of friction and contact strength in bit speed',
                     1e-6, 10.0)
    c3: float = _num('rad/s', 'regularisation of the cutting energy in bit speed', 1e-6, 10.0)
    # operation
    Omega0: float = _num('rad/s', 'top-drive speed: nominal, and held while no command arrives',
                         0.01, 100.0, live=True)
    W0: float = _num('N', 'weight on bit: nominal (must exceed sigma1 a l nb to cut), and held '
                     'while no command arrives', 0.0, 1e7, low_open=True, live=True)
    dOmega0: float = _num('-', 'initial speed excess of (18), (19) as a fraction of Omega0',
                          0.0, 10.0)
    top_drive_speed_max: float = _num('rad/s', 'speed commands beyond +-this are refused',
                                      0.1, 100.0)
    W0_max: float = _num('N', 'weight-on-bit commands above this are refused', 1e3, 1e7)
    # the top drive (legacy: runs recorded before these keys existed had the ideal drive)
    top_drive: str = _word('top drive: ideal (the speed is imposed, Theta = Omega0 t: the paper) | '
                           'inertia (J_TD driven by a motor torque, J_TD omega_TD\' = tau_m - '
                           'tau_s)', 'ideal', 'inertia', legacy='ideal')
    J_TD: float = _num('kg m^2', 'top-drive inertia (inertia drive)', 1.0, 1e6, legacy=2900.0)
    tau_min: float = _num('N m', 'motor torque lower limit (inertia drive; 0 for a drive that '
                          'cannot brake)', -1e7, 1e7, legacy=-60e3)
    tau_max: float = _num('N m', 'motor torque upper limit (inertia drive)', -1e7, 1e7,
                          legacy=60e3)
    # regimes and metrics
    omega_stick: float = _num('rad/s', 'stuck while |omega| <= this; backward below -this',
                              0.0, 10.0)
    bounce_W: float = _num('-', 'bit bounce (off bottom) while W < bounce_W * W0', 0.0, 1.0,
                           high_open=True)
    settle_time: float = _num('s', 'metrics use t > settle_time (or the second half of '
                              'shorter runs)', 0.0, 1e6)
    severity_window: float = _num('s', 'sliding window of the stick-slip severity', 0.1, 1e4)
    #: the real well (`model.well`; None: the paper's two-section string of L1, L2 and the radii)
    well: Optional[Well] = field(default=None, compare=False)
    derived: Derived = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.init and f.name in SPECS:
                object.__setattr__(self, f.name, SPECS[f.name].check(f.name, getattr(self, f.name)))
        if self.well is not None and not isinstance(self.well, Well):
            object.__setattr__(self, 'well', parse_well(self.well))
        _cross_check(self)
        object.__setattr__(self, 'derived', _derive(self))

    @classmethod
    def from_dict(cls, raw: Mapping[str, Any]) -> Params:
        """Build from a mapping of the config keys: all are required, unknown keys are errors.

        Keys with a `Spec.legacy` value (added after runs were recorded) may be missing: they
        take that value, the one those runs were made with.
        """
        raw = _merge_well(raw)
        for key in raw:
            if key not in SPECS and key != 'well':
                raise ConfigError(key, raw[key], 'a key of config/paper.yaml: ' + ', '.join(SPECS))
        missing = [n for n in SPECS if n not in raw and SPECS[n].legacy is None]
        if missing:
            raise ConfigError(missing[0], None, 'a value (the key is missing from the config)')
        well = raw.get('well')
        return cls(**{n: raw[n] if n in raw else SPECS[n].legacy for n in SPECS},
                   well=None if well is None else parse_well(well))

    def replace(self, **changes: Any) -> Params:
        """Return a copy with some keys changed (validated again)."""
        return Params.from_dict({**self.as_dict(), **changes})

    def as_dict(self) -> dict[str, Any]:
        """Return the config keys and their values (no derived quantities; 'well' if given)."""
        out = {name: getattr(self, name) for name in SPECS}
        if self.well is not None:
            out['well'] = dict(self.well.raw)
        return out


#: key -> Spec, in the order of `Params` (the `well` mapping has its own checks: `model.well`).
SPECS: dict[str, Spec] = {f.name: f.metadata['spec'] for f in fields(Params)
                          if f.init and 'spec' in f.metadata}
LIVE_KEYS: tuple[str, ...] = tuple(k for k, s in SPECS.items() if s.live)
STRUCTURAL_KEYS: tuple[str, ...] = tuple(k for k, s in SPECS.items() if not s.live)


@dataclass(frozen=True)
class Command:
    """What the surface commands: top-drive speed [rad/s] and weight on bit [N]."""

    top_drive_speed: float
    W0: float


def check_command(p: Params, top_drive_speed: float, W0: float) -> Command:
    """Validate a surface command against the limits of `p`; raise ConfigError if it is refused.

    The speed must be finite with |speed| <= top_drive_speed_max [rad/s]; the weight on bit finite
    in [0, W0_max] [N]. Unlike the nominal W0 of `Params`, a commanded weight may lie below
    sigma1 a l nb: the bit then just does not cut (it is lifted off bottom with W0 = 0).
    """
    limit, w_limit = p.top_drive_speed_max, p.W0_max
    speed = Spec('float', 'rad/s', '', -limit, limit).check('top_drive_speed', top_drive_speed)
    weight = Spec('float', 'N', '', 0.0, w_limit).check('W0', W0)
    return Command(speed, weight)


def describe_keys() -> str:
    """One line per key: name, allowed values, live or at reset, description (``--set`` help)."""
    return '\n'.join(f'{k}: {s.allowed()}{" (live)" if s.live else ""}; {s.description}'
                     for k, s in SPECS.items())


def _cross_check(p: Params) -> None:
    """Check the rules that join fields."""
    if p.r_pi >= p.r_po:
        raise ConfigError('r_pi', p.r_pi, f'< r_po = {p.r_po} m (inner radius below outer)')
    if p.r_ci >= p.r_co:
        raise ConfigError('r_ci', p.r_ci, f'< r_co = {p.r_co} m (inner radius below outer)')
    if p.W0 > p.W0_max:
        raise ConfigError('W0', p.W0, f'<= W0_max = {p.W0_max:g} N')
    if p.tau_max <= p.tau_min:
        raise ConfigError('tau_max', p.tau_max, f'> tau_min = {p.tau_min:g} N m')
    if p.Omega0 > p.top_drive_speed_max:
        raise ConfigError('Omega0', p.Omega0,
                          f'<= top_drive_speed_max = {p.top_drive_speed_max:g} rad/s')
    if p.well is not None and p.model != 'M2':
        raise ConfigError('model', p.model, 'M2 with a well: (the wave equation carries it)')
    if p.well is not None and p.torsion_scheme == 'elements' and p.N1 < len(p.well.sections):
        raise ConfigError('N1', p.N1, f'>= {len(p.well.sections)} with torsion_scheme: elements '
                          'and a well: (an element per section)')
    if p.model == 'M2' and p.torsion_scheme == 'characteristics' and p.well is None:
        common_divisor(p.L1, p.L2)   # ConfigError unless a cell can divide both sections
    w_contact = p.sigma1 * p.a * p.l * p.nb
    if p.W0 <= w_contact:
        raise ConfigError('W0', p.W0, f'> sigma1 a l nb = {w_contact:.1f} N: below it the '
                          'wearflats carry all the weight and the bit cannot cut (nominal depth '
                          'of cut d0 <= 0)')


_MAX_DENOMINATOR = 10_000  # L1 / L2 must be a ratio of integers below this (a common divisor)


def common_divisor(L1: float, L2: float) -> float:
    """Return the largest g with L1 / g and L2 / g integers (ConfigError if there is none).

    The integers must lie below _MAX_DENOMINATOR.
    """
    ratio = Fraction(L1 / L2).limit_denominator(_MAX_DENOMINATOR)
    if abs(float(ratio) - L1 / L2) > 1e-12 * (L1 / L2):
        raise ConfigError('L1', L1, f'a length commensurate with L2 = {L2:g} m (L1 / L2 a ratio of '
                          f'integers below {_MAX_DENOMINATOR}): the characteristic grid needs a '
                          'cell dx dividing both sections')
    return L2 / ratio.denominator


def _merge_well(raw: Mapping[str, Any]) -> dict[str, Any]:
    """Fold dotted ``well.KEY=VALUE`` overrides (``--set well.mu_s=0.2``) into the `well` mapping.

    ``well.drive.Kp`` reaches a nested key; ``well.sections.0.length`` a section's.
    """
    dotted = {k: v for k, v in raw.items() if isinstance(k, str) and k.startswith('well.')}
    if not dotted:
        return dict(raw)
    out = {k: v for k, v in raw.items() if k not in dotted}
    if not isinstance(out.get('well'), Mapping):
        raise ConfigError(next(iter(dotted)), next(iter(dotted.values())),
                          'a key of a config with a well: mapping')
    well = _deep_copy(out['well'])
    for key, value in dotted.items():
        path = key.split('.')[1:]
        node: Any = well
        for part in path[:-1]:
            if isinstance(node, list) and part.isdigit() and int(part) < len(node):
                node = node[int(part)]
            elif isinstance(node, dict) and isinstance(node.get(part), (dict, list)):
                node = node[part]
            else:
                raise ConfigError(key, value, 'a key of the well: mapping')
        last = path[-1]
        if isinstance(node, list) and last.isdigit() and int(last) < len(node):
            node[int(last)] = value
        elif isinstance(node, dict):
            node[last] = value
        else:
            raise ConfigError(key, value, 'a key of the well: mapping')
    out['well'] = well
    return out


def _deep_copy(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {k: _deep_copy(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_deep_copy(v) for v in value]
    return value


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


class _UniqueKeyLoader(yaml.SafeLoader):
    """A SafeLoader that refuses a mapping with the same key twice (YAML says keys are unique)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f'duplicate key {key!r} (line {key_node.start_mark.line + 1})',
                    key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep)


def read_yaml(path: str | Path, key: str) -> Any:
    """Read a YAML file; ConfigError naming `key` if it cannot be used.

    That is a missing, unreadable, non-UTF-8 or malformed file, or one with a key given twice.
    """
    try:
        text = Path(path).read_bytes().decode('utf-8')
    except OSError as exc:
        raise ConfigError(key, str(path), f'a readable YAML file ({exc.strerror})') from None
    except UnicodeDecodeError as exc:
        raise ConfigError(key, str(path), f'a UTF-8 text file (byte {exc.start} is not '
                          'UTF-8: is it a binary file?)') from None
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)
    except yaml.YAMLError as exc:
        raise ConfigError(key, str(path), f'valid YAML ({str(exc).splitlines()[0]}'
                          f'{_where(exc)})') from None


def _where(exc: yaml.YAMLError) -> str:
    mark = getattr(exc, 'problem_mark', None)
    problem = getattr(exc, 'problem', None)
    if problem and mark is not None:
        return f': {problem} at line {mark.line + 1}'
    return ''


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
