"""``--set description.KEY=VALUE``: a run's robot and rack differ from the description file's.

The description file (``scenario.description_file``, config/robot.yaml) holds the robot and the pipe
rack under ``/**``; a key ``description.<path>`` overrides ``<path>`` of it (``rack.inspected.center``,
``rack.inspected.radius``, ``rack.support.radius``, ``robot.arm.module_limit``, ...) for one run only.
The launcher applies the overrides when it writes the run's world (RUN_DIR/world: the description and
the two URDFs generated from it, piperack.launch.feasibility.write_run_world); the checkout's config/
and urdf/ are never written.  Two keys place the inspected pipe relative to the support pipe, as a
rack is measured:

- ``description.rack.inspected.spacing``: the support pipe's centre y minus the inspected pipe's [m]
  (the paper's rack: 0.48; the inspected pipe is on the -y side, where the arm reaches);
- ``description.rack.inspected.height_offset``: the inspected pipe's centre z minus the support
  pipe's [m] (the paper's: 0).

They are applied after the other keys (relative to the support pipe as overridden) and cannot be set
together with ``description.rack.inspected.center``.  Keys are checked against the description's
schema (piperack.core.params.Description: an unknown key is one line naming it, with the closest
known keys), values by building the overridden description strictly, before anything is written.
"""
from __future__ import annotations

import copy
import difflib
from pathlib import Path
from typing import Any, Mapping

import yaml

from piperack import resources
from piperack.core import config
from piperack.core.config import SHARED_NODE, ConfigError
from piperack.core.params import Description

PREFIX = 'description'
SPACING = 'rack.inspected.spacing'
HEIGHT_OFFSET = 'rack.inspected.height_offset'
INSPECTED_CENTER = 'rack.inspected.center'
RELATIVE = (SPACING, HEIGHT_OFFSET)


def is_description_key(key: str) -> bool:
    return key.split('.', 1)[0] == PREFIX


def known_keys() -> list[str]:
    """Every ``description.`` key: the description's leaves and the two relative placements."""
    from piperack.launch.scenario import schema_keys  # scenario imports this module

    return sorted([*schema_keys(Description, f'{PREFIX}.'), *(f'{PREFIX}.{k}' for k in RELATIVE)])


def check_key(key: str) -> None:
    """ConfigError (one line, the closest known keys) unless ``key`` is a ``description.`` key."""
    if key in known_keys():
        return
    close = difflib.get_close_matches(key, known_keys(), n=3, cutoff=0.5)
    hint = f' (did you mean {", ".join(close)}?)' if close else f' (keys: {PREFIX}.robot.*, {PREFIX}.rack.*)'
    raise ConfigError(f'--set {key}: unknown key of the robot and rack description{hint}')


def overrides_of(overrides: Mapping[str, Any]) -> dict[str, Any]:
    """The description's overrides among a scenario's (``--set`` key -> value), keyed by their path in
    the description (``rack.inspected.radius``), in the order they were given."""
    return {key.split('.', 1)[1]: value for key, value in overrides.items() if is_description_key(key)}


def source_of(scenario_path: Path, shared: Mapping[str, Any]) -> Path:
    """The description file a scenario names (``scenario.description_file`` of its ``/**`` block,
    relative to the scenario's file; config/robot.yaml's name by default)."""
    described = shared.get('scenario', {})
    name = described.get('description_file') if isinstance(described, Mapping) else None
    return Path(scenario_path).parent / (name if isinstance(name, str) else resources.DESCRIPTION_FILE)


def _set(tree: dict[str, Any], path: str, value: Any) -> None:
    *parents, leaf = path.split('.')
    for part in parents:
        tree = tree.setdefault(part, {})
    tree[leaf] = value


def apply(parameters: Mapping[str, Any], overrides: Mapping[str, Any], where: str) -> dict[str, Any]:
    """The description's ``/**`` parameters with ``overrides`` (path -> value) applied."""
    out = copy.deepcopy(dict(parameters))
    if INSPECTED_CENTER in overrides and any(k in overrides for k in RELATIVE):
        raise ConfigError(f'{where}: --set {PREFIX}.{INSPECTED_CENTER} and --set {PREFIX}.{SPACING} / '
                          f'{HEIGHT_OFFSET} both place the inspected pipe: set one')
    for path, value in overrides.items():
        if path not in RELATIVE:
            _set(out, path, value)
    relative = {k: overrides[k] for k in RELATIVE if k in overrides}
    if relative:
        built = config.build(Description, {k: out[k] for k in ('robot', 'rack') if k in out}, f'{where}: ')
        support, inspected = built.rack.support.center, list(built.rack.inspected.center)
        for path, index, sign in ((SPACING, 0, -1.0), (HEIGHT_OFFSET, 1, 1.0)):
            if path in relative:
                value = relative[path]
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise ConfigError(f'{where}: --set {PREFIX}.{path}: expected a number, got {value!r}')
                inspected[index] = float(support[index]) + sign * float(value)
        _set(out, INSPECTED_CENTER, inspected)
    return out


def described(source: Path, overrides: Mapping[str, Any]) -> tuple[str, Description]:
    """The text of the run's description file (``source`` itself, byte for byte, without overrides)
    and the description it holds; ConfigError when an overridden value is out of its range."""
    text = Path(source).read_text()
    where = f'{Path(source).name} with --set {PREFIX}.*'
    if not overrides:
        return text, build(config.node_parameters(source, SHARED_NODE), where)
    blocks = yaml.safe_load(text)
    shared = blocks[SHARED_NODE]['ros__parameters']
    shared.update(apply(shared, overrides, where))
    changed = ', '.join(f'{PREFIX}.{k}={v!r}' for k, v in overrides.items())
    header = f'# {Path(source).name} with the run\'s overrides: {changed}\n'
    return header + yaml.safe_dump(blocks, sort_keys=False, default_flow_style=None), build(shared, where)


def build(parameters: Mapping[str, Any], where: str) -> Description:
    """The description of ``/**`` parameters, strictly, with the rack's two pipes apart."""
    desc = config.build(Description, {k: parameters[k] for k in ('robot', 'rack') if k in parameters}, f'{where}: ')
    support, inspected = desc.rack.support, desc.rack.inspected
    apart = ((support.center[0] - inspected.center[0]) ** 2 + (support.center[1] - inspected.center[1]) ** 2) ** 0.5
    if apart <= support.radius + inspected.radius:
        raise ConfigError(f'{where}: rack: the pipes overlap (centres {apart:.4f} m apart, radii '
                          f'{support.radius:g} + {inspected.radius:g} m)')
    return desc
