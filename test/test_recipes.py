"""The README's four "add an X" recipes, done in a temporary copy of the package and run there.

Each edit is the one the README's architecture section prescribes, and nothing else: a signal
(a row in `signals.py`, a line in each scheme's row writer), a parameter (a field of `Params`),
a control law (a class and its line in `LAWS`), a torsion scheme (a module, its line in
`SCHEMES` and its name among the ``torsion_scheme`` choices). A fresh process then uses them
through the public paths: the CSV header and `BitState`, `--set` and the ROS parameter
descriptors, a drive YAML, the simulator.
"""
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

PROBE = r"""
import json, math, sys
import numpy as np
from drill_twin.model.params import SPECS, load_params, parse_overrides
from drill_twin.model.signals import UNITS, BitState, csv_header
from drill_twin.model.simulator import Simulator
from drill_twin.model.top_drive import ControlledRun, control_period
from drill_twin.control.laws import TORQUE_LAWS, drive_law_from_dict
from drill_twin.errors import ConfigError
from drill_twin.nodes._descriptor import descriptor

paper = load_params(sys.argv[1])
out = {}
# a signal: in the CSV header, BitState and every scheme's rows
out['header'] = csv_header().split(',')[-1]
out['bitstate'] = 'omega_rpm' in BitState.__dataclass_fields__
for scheme in ('characteristics', 'elements'):
    traj = Simulator(paper.replace(torsion_scheme=scheme)).run(0.2, 0.01)
    out[f'rpm_{scheme}'] = float(np.max(np.abs(traj['omega_rpm'] - traj['omega'] * 30 / math.pi)))
# a parameter: validated, settable with --set, a ROS parameter descriptor
p = load_params(sys.argv[1], parse_overrides(['bit_wear=0.25']))
out['bit_wear'] = p.bit_wear
try:
    load_params(sys.argv[1], {'bit_wear': 2.0})
except ConfigError as exc:
    out['refused'] = str(exc)
r = descriptor(SPECS['bit_wear']).floating_point_range[0]
out['descriptor'] = [r.from_value, r.to_value]
# a control law: in the table, runnable from a drive mapping, the same loop as its parent
out['torque_laws'] = list(TORQUE_LAWS)
runs = {}
for name in ('stiff_pi', 'stiff_pi_twin'):
    q = paper.replace(top_drive='inertia')
    law = drive_law_from_dict({'law': name, 'period': control_period(q, 2e-3)}, q)
    traj = ControlledRun(Simulator(q), law).run(0.5)
    runs[name] = traj['theta_dot']
out['law_diff'] = float(np.max(np.abs(runs['stiff_pi'] - runs['stiff_pi_twin'])))
# a scheme: selected by name, the same numbers as the scheme it copies
a = Simulator(paper.replace(torsion_scheme='elements', N1=32)).run(0.2, 0.01)
b = Simulator(paper.replace(torsion_scheme='elements_twin', N1=32)).run(0.2, 0.01)
out['scheme_diff'] = float(np.max(np.abs(a.data - b.data)))
out['scheme_title'] = Simulator(paper.replace(torsion_scheme='elements_twin')).scheme.name
print(json.dumps(out))
"""


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert text.count(old) == 1, (path, old)
    path.write_text(text.replace(old, new))


def _write_recipes(pkg: Path) -> None:
    model = pkg / 'model'
    # 1. a signal: the row, then one line in each row writer (its column by name)
    _edit(model / 'signals.py', "           'top_drive/motor_torque'),\n)",
          "           'top_drive/motor_torque'),\n"
          "    Signal('omega_rpm', 'rpm', 'bit angular speed in revolutions per minute'),\n)")
    for name, value in (('characteristics', 'om_b'), ('elements', 'om[n]')):
        path = model / 'schemes' / f'{name}.py'
        _edit(path, "    out[row, _C_MOTOR] = tau_m\n",
              f"    out[row, _C_MOTOR] = tau_m\n    out[row, _C_RPM] = {value} * 30.0 / math.pi\n")
        _edit(path, "_C_MOTOR = column('surface_torque'), column('W0'), column('motor_torque')\n",
              "_C_MOTOR = column('surface_torque'), column('W0'), column('motor_torque')\n"
              "_C_RPM = column('omega_rpm')\n")
    # 2. a parameter: a field of Params with unit, range and description (legacy: its default)
    _edit(model / 'params.py', "    # structure (Table 1)\n",
          "    bit_wear: float = _num('-', 'wear of the cutters (a recipe test)', 0.0, 1.0,\n"
          "                           legacy=0.0)\n    # structure (Table 1)\n")
    # 3. a control law: a class and its line in LAWS
    _edit(pkg / 'control' / 'laws.py', "\n\nLAWS: dict[str, type] = {cls.name: cls for cls in (",
          "\n\nclass StiffPITwin(StiffPI):\n    \"\"\"A copy of the stiff PI.\"\"\"\n\n"
          "    name = 'stiff_pi_twin'\n\n\n"
          "LAWS: dict[str, type] = {cls.name: cls for cls in (StiffPITwin, ")
    # 4. a torsion scheme: a module, its registry line, its name among the schema's choices
    (model / 'schemes' / 'elements_twin.py').write_text(
        '"""A copy of the element scheme."""\nfrom drill_twin.model.schemes.elements import '
        'Elements\n\n\nclass ElementsTwin(Elements):\n    """The element scheme again."""\n\n'
        "    name = 'elements_twin'\n    models = ('M2',)\n")
    _edit(model / 'schemes' / '__init__.py', '    Elements.name: Elements,\n',
          '    Elements.name: Elements,\n    ElementsTwin.name: ElementsTwin,\n')
    _edit(model / 'schemes' / '__init__.py',
          'from drill_twin.model.schemes.elements import Elements\n',
          'from drill_twin.model.schemes.elements import Elements\n'
          'from drill_twin.model.schemes.elements_twin import ElementsTwin\n')
    _edit(model / 'params.py', "'characteristics', 'elements', legacy='elements')",
          "'characteristics', 'elements', 'elements_twin',\n"
          "                                legacy='elements')")


def test_the_four_recipes_work_as_the_readme_writes_them(tmp_path):
    copy = tmp_path / 'copy'
    shutil.copytree(ROOT / 'drill_twin', copy / 'drill_twin',
                    ignore=shutil.ignore_patterns('__pycache__'))
    _write_recipes(copy / 'drill_twin')
    env = {**os.environ, 'PYTHONPATH': str(copy)}
    done = subprocess.run([sys.executable, '-c', PROBE, str(ROOT / 'config' / 'paper.yaml')],
                          env=env, cwd=copy, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert out['header'] == 'omega_rpm [rpm]' and out['bitstate']
    assert out['rpm_characteristics'] < 1e-9 and out['rpm_elements'] < 1e-9
    assert out['bit_wear'] == 0.25 and out['descriptor'] == [0.0, 1.0]
    assert 'bit_wear' in out['refused'] and '[0, 1]' in out['refused']
    assert out['torque_laws'][0] == 'stiff_pi_twin' and 'stiff_pi' in out['torque_laws']
    assert out['law_diff'] == 0.0
    assert out['scheme_diff'] == 0.0 and out['scheme_title'] == 'elements_twin'
