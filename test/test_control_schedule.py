"""The pure schedule law: holds, ramps, steps, rpm keys, validation messages, the shipped files."""
import math
from pathlib import Path

import pytest

from drill_twin.control import RPM, ControlLaw, Schedule, SurfaceCommand, load_schedule
from drill_twin.errors import ConfigError

CONFIG = Path(__file__).resolve().parents[1] / 'config'


def test_constant_is_the_papers_law():
    law = Schedule.constant(14.42)
    assert isinstance(law, ControlLaw)
    for t in (0.0, 1.0, 1e4):
        assert law.update(t) == SurfaceCommand(14.42, None)
    law.reset()
    assert law.update(5.0).top_drive_speed == 14.42


def test_ramp_hold_step_sequence():
    law = Schedule.from_dict({
        'top_drive_speed': {'initial_rpm': 0.0, 'segments': [
            {'ramp': {'to_rpm': 120.0, 'duration': 10.0}},
            {'hold': {'duration': 50.0}},
            {'step': {'to_rpm': 80.0}}]},
        'W0': {'initial': 172e3, 'segments': [{'ramp': {'at': 90.0, 'to': 150e3,
                                                        'duration': 5.0}}]}})
    speed = lambda t: law.update(t).top_drive_speed  # noqa: E731
    # exact arithmetic on a piecewise-linear law: only round-off separates the values
    assert speed(-1.0) == 0.0 and speed(0.0) == 0.0
    assert speed(5.0) == pytest.approx(60 * RPM, rel=1e-12)
    assert speed(10.0) == pytest.approx(120 * RPM, rel=1e-12)
    assert speed(59.999) == pytest.approx(120 * RPM, rel=1e-12)
    assert speed(60.0) == pytest.approx(80 * RPM, rel=1e-12)
    assert speed(1e6) == pytest.approx(80 * RPM, rel=1e-12)
    assert law.update(89.0).W0 == 172e3
    assert law.update(92.5).W0 == pytest.approx(161e3, rel=1e-12)
    assert law.update(200.0).W0 == 150e3
    assert law.end == 95.0


def test_bare_numbers_and_optional_channels():
    law = Schedule.from_dict({'W0': '1.5e5'})   # YAML 1.1 reads 1.5e5 as a string
    assert law.update(3.0) == SurfaceCommand(None, 150e3)


def test_shipped_schedules_load():
    step = load_schedule(CONFIG / 'schedule_step.yaml')
    assert step.update(59.9).top_drive_speed == pytest.approx(120 * RPM)
    assert step.update(60.0).top_drive_speed == pytest.approx(80 * RPM)
    spin = load_schedule(CONFIG / 'schedule_spinup.yaml')
    assert spin.update(0.0).top_drive_speed == 0.0
    assert spin.update(10.0).top_drive_speed == pytest.approx(120 * RPM)


@pytest.mark.parametrize('raw, key', [
    ({'speed': 1.0}, 'speed'),
    ({'top_drive_speed': {'segments': []}}, 'top_drive_speed.initial'),
    ({'top_drive_speed': math.nan}, 'top_drive_speed'),
    ({'W0': -1.0}, 'W0'),
    ({'top_drive_speed': {'initial': 1.0, 'segments': [{'ramp': {'to': 2.0}}]}},
     'top_drive_speed.segments[0].duration'),
    ({'top_drive_speed': {'initial': 1.0, 'segments': [{'ramp': {'to': 2.0, 'duration': 0}}]}},
     'top_drive_speed.segments[0].duration'),
    ({'top_drive_speed': {'initial': 1.0, 'segments': [{'jump': {'to': 2.0}}]}},
     'top_drive_speed.segments[0]'),
    ({'top_drive_speed': {'initial': 1.0, 'segments': [
        {'hold': {'duration': 10.0}}, {'step': {'at': 5.0, 'to': 2.0}}]}},
     'top_drive_speed.segments[1].at'),
    ({'top_drive_speed': {'initial': 1.0, 'segments': [{'hold': {}}, {'step': {'to': 2.0}}]}},
     'top_drive_speed.segments[0].duration'),
    ({'top_drive_speed': {'initial': 1.0, 'initial_rpm': 9.0}}, 'top_drive_speed.initial_rpm'),
    ({'W0': {'initial': 1.0, 'segments': [{'step': {'to_rpm': 2.0}}]}}, 'W0.segments[0].to_rpm'),
    ({'W0': {'initial': 1.0, 'segments': [{'step': {'to': True}}]}}, 'W0.segments[0].to'),
])
def test_errors_name_the_key(raw, key):
    with pytest.raises(ConfigError) as info:
        Schedule.from_dict(raw)
    assert info.value.key == key, str(info.value)


def test_file_errors(tmp_path):
    with pytest.raises(ConfigError, match='schedule_file'):
        load_schedule(tmp_path / 'missing.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('top_drive_speed: [1, 2\n')
    with pytest.raises(ConfigError, match='valid YAML'):
        load_schedule(bad)
