"""The documentation's relative links resolve: README.md, CHANGELOG.md and every page of docs/."""
import re
from pathlib import Path
from urllib.parse import unquote

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / 'README.md', ROOT / 'CHANGELOG.md', *sorted((ROOT / 'docs').glob('*.md'))]
LINK = re.compile(r'!?\[[^\]]*\]\(([^)\s]+)(?:\s+"[^"]*")?\)')


def _anchors(path: Path) -> set[str]:
    """GitHub-style anchors of a Markdown file's headings."""
    out = set()
    for line in path.read_text().splitlines():
        if line.startswith('#'):
            title = line.lstrip('#').strip().lower()
            out.add(re.sub(r'[^\w\- ]', '', title).replace(' ', '-'))
    return out


@pytest.mark.parametrize('page', PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page):
    bad = []
    for target in LINK.findall(page.read_text()):
        if re.match(r'[a-z]+:', target):   # http:, https:, mailto:, ws:
            continue
        path, _, anchor = unquote(target).partition('#')
        resolved = (page.parent / path).resolve() if path else page
        if not resolved.exists():
            bad.append(f'{target}: no such file')
        elif anchor and resolved.suffix == '.md' and anchor not in _anchors(resolved):
            bad.append(f'{target}: no heading #{anchor}')
    assert not bad, f'{page.name}: ' + '; '.join(bad)


def test_the_readme_is_a_front_door():
    assert (ROOT / 'LICENSE').read_text().lstrip().startswith('Apache License')
    assert len((ROOT / 'README.md').read_bytes()) <= 20_000
