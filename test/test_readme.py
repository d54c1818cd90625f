"""The interface tables of docs/ros.md are the ones the declarations give (topics, parameters)."""
import re
from pathlib import Path

import pytest

from drill_twin.interface.docs import parameter_table, topic_table

PAGE = (Path(__file__).resolve().parents[1] / 'docs' / 'ros.md').read_text()


@pytest.mark.parametrize('name, table', [('topics', topic_table), ('params', parameter_table)])
def test_the_page_table_equals_the_declared_one(name, table):
    found = re.search(rf'<!-- {name}:begin[^>]*-->\n(.*?)\n<!-- {name}:end -->', PAGE, re.S)
    assert found, f'no {name} table markers in docs/ros.md'
    assert found.group(1) == table(), ('docs/ros.md is out of date: run python -m '
                                       'drill_twin.interface.docs --update docs/ros.md')


def test_every_topic_and_key_is_in_the_tables():
    from drill_twin.interface.topics import COMMAND_TOPICS, TOPICS
    from drill_twin.model.params import SPECS
    for topic in [*TOPICS, *COMMAND_TOPICS]:
        assert f'`{topic}`' in topic_table(), topic
    for key in SPECS:
        assert f'| `{key}` |' in parameter_table(), key
