"""The exceptions of drill_twin: one root, one subclass per layer, each also a natural built-in."""

import sys
from typing import Callable

__all__ = ['DrillTwinError', 'ConfigError', 'ModelError', 'BagError', 'run_command']


class DrillTwinError(Exception):
    """Root of every error drill_twin raises on purpose; the CLI turns it into one line."""


class ConfigError(DrillTwinError, ValueError):
    """A parameter outside its allowed range, an unknown key, or an unreadable config file."""

    def __init__(self, key: str, value: object, allowed: str) -> None:
        self.key, self.value, self.allowed = key, value, allowed
        super().__init__(f'{key}={value!r} is invalid; allowed: {allowed}')


class ModelError(DrillTwinError, ArithmeticError):
    """The simulation cannot go on: a state stopped being finite, or a solve failed."""

    def __init__(self, t: float, signal: str, detail: str) -> None:
        self.t, self.signal = t, signal
        super().__init__(f'simulation stopped at t = {t:.6f} s: {signal} {detail}')


class BagError(DrillTwinError, OSError):
    """A bag that is missing, unreadable, truncated or would be overwritten."""

    def __init__(self, path: object, problem: str) -> None:
        self.path, self.problem = path, problem
        super().__init__(f'{path}: {problem}')


def run_command(prog: str, call: Callable[[], int], interrupted: str = 'interrupted') -> int:
    """Run a command's `call` and return its exit code; our errors become one line on stderr.

    A `DrillTwinError` is ``<prog>: error: <reason>`` and exit code 2; Ctrl-C is
    ``<prog>: <interrupted>`` and 130 (the shell's code for SIGINT). Anything else is a bug and
    keeps its traceback.
    """
    try:
        return call()
    except DrillTwinError as exc:
        print(f'{prog}: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f'{prog}: {interrupted}', file=sys.stderr)
        return 130
