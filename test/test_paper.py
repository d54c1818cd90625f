"""`drill-twin paper`: Simulations 1 and 2 end to end from config/scenario_paper.yaml."""
import json
from pathlib import Path

import pytest
import yaml

from drill_twin.errors import BagError, ConfigError
from drill_twin.apps.paper import FIGURES, load_scenario, reproduce
from drill_twin.apps.report import RUN_FILE, load_run

DURATION = 4.0   # [s] per run: end to end in a few seconds (four runs)


@pytest.fixture(scope='module')
def paper(tmp_path_factory):
    out = tmp_path_factory.mktemp('paper')
    calls = []
    result = reproduce(out, duration=DURATION, progress=lambda d, t: calls.append((d, t)))
    return result, out, calls


def test_scenario_file_holds_the_papers_runs():
    sc = load_scenario()
    names = [r.name for r in sc.runs]
    assert names == ['M2_alpha1.00', 'M2_alpha0.80', 'M2_alpha0.40', 'M1']
    assert [(r.params.model, r.params.alpha) for r in sc.runs[:3]] == [
        ('M2', 1.0), ('M2', 0.8), ('M2', 0.4)]
    assert sc.runs[3].params.model == 'M1'
    assert [r.reference_hz for r in sc.runs] == [7.40, None, None, 0.45]
    assert sc.duration == 100.0 and sc.decimation == 10
    assert sc.simulation1 == tuple(names) and set(sc.simulation2) == {'M1', 'M2_alpha1.00'}


def _scenario(tmp_path, **changes):
    raw = yaml.safe_load(load_scenario().path.read_text())
    raw['config'] = str(load_scenario().path.parent / 'paper.yaml')
    raw.update(changes)
    path = tmp_path / 'scenario.yaml'
    path.write_text(yaml.safe_dump(raw))
    return path


@pytest.mark.parametrize('changes, key', [
    ({'colour': 'red'}, 'colour='),
    ({'duration': -1.0}, 'duration='),
    ({'bag_rate': 300.0}, 'bag_rate='),
    ({'start': 'sideways'}, 'start='),
    ({'simulation2': ['M1', 'M3']}, 'simulation2='),
    ({'runs': [{'name': 'x', 'overrides': {'alpha': 1.5}}]}, 'runs[0] (x).alpha=1.5'),
    ({'runs': [{'name': 'a b'}]}, "runs[0].name='a b'"),
])
def test_bad_scenarios_name_key_and_value(tmp_path, changes, key):
    with pytest.raises(ConfigError) as info:
        load_scenario(_scenario(tmp_path, **changes))
    assert key in str(info.value) and '\n' not in str(info.value)


def test_reproduce_writes_every_figure_and_bag(paper):
    result, out, _ = paper
    assert set(result.figures) == set(FIGURES)
    for key, name in FIGURES.items():
        path = out / name
        assert result.figures[key] == path
        assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and 10_000 < path.stat().st_size
    assert [r.spec.name for r in result.runs] == [r.name for r in load_scenario().runs]
    for r in result.runs:
        assert r.bag == out / 'bags' / f'paper_{r.spec.name}'
        assert (r.bag / 'metadata.yaml').is_file() and (r.bag / RUN_FILE).is_file()
        assert 1 <= r.nearest_mode <= r.natural_hz.size
    assert (out / 'paper.txt').read_text().strip() == result.format()
    assert json.loads((out / 'paper.json').read_text())['runs'][0]['name'] == 'M2_alpha1.00'


def test_reproduce_bags_read_back_at_100_hz_with_their_parameters(paper):
    result, _, _ = paper
    for r in (result.runs[0], result.runs[3]):
        run = load_run(r.bag)
        assert run.params_source == 'bag' and run.params == r.spec.params
        assert run.t.size == round(DURATION * 100)
        assert run.sample_period == pytest.approx(0.01, rel=1e-9)


def test_format_compares_with_the_paper(paper, tmp_path):
    result, _, calls = paper
    text = result.format()
    for needle in ('paper [Hz]', '7.40', '0.45', 'resolution', 'Natural frequencies',
                   'mode 1', 'Hann'):
        assert needle in text
    # 4 s are too short for M1 at nb = 5 to settle; with nb = 4 it sticks and slips at ~0.31 Hz,
    # and the note names the series stiffness's 0.4488 Hz as the paper's 0.45 Hz
    nb4 = reproduce(tmp_path / 'nb4', duration=DURATION,
                    scenario=Path(__file__).resolve().parents[1] / 'config'
                    / 'scenario_paper_nb4.yaml')
    assert any('M1' in note and '0.4488' in note for note in nb4.notes)
    total = DURATION * 4
    assert calls[-1] == (pytest.approx(total), total)
    assert all(a[0] <= b[0] for a, b in zip(calls, calls[1:]))


def test_reproduce_refuses_to_overwrite_before_running(paper):
    _, out, _ = paper
    with pytest.raises(BagError, match='exists'):
        reproduce(out, duration=DURATION)


def test_reproduce_refuses_too_short_a_run(tmp_path):
    with pytest.raises(ConfigError, match='duration'):
        reproduce(tmp_path, duration=0.05)
    assert not (Path(tmp_path) / 'bags').exists()
