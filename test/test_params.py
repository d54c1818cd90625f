"""Parameters: the paper's derived values; every bad value rejected with key, value and range."""
import math

import pytest

from drill_twin.errors import ConfigError
from drill_twin.model.params import load_params, parse_overrides


@pytest.fixture(scope='module')
def paper():
    return load_params()


def test_derived_nominal_values_match_notes(paper):
    d = paper.derived
    # NOTES.md: d0 = 0.99988 mm, V0 = 9.179 mm/s, t_n0 = 0.1089 s, T0 = 11.52 kN m (as printed)
    assert d.d0 == pytest.approx(0.99988e-3, rel=1e-5)
    assert d.V0 == pytest.approx(9.179e-3, rel=1e-4)
    assert d.t_n0 == pytest.approx(0.1089, rel=1e-3)
    assert d.T0 == pytest.approx(11.52e3, rel=1e-3)
    assert d.W_contact == pytest.approx(130.6e3, rel=1e-3)


def test_geometry_gives_printed_inertias_and_series_stiffness(paper):
    d, p = paper.derived, paper
    assert d.k_series == pytest.approx(896.1, rel=1e-4)                     # NOTES.md erratum 3
    assert p.rho * (d.J2 * p.L2 + d.J1 * p.L1 / 3) == pytest.approx(p.I, rel=0.01)
    assert p.rho * math.pi * (p.r_co ** 2 - p.r_ci ** 2) * p.L2 == pytest.approx(p.M, rel=1e-3)
    assert d.C == p.C == 469.05
    assert paper.replace(M1_stiffness='series').derived.C == pytest.approx(d.k_series)


@pytest.mark.parametrize('key, value, allowed', [
    ('L1', 0.0, '> 0'), ('L2', -1.0, '> 0'), ('M', 0.0, '> 0'), ('G', -77e9, '> 0'),
    ('a', 0.0, '> 0'), ('I', math.nan, 'finite'), ('r_pi', 0.07, '< r_po'),
    ('r_ci', 0.0762, '< r_co'),
    ('alpha', 0.0, '(0, 1]'), ('alpha', 1.5, '(0, 1]'), ('N1', 1, '>= 2'), ('N2', 1, '>= 2'),
    ('nb', 0, '>= 1'), ('N1', 2.5, 'integer'), ('c1', 0.0, '> 0'), ('c2', -0.1, '> 0'),
    ('c3', 0.0, '> 0'), ('W0', 100e3, 'cannot cut'), ('model', 'M3', 'M1 | M2'),
    ('cutting_scheme', 'spline', 'characteristic | upwind'), ('dt', 0.0, '> 0'),
    ('rho', 'heavy', 'finite number'),
])
def test_bad_value_is_rejected_naming_key_value_and_range(paper, key, value, allowed):
    with pytest.raises(ConfigError) as err:
        paper.replace(**{key: value})
    message = str(err.value)
    assert message.startswith(f'{key}=') and allowed in message


def test_unknown_and_missing_keys_are_errors(paper, tmp_path):
    with pytest.raises(ConfigError, match='Omega_0=1 is invalid; allowed: a key of'):
        load_params(overrides={'Omega_0': 1})
    raw = paper.as_dict()
    del raw['W0']
    path = tmp_path / 'partial.yaml'
    path.write_text('\n'.join(f'{k}: {v}' for k, v in raw.items()))
    with pytest.raises(ConfigError, match='W0=None is invalid; allowed: a value'):
        load_params(path)


def test_bad_files_are_errors(tmp_path):
    with pytest.raises(ConfigError, match='readable YAML'):
        load_params(tmp_path / 'missing.yaml')
    (tmp_path / 'bad.yaml').write_text('L1: [1, 2\n')
    with pytest.raises(ConfigError, match='valid YAML'):
        load_params(tmp_path / 'bad.yaml')
    (tmp_path / 'list.yaml').write_text('- 1\n- 2\n')
    with pytest.raises(ConfigError, match='mapping'):
        load_params(tmp_path / 'list.yaml')


def test_overrides_parse_as_yaml_scalars():
    parsed = parse_overrides(['C=896.1', 'N1=128', 'model=M1'])
    assert parsed == {'C': 896.1, 'N1': 128, 'model': 'M1'}
    with pytest.raises(ConfigError, match='KEY=VALUE'):
        parse_overrides(['C'])
    p = load_params(overrides=parse_overrides(['C=896.1', 'W0=150e3']))
    assert (p.C, p.W0) == (896.1, 150e3)
