"""flake8 over the package and the tests (line length 100, setup.cfg)."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_flake8_is_clean():
    result = subprocess.run([sys.executable, '-m', 'flake8', 'drill_twin', 'test', 'setup.py'],
                            cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
