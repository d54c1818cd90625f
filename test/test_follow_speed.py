"""Simulator.follow_speed, the imposed-speed replay of a log (calibration's every run): equal bit
for bit to set_command + step per sample, compiled (the well scheme) or not (the others), with
the same refusals and the same ModelError."""
from pathlib import Path

import numpy as np
import pytest

from drill_twin.errors import ConfigError, ModelError
from drill_twin.model import simulator
from drill_twin.model.params import load_params
from drill_twin.model.signals import COLUMNS, column
from drill_twin.model.simulator import Simulator

ROOT = Path(__file__).resolve().parents[1]
WELL_B = load_params(ROOT / 'config' / 'well_b.yaml').replace(top_drive='ideal')
#: the paper's string as a well on bottom (the well scheme with its bit-rock law), and as itself
PAPER_WELL = load_params().replace(torsion_scheme='well')
PAPER = load_params()
H = 0.01   # a rig's 100 Hz [s]


def rig_speed(p, seconds: float, seed: int = 0) -> np.ndarray:
    """A start-up's speed as a rig reads it: a 3 s ramp to Omega0, noise, a 0.1 rpm quantum."""
    t = np.arange(1, int(round(seconds / H)) + 1) * H
    w = p.Omega0 * np.minimum(t / 3.0, 1.0) + np.random.default_rng(seed).normal(0, 0.02, t.size)
    quantum = 0.1 * 2 * np.pi / 60
    return np.round(w / quantum) * quantum


def stepped(p, speeds: np.ndarray) -> tuple[np.ndarray, Simulator]:
    sim = Simulator(p, 'paper')
    rows = np.empty((speeds.size, len(COLUMNS)))
    for k, w in enumerate(speeds):
        sim.set_command(top_drive_speed=float(w))
        state = sim.step(H)
        rows[k] = [getattr(state, name) for name in COLUMNS]
    return rows, sim


@pytest.mark.parametrize('p, seconds', [(WELL_B, 8.0), (PAPER_WELL, 2.0), (PAPER, 2.0)],
                         ids=['well_b', 'paper_as_well', 'paper_characteristics'])
def test_follow_speed_equals_stepping_bit_for_bit(p, seconds):
    speeds = rig_speed(p, seconds)
    want, by_step = stepped(p, speeds)
    sim = Simulator(p, 'paper')
    got = sim.follow_speed(speeds, H)
    np.testing.assert_array_equal(got, want)
    assert sim.state() == by_step.state()
    assert sim.command == by_step.command
    np.testing.assert_array_equal(sim.scheme.profile()[1], by_step.scheme.profile()[1])
    # and it goes on from there as stepping does
    sim.set_command(top_drive_speed=1.0)
    by_step.set_command(top_drive_speed=1.0)
    assert sim.step(0.37) == by_step.step(0.37)


def test_well_b_start_up_breaks_loose_within_the_replay():
    """The replayed start-up is not trivially equal: the surface torque climbs to the breakout."""
    got = Simulator(WELL_B, 'paper').follow_speed(rig_speed(WELL_B, 8.0), H)
    torque = got[:, column('surface_torque')]
    assert torque.max() > 10e3      # Well B's stretches break loose at ~20 kN m in ~6 s
    np.testing.assert_allclose(got[:, column('t')], H * np.arange(1, torque.size + 1), atol=1e-9)


def test_a_speed_beyond_the_limit_is_refused_before_any_step():
    speeds = rig_speed(WELL_B, 1.0)
    speeds[50] = 2 * WELL_B.top_drive_speed_max
    sim = Simulator(WELL_B, 'paper')
    with pytest.raises(ConfigError) as refused:
        sim.follow_speed(speeds, H)
    with pytest.raises(ConfigError) as by_command:
        Simulator(WELL_B, 'paper').set_command(top_drive_speed=float(speeds[50]))
    assert str(refused.value) == str(by_command.value)
    assert sim.model_time == 0.0
    speeds[50] = np.nan
    with pytest.raises(ConfigError, match='top_drive_speed'):
        sim.follow_speed(speeds, H)


def test_only_the_ideal_drive_follows_a_speed():
    sim = Simulator(WELL_B.replace(top_drive='inertia'), 'paper')
    with pytest.raises(ConfigError, match='ideal'):
        sim.follow_speed(np.zeros(3), H)
    with pytest.raises(ConfigError, match='duration'):
        Simulator(WELL_B, 'paper').follow_speed(np.zeros(3), 0.0)


def test_the_compiled_replay_raises_the_error_stepping_raises(monkeypatch):
    """A plausibility bound lowered to 3 rad/s of bit speed: both paths stop at the same state."""
    monkeypatch.setitem(simulator._PLAUSIBLE, 'omega', 3.0)
    speeds = rig_speed(WELL_B, 8.0)
    with pytest.raises(ModelError) as by_step:
        stepped(WELL_B, speeds)
    with pytest.raises(ModelError) as compiled:
        Simulator(WELL_B, 'paper').follow_speed(speeds, H)
    assert str(compiled.value) == str(by_step.value)
    assert 'omega' in str(compiled.value)
