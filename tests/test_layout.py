"""Repository layout rules that keep the suite collectable and the tree as the users asked for."""
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_test_module_basenames_are_unique():
    """pytest's default import mode imports test modules by basename: duplicates fail collection."""
    names = Counter(p.name for p in (ROOT / 'tests').rglob('test_*.py'))
    assert [n for n, c in names.items() if c > 1] == []


def test_top_level_layout():
    for entry in ('src', 'config', 'urdf', 'bags', 'tests', 'docker', 'README.md', 'Makefile', 'package.xml',
                  'setup.py', 'setup.cfg', 'resource/piperack', '.ci/run'):
        assert (ROOT / entry).exists(), entry
