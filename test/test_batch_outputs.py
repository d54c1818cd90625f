"""The batch run's files: the CSV is np.savetxt's bytes, the plot's child draws what it is handed.

`batch.write_csv` formats each number as np.savetxt(fmt='%.10g') does, only in blocks of rows,
constant columns once and (with `split`) part of the rows in a forked child: the file must be the
same bytes, on awkward values too (signed zeros, NaN, infinities, subnormals, huge and tiny
exponents, a column constant but for the sign of zero).
"""
import filecmp

import numpy as np
import pytest

from drill_twin.pipeline.batch import PlotWorker, _draw, _envelope, write_csv
from drill_twin.model.signals import COLUMNS, csv_header

N = len(COLUMNS)


def _cases():
    rng = np.random.default_rng(0)
    special = [0.0, -0.0, np.nan, np.inf, -np.inf, 1e-310, 1.0, 2.5, -1e300, 123456789012.0,
               1e-5, 0.1, 7.0, 9999999999.5, 0.00012345678905]
    exponents = rng.integers(-320, 308, (12000, N))
    zeros = [np.full(9000, -0.0), np.where(np.arange(9000) % 2, 0.0, -0.0)]
    constants = [np.full(9000, 14.42)] * 2
    return {
        'wide exponents': rng.standard_normal((12000, N)) * 10.0 ** exponents,
        'special values': np.resize(np.array(special), (9000, N)),
        'signed zeros': np.column_stack(zeros + constants
                                        + [rng.standard_normal(9000) for _ in range(N - 4)]),
        'rounded decimals': np.round(rng.standard_normal((9000, N)) * 1e3, 6),
        'no rows': np.empty((0, N)),
        'one row': rng.standard_normal((1, N)),
    }


@pytest.mark.parametrize('split', [False, True])
@pytest.mark.parametrize('name', list(_cases()))
def test_write_csv_writes_the_bytes_savetxt_writes(tmp_path, name, split):
    data = _cases()[name]
    ref, out = tmp_path / 'ref.csv', tmp_path / 'out.csv'
    np.savetxt(ref, data, delimiter=',', header=csv_header(), comments='', fmt='%.10g')
    write_csv(out, data, split=split)
    assert filecmp.cmp(ref, out, shallow=False)
    strided = data[::3]
    np.savetxt(ref, strided, delimiter=',', header=csv_header(), comments='', fmt='%.10g')
    write_csv(out, strided, split=split)
    assert filecmp.cmp(ref, out, shallow=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ['out.csv', 'ref.csv']   # no part left


def test_the_plot_worker_draws_the_plot_this_process_would_draw(tmp_path):
    t = np.linspace(0.0, 10.0, 20001)
    omega = 14.42 * (1.0 + np.sin(6.0 * t))
    t_env, om_env = _envelope(t, omega)
    worker = PlotWorker.start()
    if worker is None:
        pytest.skip('no fork on this platform')
    try:
        assert worker.draw(t_env, om_env, tmp_path / 'child.png', 14.42, 'Bit speed, test')
        assert worker.wait() == 0
    finally:
        worker.close()
    _draw(t_env, om_env, tmp_path / 'here.png', 14.42, 'Bit speed, test')
    assert filecmp.cmp(tmp_path / 'child.png', tmp_path / 'here.png', shallow=False)


def test_a_plot_worker_closed_without_a_plot_writes_nothing(tmp_path):
    worker = PlotWorker.start()
    if worker is None:
        pytest.skip('no fork on this platform')
    worker.close()
    assert worker.wait() == 0
    worker.close()                  # idempotent
    assert list(tmp_path.iterdir()) == []
