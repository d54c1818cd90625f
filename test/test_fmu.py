"""The FMU export, run by an independent importer (FMPy): the same numbers as the batch run."""
import fmpy
import numpy as np
import pytest
from ctypes import byref

from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.logging import addLoggerProxy

from drill_twin.adapters import fmu as fmu_adapter
from drill_twin.adapters.table import INPUTS, OUTPUTS, SPEED, TORQUE, WEIGHT
from drill_twin.model.params import SPECS, load_params
from drill_twin.model.signals import SIGNALS, Signal
from drill_twin.model.simulator import Simulator
from drill_twin.pipeline.batch import run_batch

STEPS = 10   # wave steps per communication step


@pytest.fixture(scope='module')
def exported(tmp_path_factory):
    params = load_params()
    path, step = fmu_adapter.export_fmu(params, tmp_path_factory.mktemp('fmu') / 'twin.fmu',
                                        step_size=0.01)
    return params, path, step


def _close(a, b, name, rel=1e-12):
    scale = max(1.0, float(np.max(np.abs(b))))
    np.testing.assert_allclose(a, b, rtol=rel, atol=rel * scale, err_msg=name)


def test_the_model_description_derives_from_the_tables(exported):
    params, path, step = exported
    md = fmpy.read_model_description(str(path), validate=True)   # FMI 2.0 schema and rules
    assert md.fmiVersion == '2.0' and md.coSimulation is not None
    by_name = {v.name: v for v in md.modelVariables}
    outputs = [v for v in md.modelVariables if v.causality == 'output']
    assert [v.name for v in outputs] == [s.name for s in SIGNALS]
    for s in SIGNALS:
        assert by_name[s.name].unit == (None if s.unit == '-' else s.unit)
        assert by_name[s.name].description == s.description
    assert [v.name for v in md.modelVariables if v.causality == 'input'] == \
        [i.name for i in INPUTS]
    alpha = by_name['parameters.alpha']
    assert (float(alpha.min), float(alpha.max)) == (SPECS['alpha'].low, SPECS['alpha'].high)
    assert float(alpha.start) == params.alpha
    assert by_name['parameters.model'].start == params.model
    assert int(by_name['parameters.N1'].start) == params.N1
    assert {v.name for v in md.modelVariables if v.causality == 'parameter'} == \
        {f'parameters.{k}' for k in SPECS} | {'parameters.start'}
    # the default experiment's step: whole wave steps (10 of 0.9946 ms at the paper grid)
    assert float(md.defaultExperiment.stepSize) == pytest.approx(STEPS * Simulator(
        params).max_step, rel=1e-12)


def test_a_new_signal_appears_in_the_fmu(monkeypatch):
    """By construction: the FMU's outputs are the table's rows, whatever they are."""
    assert fmu_adapter.OUTPUTS is SIGNALS and OUTPUTS is SIGNALS
    extra = SIGNALS + (Signal('bit_power', 'W', 'an output added to the table'),)
    monkeypatch.setattr(fmu_adapter, 'OUTPUTS', extra)
    slave = fmu_adapter.DrillTwinSlave.__new__(type('Probe', (fmu_adapter.DrillTwinSlave,), {
        'CONFIG': load_params().as_dict()}))
    slave.__init__(instance_name='probe')
    xml = slave.to_xml()
    out = [v for v in xml.find('ModelVariables') if v.get('causality') == 'output']
    assert [v.get('name') for v in out][-1] == 'bit_power'
    assert out[-1][0].get('unit') == 'W'


def test_ten_seconds_through_fmpy_match_the_batch_run(exported):
    params, path, step = exported
    names = [s.name for s in SIGNALS]
    res = fmpy.simulate_fmu(str(path), stop_time=10.0, output_interval=step, output=names)
    batch = run_batch(params, 10.0, 'paper', sample_period=step).trajectory
    n = len(batch.t)
    assert n == 1005 and res['time'][n] == pytest.approx(n * step, rel=1e-12)
    for name in names:                              # FMPy's row 0 is the state at t = 0
        _close(res[name][1:n + 1], batch[name], name)
    assert np.ptp(res['omega']) > 1.0                # stick-slip: the bit's speed varies


def test_a_set_point_step_through_fmpy(exported):
    params, path, step = exported
    high = 1.5 * params.Omega0
    t_step = 300.5 * step        # FMPy splits that interval there: two steps of 5 wave steps
    rows = [(0.0, params.Omega0), (t_step, params.Omega0), (t_step, high), (10.0, high)]
    u = np.array([(t, v, params.W0, 0.0) for t, v in rows],
                 dtype=[('time', np.float64), (SPEED, np.float64), (WEIGHT, np.float64),
                        (TORQUE, np.float64)])
    res = fmpy.simulate_fmu(str(path), stop_time=5.0, output_interval=step, input=u,
                            output=['theta_dot', 'omega', 'T'])
    sim, flat = Simulator(params), Simulator(params)
    omega, omega_flat, speed = [], [], []
    for t0, t1 in zip(res['time'][:-1], res['time'][1:]):   # the steps FMPy took
        n = int(round((t1 - t0) / sim.max_step))
        if n == 0:
            continue                                         # FMPy repeats its last row
        if t0 >= t_step:
            sim.set_command(top_drive_speed=high)
        speed.append(high if t0 >= t_step else params.Omega0)
        omega.append(sim.step_grid(n).omega)
        omega_flat.append(flat.step_grid(n).omega)
    got = res[1:len(omega) + 1]
    # the ideal drive imposes the speed (to round-off: the kernel integrates theta)
    np.testing.assert_allclose(got['theta_dot'], speed, rtol=1e-12)
    assert speed.count(high) > 200 and speed.count(params.Omega0) > 300
    # FMPy interpolates the input between its rows: the held speed may differ from `high` in the
    # last bit, and stick-slip amplifies that to ~1e-10 rad/s within seconds; still round-off
    _close(got['omega'], np.array(omega), 'omega', rel=1e-8)
    # and the bit responds: 1 s after the step it turns otherwise than without the step
    after = got['time'] > t_step + 1.0
    assert np.max(np.abs(got['omega'][after] - np.array(omega_flat)[after])) > 0.5


def _slave(path, tmp):
    md = fmpy.read_model_description(str(path))
    unzipped = fmpy.extract(str(path), unzipdir=str(tmp / 'unzipped'))
    messages = []

    def logger(env, instance, status, category, message):
        messages.append((status, message.decode()))

    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, instanceName='t',
                      modelIdentifier=md.coSimulation.modelIdentifier)
    callbacks = fmpy.fmi2.fmi2CallbackFunctions()
    callbacks.logger = fmpy.fmi2.fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmpy.fmi2.fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
    callbacks.freeMemory = fmpy.fmi2.fmi2CallbackFreeMemoryTYPE(fmpy.free)
    addLoggerProxy(byref(callbacks))   # FMPy's own formatting of the FMU's messages
    slave.instantiate(callbacks=callbacks, loggingOn=True)
    slave.keep = callbacks             # alive as long as the instance
    refs = {v.name: v.valueReference for v in md.modelVariables}
    return slave, refs, messages


def test_bad_input_is_one_line_and_an_error_status(exported, tmp_path):
    params, path, step = exported
    slave, refs, messages = _slave(path, tmp_path)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    with pytest.raises(FMICallException) as err:      # 5 ms is no whole wave step
        slave.doStep(0.0, 0.005)
    # pythonfmu answers a step that do_step refuses with fmi2Discard: not taken, the state kept
    assert err.value.status == 2
    slave.setReal([refs['W0_setpoint']], [-1.0])                  # below 0 N
    with pytest.raises(FMICallException):
        slave.doStep(0.0, step)
    slave.setReal([refs['W0_setpoint']], [params.W0])
    slave.doStep(0.0, step)                                       # and it goes on
    assert slave.getReal([refs['t']])[0] == pytest.approx(step, rel=1e-12)
    slave.terminate()
    slave.freeInstance()
    slave.freeLibrary()
    errors = [m for s, m in messages if s == 3]   # logged as fmi2Error
    assert len(errors) == 2 and all('\n' not in m for m in errors)
    assert 'step_size=0.005 is invalid' in errors[0] and 'whole number of wave steps' in errors[0]
    assert "W0=-1.0 is invalid; allowed: a number in [0," in errors[1]


def test_a_parameter_out_of_range_is_refused(exported, tmp_path):
    params, path, step = exported
    slave, refs, messages = _slave(path, tmp_path)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.setReal([refs['parameters.alpha']], [5.0])
    slave.exitInitializationMode()     # pythonfmu has no failure status here: the log says it
    with pytest.raises(FMICallException) as err:
        slave.doStep(0.0, step)        # and no step is taken
    assert err.value.status == 2
    slave.freeInstance()
    slave.freeLibrary()
    reason = 'drill_twin: error: alpha=5.0 is invalid; allowed: a number in [0.01, 1]'
    assert [m for s, m in messages if s == 3] == [reason, reason]
