"""The package's layers import downward only, and no module imports itself round a cycle.

Layers, bottom to top (a module may import its own layer and the ones below):

    errors -> model -> analysis, control -> estimation, interface, calibration
    -> bag, nodes, adapters -> pipeline -> apps -> bench -> cli

`estimation` (the virtual downhole sensor) is a pure core over model, analysis and control;
`calibration` (fitting the twin to logs) one over the model.
`bag` is storage only: reusable without the twin, it imports nothing of the twin but `errors`.
`nodes` may use `bag` (the recorder, replay); `pipeline` holds the libraries the commands share
(batch, recording, runs, session), `apps` the commands (live, report, paper, controllers, sweep),
`adapters` the non-ROS edges (OPC UA, FMU) over the same tables, `bench` the benchmarks, `cli`
the one command over them all. Every module of the package lives in one of these units: a new
top-level module fails `test_every_module_has_a_layer`. The imports are read from the source
(every `import` statement, also those inside functions), so a lazy import cannot hide an upward
dependency.
"""
import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / 'drill_twin'
RANK = {'errors': 0, 'model': 1, 'analysis': 2, 'control': 2, 'estimation': 3, 'interface': 3,
        'calibration': 3, 'bag': 4, 'nodes': 4, 'adapters': 4, 'pipeline': 5, 'apps': 6,
        'bench': 7, 'cli': 8}
ALLOWED_SAME_RANK = {('nodes', 'bag')}   # nodes may use storage, never the reverse
BAG_MAY_IMPORT = {'bag', 'errors'}


def _layer(module: str) -> str:
    parts = module.split('.')
    if len(parts) == 1 or parts[1] in ('__init__', '__main__'):
        return 'cli'
    return parts[1] if parts[1] in RANK else 'unplaced'


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob('*.py'):
        rel = path.relative_to(PACKAGE.parent).with_suffix('')
        parts = list(rel.parts)
        if parts[-1] == '__init__':
            parts = parts[:-1]
        out['.'.join(parts)] = path
    return out


def _imports(name: str, path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    package = name if path.name == '__init__.py' else name.rsplit('.', 1)[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith('drill_twin'))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split('.')[:len(package.split('.')) - node.level + 1]
                mod = '.'.join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ''
            if mod.startswith('drill_twin'):
                found.add(mod)
                found.update(f'{mod}.{a.name}' for a in node.names)
    return found


@pytest.fixture(scope='module')
def graph():
    mods = _modules()
    return {name: {m for m in _imports(name, path) if m in mods and m != name}
            for name, path in mods.items()}


def test_no_module_imports_a_higher_layer(graph):
    bad = []
    for name, deps in graph.items():
        if name == 'drill_twin':
            continue
        here = _layer(name)
        for dep in deps:
            there = _layer(dep)
            if dep == 'drill_twin':
                continue
            if here == 'bag' and there not in BAG_MAY_IMPORT:
                bad.append(f'{name} -> {dep} (bag is storage only)')
            elif RANK[there] > RANK[here]:
                bad.append(f'{name} ({here}) -> {dep} ({there})')
            elif RANK[there] == RANK[here] and here != there \
                    and (here, there) not in ALLOWED_SAME_RANK:
                bad.append(f'{name} ({here}) -> {dep} ({there}): a sibling layer')
    assert not bad, 'upward imports:\n' + '\n'.join(sorted(bad))


def test_every_module_has_a_layer(graph):
    unplaced = sorted(name for name in graph if _layer(name) == 'unplaced')
    assert not unplaced, f'modules outside the layers {sorted(RANK)}: {unplaced}'


def test_no_import_cycles(graph):
    # modules only (a package's __init__ re-exporting its children is not a cycle)
    edges = {n: {d for d in deps if d in graph} for n, deps in graph.items()}
    state, stack, cycles = {}, [], []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for d in edges[n]:
            if d.startswith(n + '.'):   # a package importing its own submodules
                continue
            if state.get(d) == 1:
                cycle = stack[stack.index(d):] + [d]
                if not any(c.startswith(x + '.') for x, c in zip(cycle, cycle[1:])):
                    cycles.append(' -> '.join(cycle))
            elif d not in state:
                visit(d)
        stack.pop()
        state[n] = 2

    for n in sorted(edges):
        if n not in state:
            visit(n)
    assert not cycles, 'import cycles:\n' + '\n'.join(cycles)


def test_the_model_knows_nothing_of_ros_or_plots():
    for path in (PACKAGE / 'model').rglob('*.py'):
        text = path.read_text()
        for word in ('rclpy', 'matplotlib', 'mcap', 'std_msgs', 'sensor_msgs'):
            assert f'import {word}' not in text and f'from {word}' not in text, (path, word)
