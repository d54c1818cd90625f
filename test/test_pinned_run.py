"""A fixed batch run gives the values pinned in test/data (issue 8), to the last bit.

`test/data/pinned_M*.csv` hold 2 s of each model's element scheme from the paper start
(perturbation 1e-6, sampled every 10 ms; `np.savetxt(fmt='%.17g', delimiter=',')`): the 11 columns
t, omega, T, d, W, v, U, phi, theta, theta_dot, surface_torque. The run today must reproduce them
exactly, its new W0 column must be the set-point, and its bag must carry the same values.

Regenerated once since the signal table: when the element kernel's own bit solve
(`kernel.solve_bit`) gave way to the shared `model/bit_solve.bit_solve` (same equations, same
1e-13 tolerance; omega_star = omega_0 + dt F_el / m). M2: round-off only, at most 1.2e-11 rad/s
in omega (4e-13 of its range), 2.7e-7 N m in T, 1.9e-6 N in W. M1: round-off (<= 3e-13 rad/s)
up to t = 0.47 s, where the old solver stopped unconverged after its 200 iterations (a residual
of 0.71 kg m^2 rad/s, omega_b = 4.02e-3 against the root 5.79e-4 rad/s; test_characteristics
pins that step); from there the stick-slip trajectory takes the other path (omega up to 3.7e-3
rad/s apart, T 5.9 kN m, d 1.0 mm at stick transitions; U 9e-9 m, surface torque 2e-3 N m).
Regenerated again when the depth of cut became switched by the sign of the solved bit speed
(`bit_solve.bit_solve_switched`, issue 18: the bit is held at omega = 0 where the string's torque
lies inside the law's jump at 0, instead of chattering between a backward creep and a forward
spike): identical up to the first stick, t = 0.15 s (M2) and 0.16 s (M1), then another path.
"""
from pathlib import Path

import numpy as np
import pytest

from drill_twin.bag import BagReader, deserialize
from drill_twin.pipeline.batch import run_batch
from drill_twin.interface.messages import joint_values
from drill_twin.model.params import load_params
from drill_twin.model.signals import COLUMNS
from drill_twin.pipeline.recording import write_trajectory_bag

DATA = Path(__file__).parent / 'data'
PINNED = COLUMNS[:11]


@pytest.fixture(scope='module', params=['M1', 'M2'])
def run(request):
    p = load_params(overrides={'model': request.param, 'torsion_scheme': 'elements'}
                    if 'torsion_scheme' in load_params().as_dict() else {'model': request.param})
    return request.param, run_batch(p, 2.0, sample_period=0.01, perturbation=1e-6).trajectory


def test_csv_columns_are_bit_identical_to_the_pinned_run(run):
    model, traj = run
    pinned = np.loadtxt(DATA / f'pinned_{model}.csv', delimiter=',')
    assert pinned.shape == (200, len(PINNED))
    np.testing.assert_array_equal(np.column_stack([traj[name] for name in PINNED]), pinned)
    np.testing.assert_array_equal(traj['W0'], traj.params.W0)


def test_bag_messages_carry_the_pinned_values(run, tmp_path):
    model, traj = run
    bag = write_trajectory_bag(traj, tmp_path / model)
    with BagReader(bag) as reader:
        joints = [joint_values(deserialize(r.data, r.type_name))
                  for r in reader.records(['/drill/joint_states'])]
        depth = [deserialize(r.data, r.type_name).data
                 for r in reader.records(['/drill/bit/depth_of_cut'])]
    for name in joints[0]:
        np.testing.assert_array_equal([j[name] for j in joints], traj[name], err_msg=name)
    np.testing.assert_array_equal(depth, traj['d'])
