"""README.md stays a front page and true: at most 150 lines, its pictures committed, small and redrawn by
`make figures`; docs/LAYOUT.md's layout table covers every package; every name, command and path the
README and the documents that took its details (docs/LAYOUT.md, docs/TESTING.md, docs/RESULTS.md) show
exists (the commands themselves are what the rest of the suite runs)."""
from __future__ import annotations

import importlib
import importlib.util
import re
import shlex
from pathlib import Path

import pytest

from piperack.cli.analyze_cmd import PNGS
from piperack.cli.main import COMMANDS

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / 'README.md').read_text()
LAYOUT = (ROOT / 'docs' / 'LAYOUT.md').read_text()
PACKAGE = ROOT / 'src' / 'piperack'
MAX_LINES = 150
IMAGES = 'docs/img'
# The README and the documents that took its details: their names, code blocks and paths are checked here.
TAKEN = {name: (ROOT / name).read_text() for name in ('docs/LAYOUT.md', 'docs/TESTING.md', 'docs/RESULTS.md')}
DOCS = {'README.md': README, **TAKEN}


def _section(text: str, title: str) -> str:
    start = text.index(f'\n## {title}\n')
    end = text.find('\n## ', start + 1)
    return text[start:end if end >= 0 else len(text)]


def _layout_paths(text: str = LAYOUT) -> list[Path]:
    """The paths of the layout table's first column; ``bag/`` after ``src/piperack/bridge/`` is a sibling."""
    paths = []
    for row in _section(text, 'Layers and packages').splitlines():
        if not row.startswith('| `'):
            continue
        cell = row.split('|')[1]
        first: Path | None = None
        for entry in re.findall(r'`([^`]+)`', cell):
            path = ROOT / entry if first is None else first.parent / entry
            first = first or path
            paths.append(path)
    return paths


def _code_lines(text: str) -> list[str]:
    blocks = re.findall(r'^```[a-z]*\n(.*?)^```', text, flags=re.S | re.M)
    return [line.split('#')[0].strip() for block in blocks for line in block.splitlines() if line.strip()]


def _table_problems(text: str) -> list[str]:
    """What the layout table of ``text`` gets wrong: paths that do not exist, packages it does not list."""
    listed = _layout_paths(text)
    if not listed:
        return ['no layout table found']
    missing = [f'no {p.relative_to(ROOT)}' for p in listed if not p.exists()]
    packages = sorted(p.parent for p in PACKAGE.glob('*/__init__.py'))
    return missing + [f'unlisted {p.relative_to(ROOT)}' for p in packages if p not in listed]


def test_layout_table_lists_every_package_and_only_what_exists():
    assert _table_problems(LAYOUT) == []


def test_a_layout_table_that_disagrees_with_the_tree_fails():
    wrong = LAYOUT.replace('| `src/piperack/sweep/` |', '| `src/piperack/sweeps/` |')
    assert _table_problems(wrong) == ['no src/piperack/sweeps', 'unlisted src/piperack/sweep']


def test_the_readme_is_a_front_page_of_at_most_150_lines():
    assert len(README.splitlines()) <= MAX_LINES
    assert 'make run' in README and 'make test' in README
    assert '](docs/LAYOUT.md)' in README and '](docs/INTERFACES.md)' in README and '](docs/README.md)' in README


def test_the_readme_shows_the_committed_pictures_and_the_command_that_draws_them():
    shown = re.findall(r'!\[[^\]]*\]\(([^)]+)\)', README)
    assert shown == [f'{IMAGES}/{name}' for name in PNGS]
    assert all((ROOT / path).is_file() for path in shown)
    assert sum((ROOT / path).stat().st_size for path in shown) < 1_000_000
    assert '`make figures`' in README
    recipe = re.search(r'^figures:.*\n((?:\t.*\n)+)', (ROOT / 'Makefile').read_text(), flags=re.M)
    assert recipe is not None, 'no figures target in the Makefile'
    recipe_text = recipe.group(1).replace('\\\n', ' ')
    assert 'piperack run config/case2_inspection.yaml --mode lockstep' in recipe_text
    assert f'--png {IMAGES}' in recipe_text.split('piperack analyze', 1)[1]


def _resolve(dotted: str) -> object:
    """The module or attribute a dotted name names: submodules of packages imported, then attributes."""
    parts = dotted.split('.')
    obj: object = importlib.import_module(parts[0])
    for i, part in enumerate(parts[1:], start=2):
        if hasattr(obj, '__path__') and importlib.util.find_spec('.'.join(parts[:i])) is not None:
            obj = importlib.import_module('.'.join(parts[:i]))
        else:
            obj = getattr(obj, part)
    return obj


@pytest.mark.parametrize('dotted', sorted({d for text in DOCS.values()
                                          for d in re.findall(r'\bpiperack(?:\.[A-Za-z_]\w*)+', text)}))
def test_every_dotted_name_exists(dotted):
    _resolve(dotted)


@pytest.mark.parametrize('doc', ['README.md', 'docs/TESTING.md'])
def test_every_command_in_a_code_block_exists(doc):
    scripts = {line.split('=')[0].strip() for line in (ROOT / 'setup.cfg').read_text().splitlines()
               if '= piperack.' in line}
    lines = _code_lines(DOCS[doc])
    assert lines, 'no code blocks found'
    for line in lines:
        words = shlex.split(line)
        program = words[0]
        if program == 'make':
            targets = re.findall(r'^([\w-]+):', (ROOT / 'Makefile').read_text(), flags=re.M)
            assert words[1] in targets, line
        elif program == '.venv/bin/python' and words[1:3] == ['-m', 'pytest']:
            for arg in words[3:]:
                if not arg.startswith('-'):
                    assert (ROOT / arg.split('::')[0]).exists(), line
        elif program == '.venv/bin/python':
            assert words[1] == '-m', line
            module = importlib.util.find_spec(words[2])
            assert module is not None and module.origin is not None, line
            assert "__name__ == '__main__'" in Path(module.origin).read_text(), line
        elif program == '.venv/bin/piperack':
            assert words[1] in COMMANDS or words[1].startswith('-'), line
        else:
            assert program.removeprefix('.venv/bin/') in scripts, line


@pytest.mark.parametrize('doc', sorted(DOCS))
def test_every_repository_path_exists(doc):
    paths = set(re.findall(r'\b(?:config|scripts|docs|tests|urdf|docker)/[\w./-]*', DOCS[doc]))
    missing = sorted(p for p in (p.rstrip('.') for p in paths) if not (ROOT / p).exists())
    assert missing == []
