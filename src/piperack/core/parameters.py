"""Which parameter a running node may change, within what, and why every other one is fixed.

Every parameter a piperack node declares comes from its scenario sections (ROS 2 parameter form,
``section.key``).  A parameter is **live** on exactly one node, its owner, when changing it while the
node runs is safe and meaningful: a gain, a force level, a limit inside the plant's hard limit, a noise
level.  Everything else is **fixed** at start (the horizon, the models, the URDF, the scenario's
structure, the QoS, the plant's hard limits): a set is refused with the reason, and the run restarted
with ``--set`` changes it.  A live parameter of a shared section (``/**``) is declared by other nodes
too; there it is read-only, and a node that uses the value (a *follower*) takes the owner's changes.

A live change is checked here (type, finite, range, the consistency bound of another node's fixed
parameter) before a node accepts it; the node applies it at its next period boundary.  A change can
also be scheduled at a sim time (:class:`ScheduledChange`, the ``run.changes`` list and ``--set-at``):
the node applies it at the first step at or after that time, so lockstep runs stay deterministic.

The decisions and their reasons: docs/INTERFACES.md "Parameters" (a table generated from
:data:`LIVE`, tests/core/test_parameters.py).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import yaml

from piperack.core.config import ConfigError

MPC, ARM, PLANT = 'mpc_node', 'arm_controller_node', 'plant_node'


@dataclass(frozen=True)
class LiveParameter:
    """A parameter its owner node may change while it runs.

    ``low`` / ``high``: the range (each element of an array), inclusive unless ``low_open``.
    ``bound``: ``NODE:section.key`` of another node's fixed parameter whose value caps ``high`` (the
    MPC's wheel limit may not exceed the plant's).  ``followers``: nodes that declare it too (a shared
    section) and take the owner's changes.
    """

    owner: str
    name: str
    description: str
    unit: str
    low: float
    high: float
    low_open: bool = False
    array: bool = False
    bound: str | None = None
    followers: tuple[str, ...] = ()

    @property
    def range_text(self) -> str:
        """The range as an interval, e.g. ``(0, min(10, plant_node:plant.wheel_torque_limit)]``."""
        high = f'min({self.high:g}, {self.bound})' if self.bound else f'{self.high:g}'
        return f'{"(" if self.low_open else "["}{self.low:g}, {high}]'


# The upper bounds of the controller gains keep the discrete closed loop at Ts = 0.01 s far from its
# stability limit (k_d Ts <= 1, k_p Ts^2 <= 0.1, docs/INTERFACES.md); the noise bounds are ten times
# the paper's theta noise and its equivalent on the other channels.
LIVE: tuple[LiveParameter, ...] = (
    LiveParameter(MPC, 'mpc.wheel_torque_limit', 'eq. (9): bound on each equivalent wheel torque in the MPC', 'N m',
                  0.0, 10.0, low_open=True, bound=f'{PLANT}:plant.wheel_torque_limit', followers=(ARM,)),
    LiveParameter(MPC, 'mpc.disturbance_filter', 'offset-free MPC: observer gain of the contact moment', '1',
                  0.0, 1.0),
    LiveParameter(MPC, 'mpc.theta_filter', 'complementary theta filter gain per step (1: raw theta)', '1',
                  0.0, 1.0, low_open=True),
    LiveParameter(ARM, 'arm_controller.k_p', 'eq. (13): E-E position/orientation stiffness K_P = k_p I6',
                  '1/s^2', 0.0, 1000.0, low_open=True),
    LiveParameter(ARM, 'arm_controller.k_d', 'eq. (13): E-E damping K_D = k_d I6', '1/s', 0.0, 100.0, low_open=True),
    LiveParameter(ARM, 'arm_controller.k_pf', 'eq. (12): force error gain K_Pf', '1/kg', 0.0, 5.0),
    LiveParameter(ARM, 'arm_controller.k_if', 'eq. (12): integral force gain K_If', '1/(kg s)', 0.0, 20.0),
    LiveParameter(ARM, 'arm_controller.posture_k_p', 'posture task stiffness toward q_ref', '1/s^2', 0.0, 500.0),
    LiveParameter(ARM, 'arm_controller.null_damping', 'joint damping of the self-motion at priority 3', '1/s',
                  0.0, 100.0),
    LiveParameter(ARM, 'arm_controller.friction_compensation', 'Coulomb joint friction fed forward', 'N m',
                  0.0, 0.5),
    LiveParameter(ARM, 'scenario.force_reference.levels_N',
                  'Fig. 9 force plateaus; a change mid-run ramps to the new level with a quintic', 'N', 0.0, 12.0,
                  array=True),
    LiveParameter(PLANT, 'plant.noise.theta', 'sigma of the measured theta (roll) noise', 'rad', 0.0, 0.1),
    LiveParameter(PLANT, 'plant.noise.theta_dot', 'sigma of the measured roll-rate noise', 'rad/s', 0.0, 0.5),
    LiveParameter(PLANT, 'plant.noise.joint_position', 'sigma of the joint position noise', 'rad', 0.0, 0.01),
    LiveParameter(PLANT, 'plant.noise.joint_velocity', 'sigma of the joint velocity noise', 'rad/s', 0.0, 0.1),
    LiveParameter(PLANT, 'plant.noise.wrench_force', 'sigma of the probe force noise', 'N', 0.0, 1.0),
    LiveParameter(PLANT, 'plant.noise.wrench_torque', 'sigma of the probe torque noise', 'N m', 0.0, 0.1),
)

_BY_NAME = {p.name: p for p in LIVE}

# Where the fixed parameters of each section are documented (the description of a fixed parameter).
SECTION_DOCS = {
    'mpc': 'docs/MPC.md', 'arm_controller': 'docs/HYBRID_CONTROL.md', 'arm_reference': 'docs/ARM_REFERENCE.md',
    'plant': 'docs/PLANT.md', 'state_faults': 'docs/RELIABILITY.md', 'planner': 'docs/PLANNER.md',
    'timing': 'docs/PLANNER.md', 'final_pose': 'docs/PLANNER.md',
}


def live_parameter(name: str) -> LiveParameter | None:
    """The live parameter ``name`` (on its owner), None if it is fixed everywhere."""
    return _BY_NAME.get(name)


def is_live(node: str, name: str) -> bool:
    """Whether ``node`` accepts a set of ``name`` (it owns that live parameter)."""
    spec = _BY_NAME.get(name)
    return spec is not None and spec.owner == node


def follows(node: str, name: str) -> bool:
    """Whether ``node`` takes the owner's changes of ``name`` (it uses a shared live parameter)."""
    spec = _BY_NAME.get(name)
    return spec is not None and node in spec.followers


def fixed_reason(node: str, name: str) -> str:
    """Why a set of ``name`` on ``node`` is refused (it is not live there)."""
    spec = _BY_NAME.get(name)
    if spec is not None and spec.owner != node:
        how = 'this node follows its changes' if node in spec.followers else 'not used by this node'
        return f'{name} is live on {spec.owner} only: set it there ({how})'
    return f'{name} is fixed at start: restart the run with --set {name}=VALUE'


def description(node: str, name: str) -> str:
    """The descriptor text of ``name`` on ``node``: what it is, with unit and range when live."""
    spec = _BY_NAME.get(name)
    if spec is not None and spec.owner == node:
        return f'{spec.description} [{spec.unit}], live in {spec.range_text}'
    doc = SECTION_DOCS.get(name.split('.', 1)[0], 'docs/SYSTEM.md')
    return f'{fixed_reason(node, name)} ({doc})'


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value)


def check_value(spec: LiveParameter, value: Any, current: Any, high: float | None = None) -> tuple[Any, str | None]:
    """``value`` as the parameter's type (an int taken as a float) and None, or None and the reason.

    Refused: not a number (or not an array of them, of the current length), NaN or infinite, outside
    the range, its top capped by ``high`` (the bound's value).
    """
    top = spec.high if high is None else min(spec.high, high)
    if spec.array:
        if not isinstance(value, (list, tuple)):
            return None, f'{spec.name}: expected an array of {len(current)} numbers, got {type(value).__name__}'
        if len(value) != len(current):
            return None, f'{spec.name}: expected {len(current)} values (one per plateau), got {len(value)}'
        items = [_number(v) for v in value]
    else:
        items = [_number(value)]
    out = []
    for k, x in enumerate(items):
        what = f'{spec.name}[{k}]' if spec.array else spec.name
        if x is None:
            got = value[k] if spec.array else value
            return None, f'{what}: expected a number, got {type(got).__name__} {got!r}'
        if not math.isfinite(x):
            return None, f'{what}: must be finite, got {x}'
        if x < spec.low or (spec.low_open and x == spec.low) or x > top:
            bound = f' ({spec.bound} = {high:g})' if spec.bound and high is not None and high < spec.high else ''
            return None, f'{what}: {x:g} is outside {spec.range_text}{bound}'
        out.append(x)
    return (tuple(out) if spec.array else out[0]), None


@dataclass(frozen=True)
class ScheduledChange:
    """A live parameter set to ``value`` at sim time ``t`` [s] (``T:section.key=VALUE``)."""

    t: float
    name: str
    value: Any

    @property
    def owner(self) -> str:
        """The node that applies it."""
        return _BY_NAME[self.name].owner


def parse_change(text: str, where: str = '--set-at') -> ScheduledChange:
    """``T:section.key=VALUE`` (VALUE in YAML) -> ScheduledChange; ConfigError naming what is wrong."""
    when, sep, assignment = text.partition(':')
    name, eq, raw = assignment.partition('=')
    name = name.strip()
    try:
        t = float(when)
    except ValueError:
        t = math.nan
    if not sep or not eq or not name or not math.isfinite(t) or t < 0.0:
        raise ConfigError(f'{where} {text!r}: expected T:KEY=VALUE with a sim time T >= 0 [s] '
                          f'(e.g. 30.0:scenario.force_reference.levels_N=[3.0,7.0,9.0])')
    spec = _BY_NAME.get(name)
    if spec is None:
        raise ConfigError(f'{where} {text!r}: {name} is not a live parameter (live: {", ".join(sorted(_BY_NAME))})')
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError:
        raise ConfigError(f'{where} {text!r}: the value is not valid YAML') from None
    return ScheduledChange(t, name, value)


def check_changes(texts: Sequence[str], current: dict[str, Any], bounds: dict[str, float],
                  where: str = 'run.changes') -> tuple[ScheduledChange, ...]:
    """The scheduled changes of a run, in time order, each parsed and its value checked.

    ``current``: the scenario's values (flat names, for an array's length); ``bounds``: the values of
    the bounds (``NODE:section.key``).  A ConfigError names the first bad change.
    """
    out = []
    for text in texts:
        change = parse_change(text, where)
        spec = _BY_NAME[change.name]
        _, reason = check_value(spec, change.value, current.get(change.name, ()),
                                bounds.get(spec.bound) if spec.bound else None)
        if reason:
            raise ConfigError(f'{where} {text!r}: {reason}')
        out.append(change)
    return tuple(sorted(out, key=lambda c: c.t))


def parameter_table() -> str:
    """The live parameters as the markdown table of docs/INTERFACES.md "Parameters"."""
    rows = ['| node | parameter | range | unit | what it is | followed by |', '|---|---|---|---|---|---|']
    for p in LIVE:
        what = p.description + (' (each plateau; as many as the scenario has)' if p.array else '')
        rows.append(f'| {p.owner} | `{p.name}` | {p.range_text} | {p.unit} | {what} | '
                    f'{", ".join(p.followers) or "-"} |')
    return '\n'.join(rows) + '\n'

