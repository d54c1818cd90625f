"""How a number or a word is checked: the parameter schema's `Spec`, and the one rule for numbers.

`params` declares every parameter with a `Spec`; a number read anywhere else (a drive file, a
study, a schedule, a well) is checked by `check_number`, the same rule on a range of its own.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional

from drill_twin.errors import ConfigError

__all__ = ['Spec', 'check_number', 'yaml_number']


@dataclass(frozen=True)
class Spec:
    """How one parameter is declared: kind, unit, range, when it applies, what it means.

    Attributes
    ----------
    kind : {'float', 'int', 'choice', 'text'}
    unit : str
        SI unit ('-' for none).
    description : str
        One line.
    low, high : float or None
        Range ends (None: unbounded; every float here is bounded).
    low_open, high_open : bool
        Whether the end itself is excluded.
    choices : tuple of str
        The allowed words of a 'choice'.
    live : bool
        Applies at once on a running simulator (the held command); otherwise at the next reset.
    legacy : optional
        For a key added after runs were recorded: the value a mapping without it (the parameters
        a bag carries, an older config) stands for. None: the key is required.
    """

    kind: str
    unit: str
    description: str
    low: Optional[float] = None
    high: Optional[float] = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] = ()
    live: bool = False
    legacy: Any = None

    def allowed(self) -> str:
        """Return the allowed values in words, e.g. 'a number in (0, 1]'."""
        if self.kind == 'choice':
            return ' | '.join(self.choices)
        if self.kind == 'text':
            return 'a text'
        what = 'an integer' if self.kind == 'int' else 'a number'
        unit = '' if self.unit in ('-', '') else ' ' + self.unit
        low = -math.inf if self.low is None else self.low
        high = math.inf if self.high is None else self.high
        if math.isinf(low) and math.isinf(high):
            return f'a finite {what[2:] if what.startswith("a ") else what[3:]}{unit}'
        if math.isinf(high):
            return f'{what} {">" if self.low_open else ">="} {low:g}{unit}'
        if math.isinf(low):
            return f'{what} {"<" if self.high_open else "<="} {high:g}{unit}'
        return (f'{what} in {"(" if self.low_open else "["}{low:g}, {high:g}'
                f'{")" if self.high_open else "]"}{unit}')

    def check(self, key: str, value: Any) -> Any:
        """Return `value` coerced to the kind (int, float or str); ConfigError if refused."""
        if self.kind in ('choice', 'text'):
            if not isinstance(value, str) or (self.kind == 'choice' and value not in self.choices):
                raise ConfigError(key, value, self.allowed())
            return value
        value = yaml_number(value)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(key, value, self.allowed())
        if not math.isfinite(value):
            raise ConfigError(key, value, 'a finite number: ' + self.allowed())
        if self.kind == 'int':
            if value != int(value):
                raise ConfigError(key, value, self.allowed())
            value = int(value)
        else:
            value = float(value)
        low = -math.inf if self.low is None else self.low
        high = math.inf if self.high is None else self.high
        below = value < low or (self.low_open and value == low)
        above = value > high or (self.high_open and value == high)
        if below or above:
            raise ConfigError(key, value, self.allowed())
        return value


def check_number(key: str, value: Any, unit: str = '-', low: float = -math.inf,
                 high: float = math.inf, *, low_open: bool = False, high_open: bool = False,
                 integer: bool = False) -> float | int:
    """Check a number outside the parameter schema (drive, study, schedule files): one rule.

    `value` (a YAML number) as a finite float (or int with `integer`) in the range, by the
    schema's own `Spec.check`; ConfigError naming `key`, the value and the range otherwise.
    """
    spec = Spec('int' if integer else 'float', unit, '', low, high, low_open, high_open)
    return spec.check(key, value)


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
