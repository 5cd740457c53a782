"""Scenario files: loading, ``--set key=value`` overrides, strict validation, the effective file.

A scenario is one ROS 2 parameter file (``/**`` shared block + one block per node).  Which nodes run
is the set of node blocks present.  The sections each node reads are its dataclasses in
:mod:`piperack.nodes.sections`; the launcher builds every section of every node before starting
anything, so a typo or a wrong type fails at once, naming the file and the key.

Override keys (``--set``) are dotted paths, resolved in this order:
1. ``<block>.<path>`` where ``<block>`` is a node name of the file or ``/**``: that block only;
2. ``<path>`` present in the file: every block where it is present;
3. ``<path>`` valid for a section some node reads but absent from the file (its default applies):
   the block that already holds the section, else the single node reading it, else ``/**``.
4. ``description.<path>``: the robot and rack description's ``<path>`` for this run's world only
   (piperack.launch.description: checked against the description's schema here, its values when
   the effective scenario is prepared, applied when the launcher writes RUN_DIR/world).
Anything else is an unknown key (with the closest known keys suggested).  Values are YAML scalars or
lists (``true``, ``0.3``, ``[1.0, 2.0]``).
"""
from __future__ import annotations

import copy
import dataclasses
import difflib
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import yaml

from piperack import interface
from piperack.core import config
from piperack.core.config import SHARED_NODE, ConfigError
from piperack.interface import RunParams
from piperack.launch import description
from piperack.nodes.sections import NODE_SECTIONS

RUN_SECTION = 'run'
# ROS' own parameter, allowed at the top of any block.
ROS_PARAMETERS = frozenset({'use_sim_time'})


def node_sections(node: str) -> dict[str | None, type] | None:
    """The sections ``node`` reads (:data:`piperack.nodes.sections.NODE_SECTIONS`), or None if it declares
    none."""
    sections = NODE_SECTIONS.get(node)
    return dict(sections) if sections is not None else None


@dataclass(frozen=True)
class Scenario:
    path: Path
    blocks: dict[str, dict[str, Any]]
    overrides: dict[str, Any] = field(default_factory=dict)

    @property
    def nodes(self) -> list[str]:
        """The nodes to start, in start order."""
        return [n for n in interface.NODE_MODULES if n in self.blocks]

    def parameters(self, node: str) -> dict[str, Any]:
        return config.merge(self.blocks.get(SHARED_NODE, {}), self.blocks.get(node, {}))

    def run_params(self) -> RunParams:
        params = self.blocks.get(SHARED_NODE, {})
        if RUN_SECTION not in params:
            raise ConfigError(f'{self.path}: {SHARED_NODE}.{RUN_SECTION}: required section is missing '
                              f'(e.g. run: {{duration: 30.0}})')
        return config.build(RunParams, params[RUN_SECTION], f'{self.path}: {RUN_SECTION}')

    def text(self, namespace: str = '') -> str:
        """The effective scenario as a ROS 2 parameter file; under ``namespace`` (``/robot1``) the node
        blocks are keyed by the nodes' full names, as rcl matches them (``/**`` stays as it is)."""
        def key(name: str) -> str:
            return f'{namespace}/{name}' if namespace and name != SHARED_NODE else name
        body = {key(name): {'ros__parameters': config.to_dict(params)} for name, params in self.blocks.items()}
        return yaml.safe_dump(body, sort_keys=False, default_flow_style=None)

    def write(self, path: Path, namespace: str = '') -> Path:
        path.write_text(f'# effective scenario: {self.path.name} with overrides {self.overrides}\n'
                        + self.text(namespace))
        return path


def load_scenario(path: str | Path) -> Scenario:
    """Read and check a scenario file: known node blocks only, the required nodes present."""
    path = Path(path)
    blocks = config.read_parameter_file(path)
    unknown = sorted(set(blocks) - set(interface.NODE_MODULES) - {SHARED_NODE})
    if unknown:
        raise ConfigError(f'{path}: unknown node block "{unknown[0]}" (nodes: {", ".join(interface.NODE_MODULES)})')
    missing = [n for n in interface.REQUIRED_NODES if n not in blocks]
    if missing:
        raise ConfigError(f'{path}: node block "{missing[0]}" is missing (every scenario runs '
                          f'{", ".join(interface.REQUIRED_NODES)})')
    scenario = Scenario(path, blocks)
    scenario.run_params()
    return scenario


# ---------------------------------------------------------------- overrides

def parse_assignment(text: str) -> tuple[str, Any]:
    """``key=value`` -> (key, YAML value)."""
    key, sep, raw = text.partition('=')
    key = key.strip()
    if not sep or not key or any(not part for part in key.split('.')):
        raise ConfigError(f'--set {text!r}: expected KEY=VALUE with a dotted KEY (e.g. mpc.use_arm_force=false)')
    try:
        value = yaml.safe_load(raw) if raw.strip() else ''
    except yaml.YAMLError as exc:
        raise ConfigError(f'--set {text!r}: value is not valid YAML: {config.yaml_problem(exc)}') from exc
    if isinstance(value, Mapping):
        raise ConfigError(f'--set {text!r}: set one key at a time, not a mapping')
    return key, value


def _schema_has(cls: type, parts: list[str]) -> bool:
    if not dataclasses.is_dataclass(cls):
        return False
    hints = typing.get_type_hints(cls)
    if parts[0] not in hints:
        return False
    if len(parts) == 1:
        return True
    return _schema_has(hints[parts[0]], parts[1:])


def schema_keys(cls: type, prefix: str) -> list[str]:
    """The dotted leaf keys of dataclass ``cls``, each after ``prefix``."""
    hints = typing.get_type_hints(cls)
    out = []
    for name, tp in hints.items():
        if dataclasses.is_dataclass(tp):
            out += schema_keys(tp, f'{prefix}{name}.')
        else:
            out.append(prefix + name)
    return out


def _has_path(tree: Mapping[str, Any], parts: list[str]) -> bool:
    node: Any = tree
    for part in parts:
        if not isinstance(node, Mapping) or part not in node:
            return False
        node = node[part]
    return not isinstance(node, Mapping)


def _set_path(tree: dict[str, Any], parts: list[str], value: Any) -> None:
    for part in parts[:-1]:
        tree = tree.setdefault(part, {})
        if not isinstance(tree, dict):
            raise ConfigError(f'{".".join(parts)}: "{part}" is a value, not a section')
    tree[parts[-1]] = value


def _owners(scenario: Scenario, parts: list[str]) -> list[tuple[str, list[str]]]:
    """(block, path) where a key absent from the file belongs, by the nodes' schemas."""
    section, rest = parts[0], parts[1:]
    readers, wholes = [], []
    for node in scenario.nodes:
        sections = node_sections(node) or {}
        if None in sections and _schema_has(sections[None], parts):
            wholes.append((node, parts))
        if rest and section in sections and _schema_has(sections[section], rest):
            readers.append(node)
    if wholes:
        return wholes
    if not readers:
        return []
    holders = [b for b, tree in scenario.blocks.items() if section in tree and (b == SHARED_NODE or b in readers)]
    block = holders[0] if holders else (readers[0] if len(readers) == 1 else SHARED_NODE)
    return [(block, parts)]


def apply_overrides(scenario: Scenario, assignments: list[str]) -> Scenario:
    """The scenario with every ``key=value`` applied (see the module docstring for key resolution)."""
    blocks = copy.deepcopy(scenario.blocks)
    applied = dict(scenario.overrides)
    for text in assignments:
        key, value = parse_assignment(text)
        if description.is_description_key(key):   # the run's world, written by the launcher
            description.check_key(key)
            applied.pop(key, None)                 # the last value wins, in the order given
            applied[key] = value
            continue
        parts = key.split('.')
        targets: list[tuple[str, list[str]]] = []
        if parts[0] in blocks and len(parts) > 1:
            targets = [(parts[0], parts[1:])]
        else:
            targets = [(b, parts) for b, tree in blocks.items() if _has_path(tree, parts)]
        if not targets:
            targets = _owners(scenario, parts)
        if not targets:
            raise ConfigError(f'--set {key}: unknown key in {scenario.path.name}{_suggest(scenario, key)}')
        for block, path in targets:
            _set_path(blocks[block], path, value)
        applied[key] = value
    return Scenario(scenario.path, blocks, applied)


def known_keys(scenario: Scenario) -> list[str]:
    keys = set()
    for block, tree in scenario.blocks.items():
        keys.update(config.flatten(tree))
    for node in scenario.nodes:
        for section, cls in (node_sections(node) or {}).items():
            keys.update(schema_keys(cls, '' if section is None else f'{section}.'))
    return sorted(keys | set(description.known_keys()))


def _suggest(scenario: Scenario, key: str) -> str:
    close = difflib.get_close_matches(key, known_keys(scenario), n=3, cutoff=0.5)
    return f' (did you mean {", ".join(close)}?)' if close else ' (see the scenario file for its keys)'


# ---------------------------------------------------------------- validation

def validate(scenario: Scenario) -> dict[str, dict[str | None, Any]]:
    """Build every section of every node strictly; returns node -> section -> dataclass.

    A section present in the file that no running node reads is an error (a misspelt section would
    otherwise be ignored silently).
    """
    built: dict[str, dict[str | None, Any]] = {}
    used: set[tuple[str, str]] = set()
    for node in scenario.nodes:
        sections = node_sections(node)
        built[node] = {}
        params = scenario.parameters(node)
        if sections is None:  # a node validating its own parameters at start-up
            used.update((node, s) for s in params)
            continue
        sections = dict(sections)
        whole = sections.pop(None, None)
        if whole is not None:
            own = scenario.blocks.get(node, {})
            built[node][None] = config.build(whole, own, f'{scenario.path}: {node}')
            used.update((node, s) for s in own)
        for section, cls in sections.items():
            where = f'{scenario.path}: {node}.{section}'
            value = params.get(section, {})
            if not isinstance(value, Mapping):
                raise ConfigError(f'{where}: expected a mapping, got {value!r}')
            built[node][section] = config.build(cls, value, where)
            used.add((node, section))
    for block, tree in scenario.blocks.items():
        for section in tree:
            readers = scenario.nodes if block == SHARED_NODE else [block]
            if section not in ROS_PARAMETERS and not any((n, section) in used for n in readers):
                raise ConfigError(f'{scenario.path}: {block}.{section}: unknown key (read by no node of '
                                  f'this scenario)')
    scenario.run_params()
    return built
