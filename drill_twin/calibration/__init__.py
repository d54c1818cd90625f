"""Calibration: fit the twin's parameters to logged surface data, with 95 % intervals.

A pure core over the model (layer 3, beside estimation): `keys` (what may be fitted, bounds),
`fit` (off bottom: replay of a log's top-drive speed, bounded least squares, covariance,
identifiability), `on_bottom` (the paper's string drilling: the log's statistics, the simulated
method of moments).
The command is `drill_twin.apps.calibrate`; docs/calibration.md.
"""
from drill_twin.calibration.fit import Calibration, Log, calibrate, fitted_params, replay
from drill_twin.calibration.keys import FitKey, fit_keys, fittable, parse_bounds
from drill_twin.calibration.on_bottom import OnBottomLog, calibrate_on_bottom

__all__ = ['Calibration', 'Log', 'calibrate', 'fitted_params', 'replay', 'FitKey', 'fit_keys',
           'fittable', 'parse_bounds', 'OnBottomLog', 'calibrate_on_bottom']
