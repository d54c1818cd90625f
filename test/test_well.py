"""The real well (model/well.py, schemes/well_characteristics.py): torque-and-drag limits, the paper
string as a well, and the refusals of bad well: input."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from drill_twin.errors import ConfigError
from drill_twin.model.params import Params, load_params
from drill_twin.model.schemes import TOP_INERTIA, TOP_SPEED, scheme_class
from drill_twin.model.signals import COLUMNS, column
from drill_twin.model.simulator import Simulator
from drill_twin.model.well import dynamic_torque, grid_arrays, parse_well, static_torque

ROOT = Path(__file__).resolve().parents[1]
WELL_B = ROOT / 'config' / 'well_b.yaml'


def _raw() -> dict:
    return yaml.safe_load(WELL_B.read_text())


def _small_well(**changes) -> Params:
    """A 1000 m deviated well of two sections of one steel (commensurate: no rounding)."""
    raw = _raw()
    well = {'md': 1000.0, 'survey': [[0.0, 0.0], [200.0, 0.0], [600.0, 50.0], [1000.0, 50.0]],
            'sections': [{'name': 'BHA', 'length': 200.0, 'OD': 0.2, 'ID': 0.07, 'G': 67e9,
                          'rho': 7850.0},
                         {'name': 'pipe', 'length': 800.0, 'OD': 0.127, 'ID': 0.1086,
                          'G': 67e9, 'rho': 7850.0}],
            'mud_density': 1200.0, 'c_v': 0.5, 'mu_s': 0.3, 'ratio': 0.65, 'omega_th': 1.5,
            'bit': 'off_bottom', 'start': 'rest'}
    well.update(changes)
    raw['well'] = well
    raw['wave_dt'] = 1e-3
    return Params.from_dict(raw)


def test_steady_rotation_carries_dynamic_friction_and_damping():
    """Turning steadily at 10 rad/s >> omega_th the top carries ratio int f_s dx + damping."""
    p = _small_well().replace(top_drive='ideal', Omega0=10.0)
    assert scheme_class(p).name == 'well'
    sim = Simulator(p)
    traj = sim.run(40.0, sample_period=1e-2)
    late = traj['t'] > 38.0
    expected = dynamic_torque(p.well, 10.0)
    damping = expected - p.well.ratio * static_torque(p.well)
    assert damping > 0.2 * expected            # the damping term is a real part of it
    assert np.mean(traj['surface_torque'][late]) == pytest.approx(expected, rel=5e-3)
    assert np.all(np.abs(traj['omega'][late] - 10.0) < 0.05)


def test_torque_ramp_breaks_the_bit_free_at_the_static_torque():
    """Under a slow motor-torque ramp the bit first turns when the top carries int f_s dx."""
    p = _small_well(c_v=0.0).replace(top_drive='inertia', J_TD=500.0)
    sim = Simulator(p)
    sc = sim.scheme
    dt = sc.max_step
    static = static_torque(p.well)
    rate = static / 20.0                      # [N m/s]: 20 s to the breakaway torque
    last = np.empty((1, len(COLUMNS)))
    none = np.empty((0, len(COLUMNS)))
    chunk = 10
    for k in range(int(40.0 / dt / chunk)):
        tau = rate * (k + 1) * chunk * dt
        sc.advance(chunk, dt, TOP_INERTIA, tau, p.W0, none, 0, last)
        if abs(last[0, column('omega')]) > 0.0:
            break
    else:
        pytest.fail('the bit never turned')
    assert last[0, column('surface_torque')] == pytest.approx(static, rel=1e-2)
    assert static > 1e3


def test_paper_string_as_a_well_equals_characteristics():
    """Two sections, vertical, no friction or damping: the paper's run to round-off."""
    p = load_params()
    runs = [Simulator(q, 'paper').run(3.0).data for q in (p, p.replace(torsion_scheme='well'))]
    a, b = runs
    for name in ('omega', 'surface_torque', 'T', 'v', 'phi'):
        c = column(name)
        scale = np.max(np.abs(a[:, c]))
        assert np.max(np.abs(a[:, c] - b[:, c])) < 1e-8 * scale, name


def test_well_b_grid_and_friction():
    """Well B: >= 1000 cells, lengths rounded by < half a cell, int f_s dx on the grid."""
    p = load_params(WELL_B)
    g = grid_arrays(p.well, p.wave_dt)
    assert g.n >= 1000
    assert max(abs(r) for r in g.rounding) < 0.5 * 2921.5 * g.dt
    # BHA: mu rho A g r sin 60 over 230 m; pipe below 1600 m likewise: the hand sum
    bha = 0.3 * 7850 * 2.286619e-2 * 9.81 * 0.097129 * np.sin(np.radians(60)) * 230
    assert static_torque(p.well) > bha
    assert float(np.sum(g.F_s)) == pytest.approx(static_torque(p.well), rel=2e-3)


@pytest.mark.parametrize('change, key', [
    ({'survey': [[0, 0], [500, 10], [400, 20]]}, 'well.survey[2].md'),
    ({'survey': [[0, 0], [500, 190]]}, 'well.survey[1].inclination'),
    ({'sections': [{'length': 2500, 'OD': 0.1, 'ID': 0.12, 'G': 61e9, 'rho': 7850}]},
     'well.sections[0].ID'),
    ({'sections': [{'length': 2000, 'OD': 0.15, 'ID': 0.12, 'G': 61e9, 'rho': 7850}]},
     'well.sections'),
    ({'mu_s': -0.1}, 'well.mu_s'),
    ({'ratio': 1.2}, 'well.ratio'),
    ({'ratio': 0.0}, 'well.ratio'),
    ({'omega_th': 0.0}, 'well.omega_th'),
])
def test_bad_well_is_refused_with_its_key(change, key):
    """Each bad value is refused naming its key (YAML mapping)."""
    raw = _raw()
    raw['well'] = {**raw['well'], **change}
    with pytest.raises(ConfigError) as err:
        Params.from_dict(raw)
    assert err.value.key == key


def test_set_reaches_the_well_and_is_checked():
    """--set well.KEY=VALUE changes the well and is refused by the same rule."""
    p = load_params(WELL_B, {'well.mu_s': 0.2, 'well.drive.Kp': 1e4})
    assert p.well.mu_s == 0.2 and p.well.drive.Kp == 1e4
    assert parse_well(p.as_dict()['well']).mu_s == 0.2
    with pytest.raises(ConfigError) as err:
        load_params(WELL_B, {'well.ratio': 1.5})
    assert err.value.key == 'well.ratio'


def test_cli_refuses_a_bad_well_in_one_line(tmp_path):
    """drill-twin simulate with a bad --set well value: exit 2, one line, nothing written."""
    out = tmp_path / 'out'
    r = subprocess.run([sys.executable, '-m', 'drill_twin.cli', 'simulate', str(WELL_B),
                        '--set', 'well.omega_th=-1', '--out', str(out), '--duration', '1'],
                       capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and 'well.omega_th' in lines[0]
    assert not out.exists() or not any(out.iterdir())


def test_top_speed_mode_imposes_speed():
    """TOP_SPEED on Well B from rest: the top turns at the command at once."""
    p = load_params(WELL_B)
    sc = scheme_class(p)(p)
    last = np.empty((1, len(COLUMNS)))
    sc.advance(10, sc.max_step, TOP_SPEED, 2.0, p.W0, np.empty((0, len(COLUMNS))), 0, last)
    assert last[0, column('theta_dot')] == 2.0


def test_nominal_start_of_well_b_is_a_fixed_point_at_the_dynamic_torque():
    """Well B pre-twisted at 8 rad/s, speed imposed: nothing moves; the top carries the T&D sum."""
    p = load_params(WELL_B, {'top_drive': 'ideal', 'Omega0': 8.0, 'well.start': 'nominal'})
    traj = Simulator(p).run(2.0)
    assert np.ptp(traj['omega']) < 1e-9
    assert np.all(traj['surface_torque'] == pytest.approx(dynamic_torque(p.well, 8.0), rel=1e-6))


# -- the lumped elements as the cross-check (schemes/well_elements.py) ---------------------------
def _first_motion_and_peak(traj) -> tuple[float, float]:
    """(first time |omega_bit| > 1e-3 rad/s [s], peak surface torque up to 2 s later [N m])."""
    t, om, s = traj.t, traj['omega'], traj['surface_torque']
    i = int(np.argmax(np.abs(om) > 1e-3))
    assert i > 0, 'the bit never turned'
    return float(t[i]), float(s[t <= t[i] + 2.0].max())


def test_elements_carry_the_well_steady_torque_and_a_fixed_point():
    """Elements with a well: the nominal start at 8 rad/s imposed is a fixed point carrying the
    torque-and-drag sum ratio int f_s dx + damping (midpoint friction per element: 2e-4)."""
    p = load_params(WELL_B, {'top_drive': 'ideal', 'Omega0': 8.0, 'well.start': 'nominal',
                             'torsion_scheme': 'elements', 'N1': 512})
    assert scheme_class(p).describe(p) == 'elements, 512 (465 + 47)'
    traj = Simulator(p).run(2.0)
    assert np.ptp(traj['omega']) < 1e-9
    assert np.all(traj['surface_torque'] == pytest.approx(dynamic_torque(p.well, 8.0), rel=2e-4))


def test_elements_agree_with_characteristics_on_well_b_with_coulomb_friction():
    """Well B's string, survey, damping and PI with Coulomb side friction (ratio 1): elements at
    N1 = 2048 and the characteristics give the bit's first motion to a sample (7.60 s both) and
    the peak surface torque to 0.1 % (22 097 vs 22 099 N m)."""
    p = load_params(WELL_B, {'well.ratio': 1.0})
    char = _first_motion_and_peak(Simulator(p).run(10.0, 0.01))
    elem = _first_motion_and_peak(Simulator(p.replace(torsion_scheme='elements', N1=2048))
                                  .run(10.0, 0.01))
    assert elem[0] == pytest.approx(char[0], abs=0.015)
    assert elem[1] == pytest.approx(char[1], rel=1e-3)
    assert char[1] > static_torque(p.well)   # the drive overshoots the breakaway torque


def test_elements_on_well_b_differ_by_the_laws_velocity_weakening():
    """Well B as given (ratio 0.65 above omega_th = 1.5 rad/s): elements at N1 = 1024 turn the
    bit 12 % later (6.71 vs 5.98 s) with a peak 10 % higher (20.9 vs 19.0 kN m): the drop from
    static to dynamic friction makes the stick front scheme-dependent (docs/well.md). Stated
    tolerance: 15 % and 12 %; both start the bit only after the surface torque has passed the
    dynamic torque-and-drag sum."""
    p = load_params(WELL_B)
    elements = p.replace(torsion_scheme='elements', N1=1024)
    a, b = Simulator(p).run(8.0, 0.01), Simulator(elements).run(8.0, 0.01)
    char, elem = _first_motion_and_peak(a), _first_motion_and_peak(b)
    assert elem[0] == pytest.approx(char[0], rel=0.15)
    assert elem[1] == pytest.approx(char[1], rel=0.12)
    for traj, (first, _) in ((a, char), (b, elem)):
        assert traj['surface_torque'][traj.t < first].max() > p.well.ratio * static_torque(p.well)


def test_elements_with_a_well_need_an_element_per_section():
    """Three sections on two elements: refused by N1 before anything runs."""
    raw = _raw()
    bha, pipe = raw['well']['sections']
    raw['well']['sections'] = [bha, {**pipe, 'length': 1000.0}, {**pipe, 'length': 1270.0}]
    raw.update(torsion_scheme='elements', N1=2)
    with pytest.raises(ConfigError) as err:
        Params.from_dict(raw)
    assert err.value.key == 'N1'
    assert scheme_class(Params.from_dict({**raw, 'N1': 3})).grid_points(
        Params.from_dict({**raw, 'N1': 3})) == 3
