"""drill_twin: a ROS 2 digital twin of an oil-well drill-string (models M1 and M2).

The public Python API, stable (`__all__`; docs/api.md), loaded on first use so that ``import
drill_twin`` stays light::

    import drill_twin as dt
    params = dt.load_params(overrides={'W0': 150e3})        # config/paper.yaml, one key changed
    result = dt.run_batch(params, 60.0)                      # 60 s from the paper's start
    frame = dt.to_dataframe(result.trajectory)               # pandas, indexed by t [s]
    print(result.metrics.stick_fraction, frame['omega'].max())

Everything is SI. The commands (``drill-twin ...``) and the ROS 2 nodes use the same functions.
"""
from importlib import import_module

__version__ = '0.1.0'

#: public name -> the module that defines it
_HOME = {
    'Params': 'drill_twin.model.params',
    'load_params': 'drill_twin.model.params',
    'SIGNALS': 'drill_twin.model.signals',
    'Simulator': 'drill_twin.model.simulator',
    'Trajectory': 'drill_twin.model.simulator',
    'natural_frequencies': 'drill_twin.model.modal',
    'ControlledRun': 'drill_twin.model.top_drive',
    'LAWS': 'drill_twin.control.laws',
    'drive_law_from_dict': 'drill_twin.control.laws',
    'summarize_run': 'drill_twin.analysis.metrics',
    'run_batch': 'drill_twin.pipeline.batch',
    'BatchResult': 'drill_twin.pipeline.batch',
    'to_dataframe': 'drill_twin.pipeline.frames',
    'DrillTwinError': 'drill_twin.errors',
    'ConfigError': 'drill_twin.errors',
    'ModelError': 'drill_twin.errors',
}
__all__ = sorted(_HOME)


def __getattr__(name: str):
    """Import a public name on first use (PEP 562)."""
    if name not in _HOME:
        raise AttributeError(f'module drill_twin has no attribute {name!r}')
    value = getattr(import_module(_HOME[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    """List the public API beside the module's own names."""
    return sorted({*globals(), *__all__})
