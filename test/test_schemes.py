"""The torsion-scheme interface (model/schemes): every scheme honours the contract of `base`."""
import math
from dataclasses import fields

import numpy as np
import pytest

from drill_twin.model.params import SPECS, Params, load_params
from drill_twin.model.schemes import SCHEMES, TOP_SPEED, TorsionScheme, scheme_class
from drill_twin.model.signals import COLUMNS
from drill_twin.model.simulator import Simulator

PAPER = load_params()


def _params(name: str) -> Params:
    model = 'M2' if 'M2' in SCHEMES[name].models else SCHEMES[name].models[0]
    return PAPER.replace(model=model, torsion_scheme=name, N1=32)


def test_the_registry_and_the_parameter_schema_name_the_same_schemes():
    spec = SPECS['torsion_scheme']
    assert spec.choices == tuple(SCHEMES)
    for name, scheme in SCHEMES.items():
        assert issubclass(scheme, TorsionScheme) and scheme.name == name
        assert scheme.step_key in {f.name for f in fields(Params)}
        assert scheme.modes in ('continuous', 'chain')


def test_m1_is_stepped_by_the_scheme_that_steps_it_whatever_torsion_scheme_says():
    for name in SCHEMES:
        assert 'M1' in scheme_class(PAPER.replace(model='M1', torsion_scheme=name)).models


@pytest.mark.parametrize('name', sorted(SCHEMES))
def test_every_output_column_is_written_by_every_scheme(name):
    # rows prefilled with NaN: a signal of signals.SIGNALS that a scheme's row writer forgets
    # stays NaN (the "add an output" recipe: a row in signals.py plus a line per row writer)
    p = _params(name)
    scheme = SCHEMES[name](p, 'paper')
    every = 3
    out = np.full((4, len(COLUMNS)), np.nan)
    last = np.full((1, len(COLUMNS)), np.nan)
    done = scheme.advance(4 * every, scheme.max_step, TOP_SPEED, p.Omega0, p.W0, out, every,
                          last)
    assert done == 4 * every
    missing = sorted({COLUMNS[c] for c in np.argwhere(~np.isfinite(out))[:, 1]})
    assert not missing, f'{name} leaves {missing} unwritten'
    assert np.isfinite(last).all()
    np.testing.assert_allclose(out[:, 0], scheme.max_step * every * np.arange(1, 5), rtol=1e-12)
    np.testing.assert_array_equal(out[-1], last[0])   # the last row is the state reached


@pytest.mark.parametrize('name', sorted(SCHEMES))
def test_the_nominal_start_is_a_fixed_point_of_every_scheme(name):
    # (10)-(16): the pre-twisted string turning at Omega0, the bit cutting at d0; no scheme may
    # move it (the interface's profile, energy and torque balance agree on it)
    p = _params(name)
    d = p.derived
    sim = Simulator(p, 'nominal')
    assert sim.scheme.name == name and sim.fixed_step == SCHEMES[name].fixed_step
    assert sim.max_step == pytest.approx(SCHEMES[name].step_for(p), rel=1e-12)
    state = sim.run(0.5, 0.05)
    np.testing.assert_allclose(state['omega'], p.Omega0, rtol=1e-9)
    np.testing.assert_allclose(state['surface_torque'], d.T0, rtol=1e-9)
    x, omega, tau = sim.profile()
    assert x[0] == 0.0 and x[-1] == pytest.approx(p.L1 + p.L2)
    np.testing.assert_allclose(omega, p.Omega0, rtol=1e-9)
    np.testing.assert_allclose(tau, -d.T0, rtol=1e-9)
    rates = sim.rates()
    assert np.max(np.abs(rates['omega_dot'])) < 1e-6 * p.Omega0 / sim.max_step
    energy = sim.energy()['string']
    elastic = 0.5 * d.T0 ** 2 / d.k_series   # the twist holding T0, pipe and BHA in series
    kinetic = 0.5 * (p.alpha * p.rho * (d.J1 * p.L1 + d.J2 * p.L2) + d.I2) * p.Omega0 ** 2
    assert energy == pytest.approx(elastic + kinetic, rel=0.02)   # lumped vs exact inertia


@pytest.mark.parametrize('name', sorted(SCHEMES))
def test_grid_points_count_the_nodes_of_the_profile(name):
    p = _params(name)
    scheme = SCHEMES[name](p)
    assert scheme.grid_points(p) == len(scheme.profile()[0]) - 1 == len(scheme.node_inertia)
    assert math.isfinite(scheme.string_energy()) and scheme.top_inertia >= p.J_TD
