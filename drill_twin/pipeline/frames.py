"""Runs as pandas tables: a `Trajectory` as a DataFrame with its units (the public API's)."""
from __future__ import annotations

from typing import TYPE_CHECKING

from drill_twin.model.signals import COLUMNS, UNITS

if TYPE_CHECKING:
    import pandas as pd

    from drill_twin.model.simulator import Trajectory

__all__ = ['to_dataframe']


def to_dataframe(trajectory: Trajectory) -> pd.DataFrame:
    """Return the trajectory as a DataFrame indexed by time ``t`` [s], one column per signal.

    Column names are the signal names of `drill_twin.model.signals.SIGNALS` (SI units);
    ``df.attrs['units']`` maps each column to its unit and ``df.attrs['params']`` holds the run's
    parameters (`Params.as_dict`), ``df.attrs['start']`` its start.
    """
    import pandas as pd

    names = [name for name in COLUMNS if name != 't']
    frame = pd.DataFrame({name: trajectory[name] for name in names},
                         index=pd.Index(trajectory.t, name='t'))
    frame.attrs['units'] = {name: UNITS[name] for name in COLUMNS}
    frame.attrs['params'] = trajectory.params.as_dict()
    frame.attrs['start'] = trajectory.start
    return frame
