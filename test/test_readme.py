"""The README's interface tables are the ones the declarations give (topics, parameters)."""
import re
from pathlib import Path

import pytest

from drill_twin.interface.docs import parameter_table, topic_table

README = (Path(__file__).resolve().parents[1] / 'README.md').read_text()


@pytest.mark.parametrize('name, table', [('topics', topic_table), ('params', parameter_table)])
def test_readme_table_equals_the_declared_one(name, table):
    found = re.search(rf'<!-- {name}:begin[^>]*-->\n(.*?)\n<!-- {name}:end -->', README, re.S)
    assert found, f'no {name} table markers in README.md'
    assert found.group(1) == table(), ('README.md is out of date: paste the output of '
                                       'python -m drill_twin.interface.docs')


def test_every_topic_and_key_is_in_the_tables():
    from drill_twin.interface.topics import COMMAND_TOPICS, TOPICS
    from drill_twin.model.params import SPECS
    for topic in [*TOPICS, *COMMAND_TOPICS]:
        assert f'`{topic}`' in topic_table(), topic
    for key in SPECS:
        assert f'| `{key}` |' in parameter_table(), key
