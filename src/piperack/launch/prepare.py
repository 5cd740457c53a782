"""Preparing a run of ``piperack run``: its options, the effective scenario, its ROS domain and hosts.

Everything here happens before any process starts, and every error is a ConfigError: the scenario
file with the bridge's and the recorder's blocks for --bridge and --bag-dir, the ``--set`` overrides
and --duration/--mode, values two nodes must agree on, the run's name and directory, the default ROS
domain and the deployment of a multi-host run.
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from piperack import interface
from piperack.core import config, parameters
from piperack.core.config import ConfigError
from piperack.deploy.spec import Deployment, load_deployment
from piperack.launch import description
from piperack.launch import scenario as scn


@dataclass
class RunOptions:
    scenario: Path
    overrides: list[str] = field(default_factory=list)
    changes: list[str] = field(default_factory=list)   # live parameter changes at sim times (--set-at)
    mode: str | None = None
    duration: float | None = None
    bag_dir: Path | None = None
    bridge: Path | None = None
    run_dir: Path | None = None
    domain_id: int | None = None
    deployment: Path | None = None
    host: str | None = None
    progress: Callable[..., None] | None = None   # (sim t, duration, real-time factor, final)
    say: Callable[[str], None] = print
    restart: tuple[str, ...] = ()                 # nodes restarted when they die mid-run (--restart)
    namespace: str = ''                           # every topic of the run under /<namespace>/ (--namespace)
    foxglove: int | None = None                   # the Foxglove live view's WebSocket port (--foxglove)
    allow_parameters: bool = False                # the live view offers the nodes' parameters (--allow-parameters)


def prepare(options: RunOptions) -> scn.Scenario:
    """The effective scenario: file (+ the bridge's block for --bridge) + --set + --duration/--mode,
    the recorder's block for --bag-dir (bag BAG_DIR/<scenario>-<time>-<pid>), validated (ConfigError, as
    is a --run-dir or --bag-dir that cannot be a directory)."""
    for given, what in ((options.run_dir, '--run-dir'), (options.bag_dir, '--bag-dir')):
        if given is not None:
            config.check_output_dir(Path(given), what)
    assignments = list(options.overrides)
    if options.duration is not None:
        assignments.append(f'run.duration={options.duration!r}')
    if options.mode is not None:
        assignments.append(f'run.mode={options.mode}')
    scenario = scn.load_scenario(options.scenario)
    if options.bridge is not None:  # the bridge's block from its own file, before the overrides
        bridge = config.read_parameter_file(options.bridge).get(interface.BRIDGE)
        if bridge is None:
            raise ConfigError(f'{options.bridge}: no "{interface.BRIDGE}" block')
        scenario.blocks[interface.BRIDGE] = config.merge(bridge, scenario.blocks.get(interface.BRIDGE, {}))
    scenario = scn.apply_overrides(scenario, assignments)
    if options.bag_dir is not None:
        plant = scenario.parameters(interface.PLANT).get('plant', {})
        scenario.blocks[interface.RECORDER] = {
            **scenario.blocks.get(interface.RECORDER, {}),
            'bag_path': str((Path(options.bag_dir) / run_name(options.scenario)).resolve()),
            'scenario': scenario.path.name, 'overrides': json.dumps(scenario.overrides),
            'seed': int(plant.get('noise', {}).get('seed', 0))}
    if options.allow_parameters and options.foxglove is None:
        raise ConfigError('--allow-parameters needs --foxglove (the parameters are offered by the live view)')
    if options.foxglove is not None:
        scenario.blocks[interface.FOXGLOVE] = {**scenario.blocks.get(interface.FOXGLOVE, {}), 'port': options.foxglove,
                                               'allow_parameters': options.allow_parameters}
    shared = scenario.blocks.setdefault(scn.SHARED_NODE, {})
    # The effective scenario lives in RUN_DIR: keep file references relative to the original file.
    described = shared.get('scenario', {})
    if isinstance(described, dict) and isinstance(described.get('description_file'), str):
        described['description_file'] = str((scenario.path.parent / described['description_file']).resolve())
    _check_description(scenario, shared)
    run = shared.setdefault(scn.RUN_SECTION, {})
    run['nodes'] = scenario.nodes + [interface.LAUNCHER]
    if options.changes:
        run['changes'] = [*run.get('changes', []), *options.changes]
    built = scn.validate(scenario)
    _check_agreement(scenario, built)
    _check_changes(scenario, built)
    resolve_deployment(options, scenario.nodes)   # a bad --deployment or --host, too, before any directory
    return scenario


def _check_description(scenario: scn.Scenario, shared: dict[str, Any]) -> None:
    """The values of the ``--set description.KEY=VALUE`` overrides, checked on the scenario's description
    (ConfigError) before anything is written; the launcher applies them to the run's world."""
    overrides = description.overrides_of(scenario.overrides)
    if not overrides:
        return
    source = description.source_of(scenario.path, shared)
    try:
        description.described(source, overrides)
    except OSError as exc:
        raise ConfigError(f'{scenario.path}: scenario.description_file: cannot read {source}: '
                          f'{exc.strerror}') from None


# Values two nodes must agree on: (node, section, attribute path) pairs.
AGREEMENT = (
    ((interface.PLANT, 'plant', 'initial_theta'), (interface.ARM, 'scenario', 'initial_theta')),
    ((interface.PLANT, 'plant', 'wheel_torque_limit'), (interface.MPC, 'mpc', 'wheel_torque_limit')),
    ((interface.PLANT, 'plant', 'noise.seed'), (interface.ARM, 'scenario', 'seed')),
)


def _check_agreement(scenario: scn.Scenario, built: dict) -> None:
    """A ConfigError when a value duplicated in two sections differs (e.g. --set of only one)."""
    for a, b in AGREEMENT:
        va, vb = _attribute(built, a[0], f'{a[1]}.{a[2]}'), _attribute(built, b[0], f'{b[1]}.{b[2]}')
        if va != vb:
            raise ConfigError(f'{scenario.path}: {a[1]}.{a[2]} = {va!r} but {b[1]}.{b[2]} = {vb!r}: they must '
                              f'agree (set both)')


def _attribute(built: dict, node: str, name: str) -> Any:
    """The value of ``section.key.path`` in node ``node``'s built sections."""
    section, path = name.split('.', 1)
    return config.attribute(built[node][section], path)


def _check_changes(scenario: scn.Scenario, built: dict) -> None:
    """The scheduled parameter changes (``run.changes``, ``--set-at``): each one of a live parameter of
    a node that runs, its value checked as the node will check it (piperack.core.parameters)."""
    texts = scenario.run_params().changes
    where = f'{scenario.path}: run.changes (--set-at)'
    current: dict[str, Any] = {}
    bounds: dict[str, float] = {}
    for text in texts:
        change = parameters.parse_change(text, where)
        spec = parameters.live_parameter(change.name)
        assert spec is not None
        if spec.owner not in built:
            raise ConfigError(f'{where} {text!r}: {spec.name} is live on {spec.owner}, which this run does not start')
        current[spec.name] = _attribute(built, spec.owner, spec.name)
        if spec.bound:
            node, name = spec.bound.split(':')
            bounds[spec.bound] = float(_attribute(built, node, name)) if node in built else spec.high
    parameters.check_changes(texts, current, bounds, where)


def default_domain() -> int:
    """ROS_DOMAIN_ID of a run without --domain-id: 90..101, from the process id (the tests use 1..60;
    101 is the largest domain whose DDS ports stay below Linux's ephemeral range)."""
    return 90 + os.getpid() % 12


def run_name(scenario: Path) -> str:
    return f'{scenario.stem}-{time.strftime("%Y%m%d-%H%M%S")}-{os.getpid()}'


def default_run_dir(scenario: Path) -> Path:
    return Path('runs') / run_name(scenario)


def resolve_deployment(options: RunOptions, nodes: list[str]) -> Deployment | None:
    """The deployment of a multi-host run (None for a single-host run); every scenario node must be
    placed on one of its hosts (ConfigError otherwise)."""
    if options.deployment is None:
        if options.host is not None:
            raise ConfigError('--host needs --deployment')
        return None
    if options.host is None:
        raise ConfigError(f'--deployment {options.deployment} needs --host (one of its hosts)')
    if options.domain_id is not None:
        raise ConfigError('--domain-id and --deployment both set the ROS domain: use the deployment\'s domain_id')
    deployment = load_deployment(options.deployment)
    if options.host not in deployment.hosts:
        raise ConfigError(f'{options.deployment}: --host {options.host}: unknown host '
                          f'(hosts: {", ".join(sorted(deployment.hosts))})')
    for node in nodes:
        try:
            deployment.host_of(node)
        except KeyError as exc:
            raise ConfigError(f'{options.deployment}: {exc.args[0]}') from exc
    return deployment
