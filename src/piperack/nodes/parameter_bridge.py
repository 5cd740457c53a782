"""The live view's Parameters: the control nodes' ROS 2 parameters offered to Foxglove clients.

foxglove_node with ``allow_parameters`` (``piperack run --foxglove --allow-parameters``) answers the
Foxglove WebSocket protocol's ``getParameters`` and ``setParameters`` with the standard parameter
services of the control nodes (:data:`piperack.interface.PARAMETER_NODES`: ``<node>/list_parameters``,
``get_parameters``, ``set_parameters``), and forwards what ``/parameter_events`` reports changed to the
clients subscribed to those parameters (``subscribeParameterUpdates``).

Names follow foxglove_bridge (ROS 2): the node's fully qualified name, a dot, the parameter's name
(``/mpc_node.mpc.horizon``; under a namespace ``/robot1/mpc_node.mpc.horizon``).  The node's name holds
no dot, so the first dot splits them.

The service calls run on a node of their own (``foxglove_parameters``) spun by an executor thread of its
own, so the foxglove node's reception and ticks never wait for them; each request waits at most
:data:`CALL_TIMEOUT_S` of wall time per round trip (the nodes serve parameter requests at least every
0.5 s: piperack.nodes.executor), then names the node that did not answer.  A set is the node's to
accept or refuse: its ``SetParametersResult`` reason (e.g. a read-only parameter) is the error, and the
value returned is the one the node has after the set (its unchanged one after a refusal).
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import foxglove
import rclpy
from foxglove.websocket import ParameterType as FoxgloveType
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterEvent, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.qos import qos_profile_parameter_events, qos_profile_services_default

from piperack import interface

CALL_TIMEOUT_S = 2.0   # wall time one round trip to a node's parameter service may take
HELPER_NODE = 'foxglove_parameters'
SEPARATOR = '.'
_ARRAYS = {ParameterType.PARAMETER_BYTE_ARRAY, ParameterType.PARAMETER_BOOL_ARRAY,
           ParameterType.PARAMETER_INTEGER_ARRAY, ParameterType.PARAMETER_DOUBLE_ARRAY,
           ParameterType.PARAMETER_STRING_ARRAY}


def split_name(full_name: str) -> tuple[str, str]:
    """(node's fully qualified name, parameter name) of a Foxglove parameter name
    (``/mpc_node.mpc.horizon`` -> ``('/mpc_node', 'mpc.horizon')``); ValueError naming it otherwise."""
    node, sep, name = full_name.partition(SEPARATOR)
    if not sep or not name or not node.startswith('/'):
        raise ValueError(f'{full_name!r}: not a parameter name (NODE.PARAMETER, e.g. /mpc_node.mpc.horizon)')
    return node, name


def full_name(node: str, name: str) -> str:
    """The Foxglove name of parameter ``name`` of node ``node`` (fully qualified)."""
    return f'{node}{SEPARATOR}{name}'


def to_foxglove(name: str, value: ParameterValue) -> foxglove.Parameter:
    """A ROS parameter value as the Foxglove parameter ``name`` (doubles keep their type hint, so 1.0
    stays a double on the wire; byte arrays travel as base64, the protocol's form)."""
    python = parameter_value_to_python(value) if value.type != ParameterType.PARAMETER_NOT_SET else None
    if value.type == ParameterType.PARAMETER_DOUBLE:
        return foxglove.Parameter(name, value=float(python), type=FoxgloveType.Float64)
    if value.type == ParameterType.PARAMETER_DOUBLE_ARRAY:
        return foxglove.Parameter(name, value=[float(v) for v in python], type=FoxgloveType.Float64Array)
    if value.type == ParameterType.PARAMETER_BYTE_ARRAY:
        return foxglove.Parameter(name, value=b''.join(bytes(v) for v in python))
    if value.type in _ARRAYS:
        return foxglove.Parameter(name, value=list(python))
    return foxglove.Parameter(name, value=python)


def _array_type(items: list, hint: FoxgloveType | None, current: int | None) -> Parameter.Type:
    if all(isinstance(v, bool) for v in items) and items:
        return Parameter.Type.BOOL_ARRAY
    if all(isinstance(v, str) for v in items) and items:
        return Parameter.Type.STRING_ARRAY
    if all(isinstance(v, int) and not isinstance(v, bool) for v in items) and items and \
            hint != FoxgloveType.Float64Array and current != ParameterType.PARAMETER_DOUBLE_ARRAY:
        return Parameter.Type.INTEGER_ARRAY
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in items):
        return Parameter.Type.DOUBLE_ARRAY if items or current is None else Parameter.Type(current)
    raise ValueError('an array of mixed or unsupported types')


def to_ros(name: str, value: Any, hint: FoxgloveType | None, current: int | None) -> ParameterMsg:
    """The ROS parameter ``name`` for a Foxglove value (native Python, its type hint), the node's current
    type ``current`` (a ParameterType constant, None if unknown) deciding what a whole number is: a
    double for a double parameter, as the Foxglove app sends 1 for 1.0.  ValueError for what ROS cannot
    hold (no value, a dict, an array of mixed types)."""
    if value is None:
        raise ValueError('no value (a parameter cannot be unset from the live view)')
    if isinstance(value, bool):
        kind = Parameter.Type.BOOL
    elif isinstance(value, int):
        double = hint == FoxgloveType.Float64 or current == ParameterType.PARAMETER_DOUBLE
        kind = Parameter.Type.DOUBLE if double else Parameter.Type.INTEGER
        value = float(value) if double else value
    elif isinstance(value, float):
        kind = Parameter.Type.DOUBLE
    elif isinstance(value, bytes):
        kind, value = Parameter.Type.BYTE_ARRAY, [bytes([b]) for b in value]
    elif isinstance(value, str):
        kind = Parameter.Type.STRING
    elif isinstance(value, list):
        kind = _array_type(value, hint, current)
        value = [float(v) for v in value] if kind == Parameter.Type.DOUBLE_ARRAY else value
    else:
        raise ValueError(f'a {type(value).__name__} value: ROS parameters hold no such type')
    try:
        return Parameter(name, kind, value).to_parameter_msg()
    except TypeError as exc:   # an empty array for a parameter that is no array
        raise ValueError(str(exc)) from None


@dataclass
class Answer:
    """What a request gets: the parameters (Foxglove names, the nodes' values) and the errors, one line each."""

    parameters: list[foxglove.Parameter] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)


class _NodeClients:
    """The parameter service clients of one control node."""

    def __init__(self, helper: rclpy.node.Node, fqn: str) -> None:
        qos = qos_profile_services_default
        self.list = helper.create_client(ListParameters, f'{fqn}/list_parameters', qos_profile=qos)
        self.get = helper.create_client(GetParameters, f'{fqn}/get_parameters', qos_profile=qos)
        self.set = helper.create_client(SetParameters, f'{fqn}/set_parameters', qos_profile=qos)


def _calls(pending: dict[str, tuple[Any, Any]], timeout_s: float) -> dict[str, Any]:
    """Send each (client, request) of ``pending`` at once and wait for their answers together, at most
    ``timeout_s`` of wall time: node -> response, or None for a node that did not answer."""
    events: dict[str, tuple[Any, Any, threading.Event]] = {}
    for node, (client, request) in pending.items():
        done = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _f, e=done: e.set())
        events[node] = (client, future, done)
    deadline = time.monotonic() + timeout_s
    out: dict[str, Any] = {}
    for node, (client, future, done) in events.items():
        if done.wait(max(0.0, deadline - time.monotonic())) and future.result() is not None:
            out[node] = future.result()
        else:
            client.remove_pending_request(future)
            out[node] = None
    return out


class ParameterBridge:
    """Answers the live view's parameter requests with the control nodes' parameter services; calls
    ``publish`` with the parameters ``/parameter_events`` reports new or changed.  :meth:`close` ends it."""

    def __init__(self, context, namespace: str, publish: Callable[[list[foxglove.Parameter]], None],
                 timeout_s: float = CALL_TIMEOUT_S) -> None:
        self.timeout_s = timeout_s
        self.namespace = interface.check_namespace(namespace)
        self.helper = rclpy.create_node(HELPER_NODE, namespace=self.namespace or '/', context=context,
                                        start_parameter_services=False, enable_rosout=False)
        self.nodes = {f'{self.namespace}/{name}': _NodeClients(self.helper, f'{self.namespace}/{name}')
                      for name in interface.PARAMETER_NODES}
        self._publish = publish
        self.helper.create_subscription(ParameterEvent, interface.PARAMETER_EVENTS, self._on_event,
                                        qos_profile_parameter_events)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.helper)
        self._thread = threading.Thread(target=self._spin, name='foxglove-parameters', daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except ExternalShutdownException:
            pass

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self._thread.join(timeout=2.0)
        self.helper.destroy_node()

    def _on_event(self, event: ParameterEvent) -> None:
        if event.node in self.nodes and (event.new_parameters or event.changed_parameters):
            self._publish([to_foxglove(full_name(event.node, p.name), p.value)
                           for p in (*event.new_parameters, *event.changed_parameters)])

    def _unanswered(self, node: str, what: str) -> str:
        return f'{node}: no answer to {what} within {self.timeout_s:g} s (is it running?)'

    def _by_node(self, names: list[str], answer: Answer) -> dict[str, list[str]]:
        """Parameter names grouped by node (the run's control nodes only); the others become errors."""
        out: dict[str, list[str]] = {}
        for name in names:
            try:
                node, param = split_name(name)
            except ValueError as exc:
                answer.errors.append(str(exc))
                continue
            if node not in self.nodes:
                answer.errors.append(f'{name}: {node} is not a control node of this run '
                                     f'(offered: {", ".join(self.nodes)})')
                continue
            out.setdefault(node, []).append(param)
        return out

    def _get(self, wanted: dict[str, list[str]], answer: Answer) -> dict[str, list[ParameterValue] | None]:
        """node -> the values of its names in ``wanted`` (each node's get_parameters, in parallel); None for a
        node that named fewer (rclpy answers none at all when one name is not declared)."""
        responses = _calls({node: (self.nodes[node].get, GetParameters.Request(names=names))
                            for node, names in wanted.items() if names}, self.timeout_s)
        out: dict[str, list[ParameterValue] | None] = {}
        for node, response in responses.items():
            if response is None:
                answer.errors.append(self._unanswered(node, 'get_parameters'))
            else:
                out[node] = list(response.values) if len(response.values) == len(wanted[node]) else None
        return out

    def _list(self, nodes: list[str], answer: Answer) -> dict[str, list[str]]:
        """node -> every parameter it declares (its list_parameters, in parallel)."""
        request = ListParameters.Request(prefixes=[], depth=ListParameters.Request.DEPTH_RECURSIVE)
        out = {}
        for node, response in _calls({n: (self.nodes[n].list, request) for n in nodes}, self.timeout_s).items():
            if response is None:
                answer.errors.append(self._unanswered(node, 'list_parameters'))
            else:
                out[node] = sorted(response.result.names)
        return out

    def _values(self, wanted: dict[str, list[str]], answer: Answer) -> dict[str, dict[str, ParameterValue]]:
        """node -> parameter name -> value of the names in ``wanted``; a name its node does not declare is
        an error."""
        got = self._get(wanted, answer)
        short = [node for node, values in got.items() if values is None]
        if short:   # which names are not declared: the node's list, then the others again
            declared = self._list(short, answer)
            for node in short:
                known = set(declared.get(node, ()))
                answer.errors += [f'{full_name(node, n)}: {node} has no such parameter'
                                  for n in wanted[node] if node in declared and n not in known]
                wanted = {**wanted, node: [n for n in wanted[node] if n in known]}
            got.update(self._get({node: wanted[node] for node in short}, answer))
        return {node: dict(zip(wanted[node], values)) for node, values in got.items() if values is not None}

    def _all_names(self, answer: Answer) -> dict[str, list[str]]:
        """Every parameter of every control node whose services are up (a node of another case, such as
        the planner in Case 1, is not: it is left out)."""
        return self._list([node for node, c in self.nodes.items() if c.list.service_is_ready()], answer)

    def _answer_values(self, values: dict[str, dict[str, ParameterValue]], answer: Answer) -> None:
        answer.parameters += [to_foxglove(full_name(node, name), value)
                              for node, by_name in values.items() for name, value in by_name.items()]

    def get(self, names: list[str]) -> Answer:
        """The values of ``names`` (Foxglove names; empty: every parameter of every control node)."""
        answer = Answer()
        wanted = self._by_node(names, answer) if names else self._all_names(answer)
        self._answer_values(self._values(wanted, answer), answer)
        return answer

    def set(self, parameters: list[foxglove.Parameter]) -> Answer:
        """Each node's set_parameters of its parameters among ``parameters``; the answer holds the values
        the nodes have afterwards, and every refusal as ``NAME: refused by NODE: REASON``."""
        answer = Answer()
        given = {p.name: p for p in parameters}
        wanted = self._by_node(list(given), answer)
        current = self._values(wanted, answer)   # the types decide what a whole number is
        requests: dict[str, tuple[Any, Any]] = {}
        for node, names in current.items():
            msgs = []
            for name, value in names.items():
                p = given[full_name(node, name)]
                try:
                    msgs.append(to_ros(name, p.get_value(), p.type, value.type))
                except ValueError as exc:
                    answer.errors.append(f'{p.name}: {exc}')
            if msgs:
                requests[node] = (self.nodes[node].set, SetParameters.Request(parameters=msgs))
        for node, response in _calls(requests, self.timeout_s).items():
            if response is None:
                answer.errors.append(self._unanswered(node, 'set_parameters'))
                continue
            sent = requests[node][1].parameters
            answer.errors += [f'{full_name(node, m.name)}: refused by {node}: {r.reason or "no reason given"}'
                              for m, r in zip(sent, response.results) if not r.successful]
        self._answer_values(self._values({n: list(v) for n, v in current.items()}, answer), answer)
        return answer
