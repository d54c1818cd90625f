"""The twin as an FMI 2.0 co-simulation FMU (`pythonfmu`), over the declared tables.

Variables: every schema key (`SPECS`) a parameter ``parameters.KEY`` (Real, Integer or String;
start value from the config exported, min/max from the schema; the prefix keeps the parameter W0
apart from the signal W0), ``parameters.start`` (paper | nominal), the surface
inputs of `table.INPUTS` inputs (the speed set-point drives the ideal drive, the motor torque the
inertia drive, W0 both), every `SIGNALS` row an output, each with its unit. The parameters are
checked by `Params.from_dict` when initialisation ends; `do_step` holds the inputs over the step
and advances the `Simulator` (characteristics: exactly n wave steps, so the communication step
must be a whole number n >= 1 of wave steps; the elements: any step). A refusal is one line in
the FMU's log (status fmi2Error) and the step is not taken: `do_step` returns False, which
pythonfmu answers with fmi2Discard. Nothing raises through the FMI boundary (an exception there
makes pythonfmu release its objects twice). A parameter out of range is logged when
initialisation ends (pythonfmu has no failure status there) and refuses every step.

The FMU holds Python source only: at run time it needs a Python 3 process with drill_twin and
its requirements importable (an importer running in the twin's virtual environment, as FMPy
does).
"""
from __future__ import annotations

import ctypes
import math
import tempfile
from pathlib import Path
from typing import Any, Optional
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, FmuBuilder
from pythonfmu.enums import Fmi2Status
from pythonfmu.variables import Integer, Real, String

from drill_twin.adapters.table import INPUTS, OUTPUTS, PARAMETERS, SPEED, TORQUE, WEIGHT
from drill_twin.adapters.table import check_input
from drill_twin.adapters.tags import PARAMETER
from drill_twin.errors import ConfigError, DrillTwinError
from drill_twin.interface.sim_params import SIM_NODE_SPECS
from drill_twin.model.params import Params

__all__ = ['DrillTwinSlave', 'export_fmu', 'keep_globals', 'MODEL_NAME', 'wave_steps']

MODEL_NAME = 'DrillTwin'
#: pythonfmu's native loader (0.7.0, `findClass`) runs the FMU script again in its module's
#: globals at every fmi2Instantiate and then releases that borrowed dict once. Uncompensated, the
#: dict is freed while the module lives: a second instance in one process fails or segfaults and
#: the process aborts at exit (glibc: corrupted double-linked list). So the script takes one
#: reference to its globals each time it runs (`keep_globals`) and never gives it back.
_START = SIM_NODE_SPECS['start'][1]     # paper | nominal, as the sim node declares it
_STEP_TOL = 1e-6                        # [wave steps] a step this close to whole is whole


def keep_globals(namespace: dict) -> None:
    """Take a reference to `namespace` that is never released (see the note above)."""
    ctypes.pythonapi.Py_IncRef(ctypes.py_object(namespace))


def wave_steps(step_size: float, wave_dt: float) -> int:
    """Return `step_size` [s] in whole wave steps of `wave_dt` [s]; ConfigError if it is not."""
    n = step_size / wave_dt
    if not math.isfinite(n) or round(n) < 1 or abs(n - round(n)) > _STEP_TOL:
        near = max(1, round(n)) if math.isfinite(n) else 1
        raise ConfigError('step_size', step_size, f'a whole number of wave steps of {wave_dt:.9g}'
                          f' s (the characteristics exist at grid times only), e.g. '
                          f'{near * wave_dt:.12g} s')
    return int(round(n))


class DrillTwinSlave(Fmi2Slave):
    """The FMU's model (module docstring); an exported FMU subclasses it with its config.

    Class attributes `CONFIG` (the parameter keys and values) and `START` are set by
    `export_fmu`.
    """

    CONFIG: dict[str, Any] = {}
    START: str = 'paper'
    STEP: Optional[float] = None     # [s] the default communication step
    author = 'drill_twin'
    description = 'Drill-string digital twin (M1 / M2 torsion, bit-rock interaction), SI units'

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        if self.STEP:
            self.default_experiment = DefaultExperiment(0.0, 10.0, self.STEP)
        self.values: dict[str, Any] = dict(self.CONFIG)
        self.values['start'] = self.START
        p = Params.from_dict(self.CONFIG)
        for i in INPUTS:
            self.values[i.name] = float(i.start(p, self.START))
        self.outputs = {s.name: 0.0 for s in OUTPUTS}
        self.sim = None
        self.failed = ''
        self._units: dict[str, str] = {}
        self._ranges: dict[str, tuple[float, float]] = {}
        for key, spec in PARAMETERS.items():
            kind = {'float': Real, 'int': Integer}.get(spec.kind, String)
            self._register(kind, key, spec.description, Fmi2Causality.parameter, spec.unit)
            if spec.kind in ('float', 'int'):
                self._ranges[PARAMETER + key] = (spec.low, spec.high)
        self._register(String, 'start', _START.description, Fmi2Causality.parameter, '')
        for i in INPUTS:
            self._register(Real, i.name, i.description, Fmi2Causality.input, i.unit)
            self._ranges[i.name] = i.bounds(p)
        for s in OUTPUTS:
            self.register_variable(Real(s.name, causality=Fmi2Causality.output,
                                        description=s.description,
                                        getter=self._output_getter(s.name)))
            self._units[s.name] = s.unit

    def _register(self, kind, name: str, description: str, causality, unit: str) -> None:
        parameter = causality == Fmi2Causality.parameter
        variability = Fmi2Variability.fixed if parameter else None
        self.register_variable(kind(PARAMETER + name if parameter else name,
                                    causality=causality, variability=variability,
                                    description=description,
                                    getter=lambda: self.values[name],
                                    setter=lambda v: self.values.__setitem__(name, v)))
        self._units[PARAMETER + name if parameter else name] = unit

    def _output_getter(self, name: str):
        return lambda: self.outputs[name]

    # -- the model description: units and ranges from the tables --------------------------------
    def to_xml(self, model_options: dict = dict()) -> Element:
        """Return pythonfmu's model description with unit, min and max on each variable."""
        root = super().to_xml(model_options)
        units = sorted({u for u in self._units.values() if u and u != '-'})
        defs = Element('UnitDefinitions')
        for unit in units:
            SubElement(defs, 'Unit', name=unit)
        root.insert(list(root).index(root.find('CoSimulation')) + 1, defs)
        for var in root.find('ModelVariables'):
            name, typed = var.get('name'), var[0]
            unit = self._units.get(name, '')
            if unit and unit != '-' and typed.tag == 'Real':
                typed.set('unit', unit)
            if name in self._ranges:
                low, high = self._ranges[name]
                fmt = (lambda x: str(int(x))) if typed.tag == 'Integer' else \
                    (lambda x: f'{x:.16g}')
                typed.set('min', fmt(low))
                typed.set('max', fmt(high))
        return root

    # -- FMI ------------------------------------------------------------------------------------
    def exit_initialization_mode(self) -> None:
        """Build the simulator from the parameters (a refusal: one log line, then fmi2Error)."""
        from drill_twin.model.simulator import Simulator
        try:
            p = Params.from_dict({k: self.values[k] for k in PARAMETERS})
            start = _START.check('start', self.values['start'])
            self.sim = Simulator(p, start)
        except DrillTwinError as exc:
            self._fail(str(exc))
            return
        self._copy_outputs()

    def do_step(self, current_time: float, step_size: float) -> bool:
        """Hold the inputs over [current_time, current_time + step_size] and advance."""
        if self.sim is None:
            self._fail(self.failed or 'the model was not initialised (see the log)')
            return False
        sim = self.sim
        try:
            if not (math.isfinite(step_size) and step_size > 0.0):
                raise ConfigError('step_size', step_size, 'a finite time > 0 s')
            n = wave_steps(step_size, sim.max_step) if sim.fixed_step else 0
            speed, weight = (check_input(k, self.values[k], sim.params) for k in (SPEED, WEIGHT))
            sim.set_command(top_drive_speed=speed, W0=weight)
            if sim.params.top_drive == 'inertia':
                sim.set_motor_torque(check_input(TORQUE, self.values[TORQUE], sim.params))
            sim.step_grid(n) if n else sim.step(step_size)
        except DrillTwinError as exc:
            self._fail(str(exc))
            return False
        self._copy_outputs()
        return True

    def _copy_outputs(self) -> None:
        state = self.sim.state()
        for name in self.outputs:
            self.outputs[name] = float(getattr(state, name))

    def _fail(self, reason: str) -> None:
        self.failed = reason
        self.log(f'drill_twin: error: {reason}', Fmi2Status.error)


_SCRIPT = '''"""drill_twin as an FMU, written by `drill-twin fmu` (the model: drill_twin itself)."""
from drill_twin.adapters.fmu import DrillTwinSlave, keep_globals

keep_globals(globals())   # pythonfmu releases this dict once per instance (adapters/fmu.py)


class {name}(DrillTwinSlave):
    """The twin with the parameters of {source}."""

    CONFIG = {config!r}
    START = {start!r}
    STEP = {step!r}
'''


def export_fmu(params: Params, out: str | Path, start: str = 'paper',
               source: str = 'the config', step_size: float = 0.01) -> tuple[Path, float]:
    """Write the co-simulation FMU of `params` to `out` (a .fmu file); (path, default step).

    The DefaultExperiment's step is `step_size` [s] moved to the nearest whole number of wave
    steps (characteristics), 10 s long.
    """
    from drill_twin.model.simulator import Simulator
    sim = Simulator(params, start)
    if not (math.isfinite(step_size) and step_size > 0.0):
        raise ConfigError('--step', step_size, 'a communication step > 0 s')
    step = max(1, round(step_size / sim.max_step)) * sim.max_step if sim.fixed_step else step_size
    out = Path(out)
    _START.check('start', start)
    if out.suffix != '.fmu':
        raise ConfigError('--out', str(out), 'a file name ending in .fmu')
    if out.is_dir():
        raise ConfigError('--out', str(out), 'a file (this is a directory)')
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError('--out', str(out), f'a writable place ({exc.strerror})') from None
    config = params.as_dict()
    with tempfile.TemporaryDirectory(prefix='drill_twin_fmu_') as tmp:
        script = Path(tmp) / 'drill_twin_fmu.py'
        script.write_text(_SCRIPT.format(name=MODEL_NAME, config=config, start=start,
                                         step=step, source=source))
        built = FmuBuilder.build_FMU(script, dest=tmp)
        try:
            Path(built).replace(out)
        except OSError:   # another file system: copy
            out.write_bytes(Path(built).read_bytes())
    return out, step
