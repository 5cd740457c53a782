"""Docs that a test keeps true: every command README.md and docs/*.md show is checked against the code.

A command is a ``piperack VERB ...``, ``python -m piperack.MODULE ...`` or ``make TARGET`` line of a
fenced block, or an inline code span that starts with one.  For each: the verb exists (piperack.cli.main
COMMANDS), its sub-verb too where the verb takes one of a fixed set (``bag augment``), the module can be
imported, the make target is in the Makefile; every ``--flag`` it uses is one its parser lists in
``--help`` (run once per verb or module, only where a flag is used).  Every repository path the doc
names (under config/, docs/, urdf/, bags/samples/; in commands, code and prose) exists.  Placeholders
(``BAG``, ``config/<file>``, ``...``) are not paths; a fenced block after the line
``<!-- illustrative -->`` is not checked (docs/README.md).
"""
from __future__ import annotations

import functools
import importlib.util
import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from piperack.cli.main import COMMANDS

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / 'README.md', *sorted((ROOT / 'docs').glob('*.md'))]
ILLUSTRATIVE = '<!-- illustrative -->'
# A repository path: one of these folders (bags/samples: the committed sample) at a word's start.
PATH = re.compile(r'(?<![\w./-])(?:config|docs|urdf|bags/samples)/[^\s`\'"(),;\]|]*')
PLACEHOLDER = re.compile(r'[<>*{}]|\.\.\.')
FENCE = re.compile(r'^\s*```')
# Where a command starts: the program (a path before it allowed), not a word inside another one.
START = re.compile(r'(?:(?<=^)|(?<=[\s(;&|]))(?:\S*/)?'
                   r'(?:piperack\s+[A-Za-z]|python3?\s+-m\s+piperack\b|make\s+[A-Za-z])')
COMMENT = re.compile(r'(?:^|\s)#.*$')
FLAG = re.compile(r'--[A-Za-z0-9][\w-]*')
# After these the words are another program's (the ROS arguments of a node, the command of deploy exec).
END_OF_FLAGS = ('--', '--ros-args')


@dataclass(frozen=True)
class Command:
    """One command as a doc shows it: where (for the failure message) and its text."""

    doc: str
    line: int
    text: str


def _lines(text: str) -> list[tuple[int, str, bool]]:
    """(line number, line, whether in a fenced block) of every line a check reads: the fences and the
    blocks marked illustrative are left out."""
    out, block, skip, previous = [], False, False, ''
    for number, line in enumerate(text.splitlines(), start=1):
        if FENCE.match(line):
            block, skip = not block, (not block) and previous.strip() == ILLUSTRATIVE
        elif not (block and skip):
            out.append((number, line, block))
        if line.strip():
            previous = line
    return out


def _inline_commands(doc: str, lines: list[tuple[int, str, bool]]) -> list[Command]:
    """Inline code spans of the prose (they may wrap over lines) that start with a command."""
    prose = {number: line for number, line, block in lines if not block}
    text = '\n'.join(prose.get(n, '') for n in range(1, max(prose, default=0) + 1))
    out = []
    for span in re.finditer(r'`([^`]+)`', text):
        words = ' '.join(span.group(1).split())
        if START.match(words):
            out.append(Command(doc, text.count('\n', 0, span.start()) + 1, words))
    return out


def commands(doc: str, text: str) -> list[Command]:
    """Every command of a Markdown document: fenced-block lines (continuations joined, comments cut)
    and inline code spans."""
    lines = _lines(text)
    found, pending, pending_line = [], '', 0
    for number, line, block in lines:
        if not block:
            continue
        pending, pending_line = pending + ' ' + line.rstrip(), pending_line or number
        if pending.endswith('\\'):
            pending = pending[:-1]
            continue
        code = ' '.join(COMMENT.sub('', pending).split())
        start = START.search(code)
        if start:   # what comes before (environment variables, nice) is not the command's
            found.append(Command(doc, pending_line, code[start.start():]))
        pending, pending_line = '', 0
    return found + _inline_commands(doc, lines)


def repo_paths(text: str) -> list[str]:
    """The repository paths ``text`` names; placeholders (``config/<file>``, ``config/sweeps/*.yaml``,
    ``bags/OLD_BAG``: not under a checked prefix) are not, nor a path inside another (``a/docs/x``)."""
    return [p.rstrip('.:') for p in PATH.findall(text) if not PLACEHOLDER.search(p)]


def _words(text: str) -> list[str]:
    try:
        return shlex.split(text)
    except ValueError:   # an unbalanced quote in prose-like text: plain words will do
        return text.split()


@dataclass(frozen=True)
class Usage:
    """What a parser's ``--help`` lists: its long flags, and the fixed choices of its first positional."""

    flags: frozenset[str]
    choices: tuple[str, ...]


def _parse_help(text: str) -> Usage:
    """The usage block lists every option (the first long name of each), the option lines every alias;
    the first ``{a,b}`` of the usage once its optional groups are taken out is the first positional's."""
    usage = text.split('\n\n', 1)[0]
    options = [re.split(r'\s{2,}', line.strip(), maxsplit=1)[0] for line in text.splitlines()
               if line.lstrip().startswith('-')]
    positionals = usage
    while (shorter := re.sub(r'\[[^\[\]]*\]', '', positionals)) != positionals:   # optional groups out
        positionals = shorter
    choices = re.search(r'\{([\w,-]+)\}', positionals)   # of the first positional, not of an option
    return Usage(frozenset(FLAG.findall(usage + ' ' + ' '.join(options))),
                 tuple(choices.group(1).split(',')) if choices else ())


@functools.cache
def usage(program: tuple[str, ...]) -> Usage:
    """``--help`` of a verb (``('run',)``, ``('bag', 'augment')``) or a module (``('-m', 'piperack.x')``)."""
    argv = [*program, '--help'] if program[0] == '-m' else ['-m', 'piperack.cli.main', *program, '--help']
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / 'src'), os.environ.get('PYTHONPATH', '')]))
    proc = subprocess.run([sys.executable, *argv], capture_output=True, text=True, timeout=300, cwd=ROOT, env=env)
    assert proc.returncode == 0, f'{" ".join(argv)}: exit {proc.returncode}\n{proc.stderr}'
    return _parse_help(proc.stdout)


@functools.cache
def make_targets() -> frozenset[str]:
    return frozenset(re.findall(r'^([\w-]+):', (ROOT / 'Makefile').read_text(), flags=re.M))


def _flags(words: list[str]) -> list[str]:
    """The long flags of a command's arguments (``[--json | --plot]`` and ``--set=X`` included), up to
    the words that are another program's."""
    out = []
    for word in words:
        if word in END_OF_FLAGS:
            break
        out += FLAG.findall(word)
    return out


def _program(words: list[str]) -> tuple[tuple[str, ...], list[str], list[str]]:
    """(the program whose --help lists the flags, the arguments after it, problems found on the way)."""
    if words[0].endswith('python') or words[0].endswith('python3'):
        module = words[2]
        if importlib.util.find_spec(module) is None:
            return (), [], [f'no module {module}']
        return ('-m', module), words[3:], []
    verb, rest = words[1], words[2:]
    if verb not in COMMANDS:
        return (), [], [f'no verb "{verb}" (piperack.cli.main COMMANDS)']
    if not rest or rest[0].startswith('-') or not usage((verb,)).choices:
        return (verb,), rest, []
    sub = rest[0]
    if sub.isupper() or sub == '...':   # a placeholder: the verb's own flags are what can be checked
        return (verb,), rest, []
    if sub not in usage((verb,)).choices:
        return (), [], [f'"{verb} {sub}": not one of {", ".join(usage((verb,)).choices)}']
    return (verb, sub), rest[1:], []


def problems(command: Command) -> list[str]:
    """What of ``command`` the code does not have: its verb, sub-verb, module, make target, flags."""
    words = _words(command.text)
    if any(part.isupper() for part in re.split(r'[.]', words[2 if words[1] == '-m' else 1])):
        return []   # a placeholder for any verb, module or target (docs/README.md): nothing to check
    if words[0] == 'make':
        return [] if words[1] in make_targets() else [f'no make target "{words[1]}"']
    program, rest, found = _program(words)
    if found:
        return found
    flags = _flags(rest)
    if flags:
        found += [f'{" ".join(program)}: no flag {flag}' for flag in flags if flag not in usage(program).flags]
    return found


def doc_problems(doc: str, text: str) -> list[str]:
    """Every command's problems, then every named file that does not exist (in commands and prose)."""
    found = [f'{c.doc}:{c.line}: `{c.text}`: {p}' for c in commands(doc, text) for p in problems(c)]
    return found + [f'{doc}:{number}: no file {path}' for number, line, _ in _lines(text)
                    for path in repo_paths(line) if not (ROOT / path).exists()]


@pytest.mark.parametrize('doc', DOCS, ids=lambda path: str(path.relative_to(ROOT)))
def test_every_command_of_the_doc_exists_with_its_flags_and_files(doc):
    name = str(doc.relative_to(ROOT))
    found = commands(name, doc.read_text())
    assert found or name not in ('README.md', 'docs/VIEWING.md'), 'no command found: is the extraction broken?'
    assert doc_problems(name, doc.read_text()) == []


# -- the check itself, on small synthetic documents -----------------------------------------------------

SYNTHETIC = """# A doc

```
piperack run config/case2_inspection.yaml --duration 2 --foxglove 0   # a comment --not-a-flag
.venv/bin/piperack bag augment bags/samples/case2_excerpt --out out/x
ROS_DOMAIN_ID=3 nice -n 19 python -m piperack.bench.viewer_bench --quick \\
    --ros-only
make test
```

Inline: `piperack foxglove --port 8765
--address 0.0.0.0`, `piperack analyze BAG --video [--fps 25]`, `piperack run ... --foxglove [PORT]`,
and `from piperack.core import mpc` is no command.

<!-- illustrative -->
```
piperack run SCENARIO --no-such-flag
```
"""


def test_commands_are_found_in_blocks_continuations_and_wrapped_inline_spans():
    found = commands('doc.md', SYNTHETIC)
    assert [c.text for c in found] == [
        'piperack run config/case2_inspection.yaml --duration 2 --foxglove 0',
        '.venv/bin/piperack bag augment bags/samples/case2_excerpt --out out/x',
        'python -m piperack.bench.viewer_bench --quick --ros-only',
        'make test',
        'piperack foxglove --port 8765 --address 0.0.0.0',
        'piperack analyze BAG --video [--fps 25]',
        'piperack run ... --foxglove [PORT]',
    ]
    assert [c.line for c in found] == [4, 5, 6, 8, 11, 12, 12]
    assert doc_problems('doc.md', SYNTHETIC) == []


@pytest.mark.parametrize('command, problem', [
    ('piperack run config/case2_inspection.yaml --no-such-flag', 'run: no flag --no-such-flag'),
    ('piperack bag augment BAG --fps 3', 'bag augment: no flag --fps'),
    ('piperack bag shrink BAG', '"bag shrink": not one of augment'),
    ('piperack teleport --fast', 'no verb "teleport" (piperack.cli.main COMMANDS)'),
    ('python -m piperack.bench.no_such_bench', 'no module piperack.bench.no_such_bench'),
    ('python -m piperack.bench.viewer_bench --slowly', '-m piperack.bench.viewer_bench: no flag --slowly'),
    ('make deploy-everything', 'no make target "deploy-everything"'),
])
def test_a_flag_file_verb_module_or_target_that_does_not_exist_is_reported(command, problem):
    assert doc_problems('doc.md', f'```\n{command}\n```\n') == [f'doc.md:2: `{command}`: {problem}']
    assert doc_problems('doc.md', f'See `{command}`.\n') == [f'doc.md:1: `{command}`: {problem}']


@pytest.mark.parametrize('text, path', [
    ('```\npiperack run config/no_such_scenario.yaml --duration 1\n```\n', 'config/no_such_scenario.yaml'),
    ('```\npiperack bag augment BAG --urdf=urdf/gone.urdf\n```\n', 'urdf/gone.urdf'),
    ('The layout (`docs/foxglove/gone.json`).\n', 'docs/foxglove/gone.json'),
    ('```\nload("config/case1.yaml")\n```\n', 'config/case1.yaml'),
])
def test_a_named_file_that_does_not_exist_is_reported_in_commands_code_and_prose(text, path):
    line = 2 if text.startswith('```') else 1
    assert doc_problems('doc.md', text) == [f'doc.md:{line}: no file {path}']


def test_placeholders_and_paths_of_other_repositories_are_not_files():
    text = 'See `config/<file>`, config/sweeps/*.yaml, `bags/OLD_BAG`, ws-protocol/docs/spec.md, docs/...\n'
    assert repo_paths(text) == []


def test_a_placeholder_verb_module_or_target_is_not_checked():
    text = 'Run `piperack VERB --any`, `python -m piperack.MODULE --any` or `make TARGET`.\n'
    assert len(commands('doc.md', text)) == 3 and doc_problems('doc.md', text) == []


def test_an_illustrative_block_is_not_checked_and_the_marker_covers_only_the_next_block():
    bad = '```\npiperack run config/mine.yaml --no-such-flag\n```\n'
    assert doc_problems('doc.md', f'{ILLUSTRATIVE}\n\n{bad}') == []
    assert len(doc_problems('doc.md', f'{ILLUSTRATIVE}\n```\nmake test\n```\n{bad}')) == 2
