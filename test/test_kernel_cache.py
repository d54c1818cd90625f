"""The compiled kernels never outlive the model sources they were built from (model/_jit.py).

A copy of the package is edited the way a developer edits the model (the signal table's order, a
term of the bit-rock law) and run in a fresh process after each edit, with numba's on-disk cache
in the copy: every run must use the sources as they are then, and an unchanged package must load
the kernels from the cache (so the fix is not "never cache").
"""
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PROBE = """
import json, sys
from drill_twin.model.params import load_params
from drill_twin.model.simulator import Simulator
from drill_twin.model.schemes import characteristics
traj = Simulator(load_params(sys.argv[1])).run(0.2, 0.01)
stats = characteristics.advance_waves.stats
print(json.dumps({'v': traj['v'][-1], 'W': traj['W'][-1], 'T': traj['T'][-1],
                  'hits': sum(stats.cache_hits.values()),
                  'misses': sum(stats.cache_misses.values())}))
"""


def _run(copy: Path) -> dict:
    env = {**os.environ, 'PYTHONPATH': str(copy)}
    env.pop('NUMBA_CACHE_DIR', None)
    env.pop('NUMBA_DISABLE_JIT', None)
    out = subprocess.run([sys.executable, '-c', PROBE, str(ROOT / 'config' / 'paper.yaml')],
                         env=env, cwd=copy, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert text.count(old) == 1, (path, old)
    path.write_text(text.replace(old, new))


def test_an_edited_model_recompiles_and_an_unchanged_one_loads_from_the_cache(tmp_path):
    copy = tmp_path / 'pkg'
    shutil.copytree(ROOT / 'drill_twin', copy / 'drill_twin',
                    ignore=shutil.ignore_patterns('__pycache__'))
    model = copy / 'drill_twin' / 'model'
    first = _run(copy)
    assert first['misses'] == 1 and first['hits'] == 0
    assert 1e-7 < first['v'] < 1e-2 and first['W'] > 1e4      # m/s and N: a drilling bit

    # the signal table's rows W and v swapped: the kernels read their column indices as
    # compiled-in constants, so a stale kernel would write W into the v column (v ~ 1.7e5 m/s)
    _edit(model / 'signals.py', "    Signal('W', 'N', 'weight on bit (the rock on the bit)', "
          "('bit_axial', 'effort'),\n           'bit/weight'),\n", '')
    _edit(model / 'signals.py', "           'bit/rop'),\n",
          "           'bit/rop'),\n    Signal('W', 'N', 'weight on bit (the rock on the bit)', "
          "('bit_axial', 'effort'),\n           'bit/weight'),\n")
    swapped = _run(copy)
    assert swapped['misses'] == 1
    for name in ('v', 'W', 'T'):   # the same physics, the columns follow the names
        assert swapped[name] == pytest.approx(first[name], rel=1e-12), name

    # a term of the bit-rock law (`bit_rock.contact`, a function the kernel calls in another
    # file): 50 % more cutting torque must change the torque on bit
    _edit(model / 'bit_rock.py', 'kc = 0.5 * a / zeta\n', 'kc = 0.75 * a / zeta\n')
    harder = _run(copy)
    assert harder['misses'] == 1
    assert abs(harder['T'] / first['T'] - 1.0) > 0.01

    again = _run(copy)   # nothing edited: the kernel comes from the cache, same numbers
    assert again['hits'] == 1 and again['misses'] == 0
    assert again == {**harder, 'hits': 1, 'misses': 0}
