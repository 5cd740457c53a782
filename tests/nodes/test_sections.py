"""NODE_SECTIONS lists exactly the sections each node loads, with the dataclasses it loads them as."""
from __future__ import annotations

import ast
import dataclasses
import importlib.util
import typing

import pytest

from piperack import interface
from piperack.core.case2 import Case2Config
from piperack.interface import RunParams
from piperack.nodes.sections import NODE_SECTIONS


def loaded_sections(node: str) -> dict[str, str]:
    """{section: dataclass name} of every ``common.load_section(self, Cls, 'section')`` in the node's module."""
    spec = importlib.util.find_spec(interface.NODE_MODULES[node])   # its source, not imported
    assert spec is not None and spec.origin is not None
    with open(spec.origin) as source:
        tree = ast.parse(source.read())
    found = {}
    for call in ast.walk(tree):
        if (isinstance(call, ast.Call) and isinstance(call.func, ast.Attribute) and call.func.attr == 'load_section'):
            cls, section = call.args[1], call.args[2]
            assert isinstance(cls, ast.Name) and isinstance(section, ast.Constant), ast.unparse(call)
            found[section.value] = cls.id
    return found


@pytest.mark.parametrize('node', [n for n in interface.NODE_MODULES if n != interface.PLANNER])
def test_a_node_loads_exactly_its_listed_sections(node):
    listed = {section: cls.__name__ for section, cls in NODE_SECTIONS.get(node, {}).items()}
    assert loaded_sections(node) == listed


def test_the_planner_reads_its_block_and_the_scenario_as_listed():
    """The planner loads its file with core.case2.load_case2_config (its block, and /**.scenario), and
    the run's world from /**.run."""
    hints = typing.get_type_hints(Case2Config)
    fields = {f.name: hints[f.name] for f in dataclasses.fields(Case2Config)}
    assert NODE_SECTIONS[interface.PLANNER] == {None: fields['node'], 'scenario': fields['scenario'],
                                                'run': RunParams}
    assert loaded_sections(interface.PLANNER) == {'run': 'RunParams'}
