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
    ('L1', 0.0, 'in [1, 20000] m'), ('L2', -1.0, 'in [1, 5000] m'), ('M', 0.0, '[1, 1e+07] kg'),
    ('M', 1e-6, '[1, 1e+07] kg'), ('G', -77e9, '[1e+08, 1e+12] Pa'), ('a', 0.0, '[0.01, 1] m'),
    ('I', math.nan, 'finite'), ('r_pi', 0.07, '< r_po'), ('r_ci', 0.0762, '< r_co'),
    ('alpha', 0.0, '[0.01, 1]'), ('alpha', 1e-300, '[0.01, 1]'), ('alpha', 1.5, '[0.01, 1]'),
    ('N1', 1, 'an integer in [2, 4096]'), ('N1', 100_000_000, 'an integer in [2, 4096]'),
    ('N1', math.nan, 'finite'), ('N1', math.inf, 'finite'), ('N2', 1, '[2, 4096]'),
    ('nb', 0, '[1, 16]'), ('N1', 2.5, 'integer'), ('c1', 0.0, '[1e-09, 1] m/s'),
    ('c2', -0.1, '[1e-06, 10] rad/s'), ('c3', 0.0, '[1e-06, 10] rad/s'),
    ('W0', 100e3, 'cannot cut'), ('W0', 0.0, '(0, 1e+07] N'), ('model', 'M3', 'M1 | M2'),
    ('cutting_scheme', 'spline', 'characteristic | upwind'), ('dt', 0.0, '[1e-06, 0.01] s'),
    ('dt', 1e-12, '[1e-06, 0.01] s'), ('rho', 'heavy', 'a number in'),
    ('bounce_W', 1.0, '[0, 1)'),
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


def test_every_key_is_declared_once_with_unit_range_and_description():
    from drill_twin.model.params import LIVE_KEYS, SPECS, STRUCTURAL_KEYS, Params
    from dataclasses import fields
    # every init field but the well: mapping (checked by model/well.py) is a declared key
    assert list(SPECS) == [f.name for f in fields(Params) if f.init and f.name != 'well']
    assert set(LIVE_KEYS) == {'Omega0', 'W0'}
    assert set(LIVE_KEYS) | set(STRUCTURAL_KEYS) == set(SPECS)
    for key, spec in SPECS.items():
        assert spec.description, key
        if spec.kind != 'choice':
            assert spec.unit and spec.low is not None and spec.high is not None, key
            assert math.isfinite(spec.low) and math.isfinite(spec.high), key


def test_ends_of_each_range_are_accepted_and_just_outside_refused():
    from drill_twin.model.params import SPECS
    for key, spec in SPECS.items():
        if spec.kind == 'choice':
            continue
        for end, is_open, outside in ((spec.low, spec.low_open, spec.low - max(1.0, abs(spec.low))),
                                      (spec.high, spec.high_open, spec.high * 2 + 1)):
            if is_open:
                with pytest.raises(ConfigError):
                    spec.check(key, end)
            else:
                assert spec.check(key, end) == end
            with pytest.raises(ConfigError, match=f'^{key}='):
                spec.check(key, outside)


def test_yaml_files_that_are_not_text_or_repeat_a_key_are_refused(tmp_path):
    (tmp_path / 'binary.yaml').write_bytes(b'\x89PNG\r\n\x1a\n\xff\xfe')
    with pytest.raises(ConfigError, match='UTF-8'):
        load_params(tmp_path / 'binary.yaml')
    (tmp_path / 'twice.yaml').write_text('model: M1\nalpha: 0.5\nmodel: M2\n')
    with pytest.raises(ConfigError, match="duplicate key 'model'"):
        load_params(tmp_path / 'twice.yaml')


def test_commands_have_their_own_limits():
    from drill_twin.model.params import check_command
    p = load_params()
    assert check_command(p, -60.0, 0.0).W0 == 0.0   # below sigma1 a l nb: the bit does not cut
    with pytest.raises(ConfigError, match='top_drive_speed=61.0 is invalid; allowed: a number in '
                                          r'\[-60, 60\] rad/s'):
        check_command(p, 61.0, 0.0)
    with pytest.raises(ConfigError, match='W0'):
        check_command(p, 1.0, float('nan'))
