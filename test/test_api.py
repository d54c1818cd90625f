"""The public Python API (`drill_twin.__all__`, docs/api.md): every name resolves, the import
is light, and the page's example runs as written."""
import re
import subprocess
import sys
from pathlib import Path

import drill_twin

ROOT = Path(__file__).resolve().parents[1]


def test_every_public_name_resolves_and_is_documented():
    page = (ROOT / 'docs' / 'api.md').read_text()
    for name in drill_twin.__all__:
        assert getattr(drill_twin, name) is not None
        assert f'`{name}' in page, f'{name} is not on docs/api.md'


def test_the_import_loads_neither_numba_nor_the_model():
    code = 'import sys, drill_twin; print(sorted(m for m in ("numba", "numpy", ' \
           '"drill_twin.model.simulator") if m in sys.modules))'
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == '[]'


def test_the_example_of_the_api_page_runs(tmp_path):
    page = (ROOT / 'docs' / 'api.md').read_text()
    code = re.search(r'```python\n(.*?)```', page, re.S).group(1)
    out = subprocess.run([sys.executable, '-c', code], cwd=tmp_path, capture_output=True,
                         text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0].startswith('W0 = 150 kN: stuck') and lines[1].startswith('W0 = 172 kN')
    assert 'rad/s (60000, 12)' in out.stdout
    assert (tmp_path / 'omega.png').stat().st_size > 10_000
