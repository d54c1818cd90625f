"""A fixed batch run gives the values it gave before the restructuring (issue 8), to the last bit.

`test/data/pinned_M*.csv` hold 2 s of each model from the paper start (perturbation 1e-6,
sampled every 10 ms) as the kernel wrote them before the signal table existed: the 11 columns t,
omega, T, d, W, v, U, phi, theta, theta_dot, surface_torque. The run today must reproduce them
exactly, its new W0 column must be the set-point, and its bag must carry the same values.
"""
from pathlib import Path

import numpy as np
import pytest

from drill_twin.bag import BagReader, deserialize
from drill_twin.batch import run_batch
from drill_twin.interface.messages import joint_values
from drill_twin.model.params import load_params
from drill_twin.model.signals import COLUMNS
from drill_twin.recording import write_trajectory_bag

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
