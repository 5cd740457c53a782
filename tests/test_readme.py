"""README.md stays true: its layout table covers every package, and every name, command and path it
shows exists (the commands themselves are what the rest of the suite runs)."""
from __future__ import annotations

import importlib
import importlib.util
import re
import shlex
from pathlib import Path

import pytest

from piperack.cli.main import COMMANDS

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / 'README.md').read_text()
PACKAGE = ROOT / 'src' / 'piperack'


def _section(title: str) -> str:
    start = README.index(f'\n## {title}\n')
    end = README.find('\n## ', start + 1)
    return README[start:end if end >= 0 else len(README)]


def _layout_paths() -> list[Path]:
    """The paths of the layout table's first column; ``bag/`` after ``src/piperack/bridge/`` is a sibling."""
    paths = []
    for row in _section('Layout').splitlines():
        if not row.startswith('| `'):
            continue
        cell = row.split('|')[1]
        first: Path | None = None
        for entry in re.findall(r'`([^`]+)`', cell):
            path = ROOT / entry if first is None else first.parent / entry
            first = first or path
            paths.append(path)
    return paths


def _code_lines() -> list[str]:
    blocks = re.findall(r'^```[a-z]*\n(.*?)^```', README, flags=re.S | re.M)
    return [line.split('#')[0].strip() for block in blocks for line in block.splitlines() if line.strip()]


def test_layout_table_lists_every_package_and_only_what_exists():
    listed = _layout_paths()
    assert listed, 'no layout table found'
    missing = [str(p.relative_to(ROOT)) for p in listed if not p.exists()]
    assert missing == []
    packages = sorted(p.parent for p in PACKAGE.glob('*/__init__.py'))
    unlisted = [str(p.relative_to(ROOT)) for p in packages if p not in listed]
    assert unlisted == []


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


@pytest.mark.parametrize('dotted', sorted(set(re.findall(r'\bpiperack(?:\.[A-Za-z_]\w*)+', README))))
def test_every_dotted_name_exists(dotted):
    _resolve(dotted)


def test_every_command_in_a_code_block_exists():
    scripts = {line.split('=')[0].strip() for line in (ROOT / 'setup.cfg').read_text().splitlines()
               if '= piperack.' in line}
    lines = _code_lines()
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


def test_every_repository_path_exists():
    paths = set(re.findall(r'\b(?:config|scripts|docs|tests|urdf|docker)/[\w./-]*', README))
    missing = sorted(p for p in (p.rstrip('.') for p in paths) if not (ROOT / p).exists())
    assert missing == []
