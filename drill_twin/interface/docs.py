"""The interface tables of docs/ros.md, written from the declarations (a test keeps them in step).

``python -m drill_twin.interface.docs`` prints them; ``--update docs/ros.md`` writes them between
the page's markers ``<!-- topics:begin -->`` / ``<!-- topics:end -->`` and
``<!-- params:begin -->`` / ``<!-- params:end -->``.
"""
from __future__ import annotations

from drill_twin.interface import topics as T
from drill_twin.interface.sim_params import ESTIMATOR_SPECS, SIM_NODE_SPECS, SIM_READ_ONLY_SPECS
from drill_twin.model.params import SPECS

__all__ = ['topic_table', 'parameter_table', 'update']


def _cell(text: str) -> str:
    return str(text).replace('|', '\\|')


def _qos(profile) -> str:
    words = [profile.reliability.name, f'{profile.history.name} {profile.depth}']
    if profile.durability.name == 'TRANSIENT_LOCAL':
        words.append('TRANSIENT_LOCAL (latched)')
    return ', '.join(words)


def topic_table() -> str:
    """Return the topic table: what the simulator publishes and takes, what the estimator gives."""
    rows = ['| topic | type | content | units | rate | QoS |', '|---|---|---|---|---|---|']
    for direction, table in (('', T.TOPICS), ('in: ', T.COMMAND_TOPICS),
                             ('estimator: ', T.ESTIMATE_TOPICS)):
        for name, topic in table.items():
            kind = topic.type_name.replace('/msg/', '/')
            rows.append(f'| {direction}`{name}` | {kind} | {_cell(topic.description)} | '
                        f'{topic.units} | {topic.rate} | {_qos(topic.qos)} |')
    return '\n'.join(rows)


def parameter_table() -> str:
    """Return the parameter table: every `Params` key and the sim node's own keys."""
    rows = ['| key | allowed | applies | meaning |', '|---|---|---|---|']
    for name, spec in SPECS.items():
        rows.append(f'| `{name}` | {_cell(spec.allowed())} | '
                    f'{"live" if spec.live else "at reset"} | {_cell(spec.description)} |')
    for name, (default, spec) in SIM_NODE_SPECS.items():
        rows.append(f'| `{name}` (node) | {_cell(spec.allowed())} | '
                    f'{"live" if spec.live else "at reset"} | {_cell(spec.description)} '
                    f'(default {default}) |')
    for name, (default, spec) in SIM_READ_ONLY_SPECS.items():
        allowed = 'true \\| false' if isinstance(default, bool) else _cell(spec.allowed())
        rows.append(f'| `{name}` (node) | {allowed} | read-only (at start) | '
                    f'{_cell(spec.description)} (default '
                    f'{str(default).lower() if isinstance(default, bool) else repr(default)}) |')
    for name, (default, spec) in ESTIMATOR_SPECS.items():
        rows.append(f'| `{name}` (estimator) | {_cell(spec.allowed())} | read-only (at start) | '
                    f'{_cell(spec.description)} (default {default!r}) |')
    return '\n'.join(rows)


def update(path: str) -> None:
    """Rewrite the two tables of the Markdown file `path` between their markers."""
    import re
    from pathlib import Path
    text = Path(path).read_text()
    for name, table in (('topics', topic_table), ('params', parameter_table)):
        pattern = re.compile(rf'(<!-- {name}:begin[^>]*-->\n)(.*?)(\n<!-- {name}:end -->)', re.S)
        if not pattern.search(text):
            raise SystemExit(f'{path}: no <!-- {name}:begin --> ... <!-- {name}:end --> markers')
        text = pattern.sub(lambda m: m.group(1) + table() + m.group(3), text)
    Path(path).write_text(text)


if __name__ == '__main__':
    import sys
    if sys.argv[1:2] == ['--update'] and len(sys.argv) == 3:
        update(sys.argv[2])
    else:
        print(topic_table())
        print()
        print(parameter_table())
