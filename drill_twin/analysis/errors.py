"""The analysis layer's exception: bad input arrays or arguments, as a `ValueError`."""
from __future__ import annotations

from drill_twin.errors import DrillTwinError

__all__ = ['AnalysisError']


class AnalysisError(DrillTwinError, ValueError):
    """An unusable analysis input: wrong shape or length, non-uniform time, NaN, value out of range.

    Parameters
    ----------
    argument : str
        Name of the offending argument or signal (``'t'``, ``'omega'``, ``'window'``).
    problem : str
        What is wrong with it, in words (the message reads ``'<argument>: <problem>'``).
    """

    def __init__(self, argument: str, problem: str) -> None:
        self.argument, self.problem = argument, problem
        super().__init__(f'{argument}: {problem}')
