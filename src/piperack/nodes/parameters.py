"""The ROS 2 side of piperack.core.parameters: descriptors, refused sets, changes at a period boundary.

Every parameter a node gets from its scenario file is declared with a descriptor (description, type,
range, read_only).  A set through the node's parameter services (``ros2 param set``, rqt, Foxglove)
is screened before rclpy stores it: a fixed parameter, a value of the wrong type, NaN or infinite,
out of its range (capped by the plant's hard limit where one applies) or one that makes its section
inconsistent (the section's dataclass is built again, with its ``validate``) answers
``successful=False`` with the reason, and nothing changes.  An accepted change is pending until the
node's next period boundary, where the node applies it (:meth:`ParameterGuard.take_pending`) and says
so on /diagnostics: ``parameter NAME: OLD -> NEW`` with the key-values ``parameter``, ``old``, ``new``,
``applied_t`` (sim time [s] of the step), which the launcher collects into summary.json.

Scheduled changes (``run.changes``) are applied at the first step at or after their time, through the
same screening; a node that follows a shared live parameter (the arm controller the MPC's wheel
limit) takes the owner's accepted changes from /parameter_events, and the scheduled ones at the same
step as the owner.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterEvent
from rclpy.parameter import Parameter

from piperack.core import config
from piperack.core import parameters as live
from piperack.nodes.sections import NODE_SECTIONS

if TYPE_CHECKING:
    from piperack.nodes.common import PiperackNode

# Parameters rclpy declares on every node by itself: not part of any scenario section.
IMPLICIT_PARAMETERS = frozenset({'use_sim_time', 'start_type_description_service'})


@dataclass(frozen=True)
class AppliedChange:
    """A live parameter's change from ``old`` to ``new``, accepted and waiting for the period boundary."""

    name: str
    old: Any
    new: Any


def plain(value: Any) -> Any:
    """A parameter value as plain Python (an array as a list)."""
    return list(value) if hasattr(value, 'tolist') or isinstance(value, (list, tuple)) else value


def _text(value: Any) -> str:
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(f'{v:g}' for v in value) + ']'
    return f'{value:g}' if isinstance(value, float) else str(value)


def ros_value(value: Any) -> Any:
    """``value`` as a ROS 2 parameter holds it (a numeric array with a float all floats), or None."""
    if isinstance(value, list):
        if not value or not all(isinstance(v, (bool, int, float, str)) for v in value):
            return None
        if len({type(v) for v in value}) > 1:
            if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
                return [float(v) for v in value]
            return None
        return value
    return value


class ParameterGuard:
    """One node's parameters: declared from its overrides, sets screened, changes queued and scheduled."""

    def __init__(self, node: PiperackNode, overrides: dict[str, Parameter], params_file: str) -> None:
        self.node = node
        self.name = node.get_name()
        self.params_file = params_file
        self.pending: list[AppliedChange] = []
        self.bounds: dict[str, float] = {}
        values = {name: param.value for name, param in overrides.items() if name not in IMPLICIT_PARAMETERS}
        values.update({name: v for name, v in self._section_defaults(values).items() if name not in values})
        for name, value in values.items():   # the file's order: a node's own key may shadow a shared section
            spec = live.live_parameter(name)
            if spec is not None:   # a live number is a float, whatever the file wrote (270 or 270.0)
                value = [float(v) for v in value] if spec.array else float(value)
            node.declare_parameter(name, value, self._descriptor(name, spec), ignore_override=True)
        self.schedule: list[live.ScheduledChange] = []
        run = node.get_parameters_by_prefix('run').get('changes')
        for text in (run.value if run is not None else ()):
            change = live.parse_change(text, f'{params_file}: run.changes')
            if live.is_live(self.name, change.name) or live.follows(self.name, change.name):
                self.schedule.append(change)
        self.schedule.sort(key=lambda c: c.t)
        if any(live.follows(self.name, n) for n in values):
            node.create_subscription(ParameterEvent, '/parameter_events', self._on_event, 100)

    # -- declaration -------------------------------------------------------------------------------
    def _section_defaults(self, given: dict[str, Any]) -> dict[str, Any]:
        """Every key of the node's sections (piperack.nodes.sections) with its effective value, the
        file's or the default, so that the parameters list what the node runs with (a live one absent
        from the file can be set too).  Values ROS parameters cannot hold (empty arrays, maps in arrays,
        None) are left out."""
        out: dict[str, Any] = {}
        for section, cls in NODE_SECTIONS.get(self.name, {}).items():
            if section is None:
                continue
            tree = config.unflatten({k[len(section) + 1:]: v for k, v in given.items() if k.startswith(section + '.')})
            built = config.build(cls, tree, f'{self.params_file}: {self.name}.{section}')
            for key, value in config.flatten(config.to_dict(built), section + '.').items():
                value = ros_value(value)
                if value is not None:
                    out[key] = value
        return out

    def _bound(self, spec: live.LiveParameter) -> float | None:
        """The value of ``spec.bound`` (another node's fixed parameter, from the run's scenario file)."""
        if spec.bound is None:
            return None
        if spec.bound not in self.bounds:
            node, name = spec.bound.split(':')
            section, path = name.split('.', 1)
            tree = config.node_parameters(self.params_file, node).get(section, {})
            built = config.build(NODE_SECTIONS[node][section], tree, f'{self.params_file}: {node}.{section}')
            self.bounds[spec.bound] = float(config.attribute(built, path))
        return self.bounds[spec.bound]

    def _descriptor(self, name: str, spec: live.LiveParameter | None) -> ParameterDescriptor:
        owned = spec is not None and spec.owner == self.name
        following = live.follows(self.name, name)
        d = ParameterDescriptor(description=live.description(self.name, name), read_only=not (owned or following))
        if owned and spec is not None:
            high = self._bound(spec)
            top = spec.high if high is None else min(spec.high, high)
            if spec.array:
                d.additional_constraints = f'each element in [{spec.low:g}, {top:g}], as many as now'
            else:
                d.floating_point_range = [FloatingPointRange(from_value=spec.low, to_value=top, step=0.0)]
        return d

    # -- a set -------------------------------------------------------------------------------------
    def screen(self, params: list[Parameter]) -> tuple[list[Parameter], str | None]:
        """The parameters as they will be stored (numbers as floats) and None, or the reason the set is
        refused as a whole: a fixed parameter, a bad value, an inconsistent section."""
        out = []
        for p in params:
            if p.name in IMPLICIT_PARAMETERS:
                return [], live.fixed_reason(self.name, p.name)
            if not self.node.has_parameter(p.name):
                out.append(p)   # rclpy answers an undeclared name
                continue
            if not live.is_live(self.name, p.name):
                return [], live.fixed_reason(self.name, p.name)
            value, reason = self.check(p.name, p.value)
            if reason:
                return [], reason
            kind = Parameter.Type.DOUBLE_ARRAY if isinstance(value, tuple) else Parameter.Type.DOUBLE
            out.append(Parameter(p.name, kind, list(value) if isinstance(value, tuple) else value))
        return out, None

    def check(self, name: str, value: Any) -> tuple[Any, str | None]:
        """``value`` for live parameter ``name`` checked: its range, then its whole section rebuilt."""
        spec = live.live_parameter(name)
        assert spec is not None
        current = self.node.get_parameter(name).value
        value, reason = live.check_value(spec, plain(value), plain(current), self._bound(spec))
        if reason:
            return None, reason
        section = name.split('.', 1)[0]
        flat = {n: plain(p.value) for n, p in self.node.get_parameters_by_prefix(section).items()}
        flat[name[len(section) + 1:]] = list(value) if isinstance(value, tuple) else value
        try:
            config.build(NODE_SECTIONS[self.name][section], config.unflatten(flat), f'{self.name}.{section}')
        except (config.ConfigError, ValueError) as exc:
            return None, f'{name}: {exc}'
        return value, None

    def accepted(self, params: list[Parameter], old: dict[str, Any]) -> None:
        """Queue the changes rclpy stored, for the next period boundary."""
        for p in params:
            if p.name in old and plain(p.value) != old[p.name]:
                self.pending.append(AppliedChange(p.name, old[p.name], plain(p.value)))

    def _follow(self, name: str, value: Any) -> None:
        """Take the owner's value of a shared live parameter (rclpy stores it, an event says so)."""
        old = plain(self.node.get_parameter(name).value)
        array = isinstance(value, (list, tuple))
        new = [float(v) for v in value] if array else float(value)   # a scheduled 1 is the double 1.0
        if new == old:
            return
        param = Parameter(name, Parameter.Type.DOUBLE_ARRAY if array else Parameter.Type.DOUBLE, new)
        if self.node.store_parameters([param]).successful:
            self.pending.append(AppliedChange(name, old, new))

    def _on_event(self, msg: ParameterEvent) -> None:
        owner_ns = self.node.get_namespace().rstrip('/')
        for p in msg.changed_parameters:
            spec = live.live_parameter(p.name)
            if spec is None or not live.follows(self.name, p.name) or msg.node != f'{owner_ns}/{spec.owner}':
                continue
            self._follow(p.name, Parameter.from_parameter_msg(p).value)

    # -- the period boundary -----------------------------------------------------------------------
    def take_pending(self, t: float) -> list[AppliedChange]:
        """At the step of sim time ``t`` [s]: the scheduled changes due (set through the screening, or
        followed), then every pending change, each said on /diagnostics; the node applies them now."""
        while self.schedule and self.schedule[0].t <= t + 1e-9:
            change = self.schedule.pop(0)
            if live.is_live(self.name, change.name):
                result = self.node.set_parameters_atomically([Parameter(change.name, value=change.value)])
                if not result.successful:
                    self.node.diagnostics.report('ERROR', f'scheduled change at t={change.t:g} s refused: '
                                                 f'{result.reason}', parameter=change.name)
            else:
                self._follow(change.name, change.value)
        changes, self.pending = self.pending, []
        for c in changes:
            self.node.diagnostics.report('OK', f'parameter {c.name}: {_text(c.old)} -> {_text(c.new)} at t={t:.3f} s',
                                         parameter=c.name, old=_text(c.old), new=_text(c.new), applied_t=f'{t:.6f}')
        return changes
