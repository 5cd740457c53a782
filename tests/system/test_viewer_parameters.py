"""The live view's Parameters, /parameter_events in the bag and analyze's marks, over real DDS.

- A short Case-1 run (lockstep) with ``--foxglove 0 --allow-parameters --bag-dir``: a WebSocket client
  written against the published protocol (piperack.viz.ws_client) lists the control nodes' parameters
  (``getParameters``) and sets one of mpc_node's (``setParameters``); the node's own get_parameters
  service then has the new value, the bag's /parameter_events holds the change, and ``piperack analyze``
  lists it with its old value.
- A node that refuses: an rclpy node named mpc_node started here, declaring a read-only parameter
  (rclpy answers successful=False), beside ``piperack foxglove --allow-parameters``: the client gets
  the node's reason as an error status and the node's unchanged value, through the front's former
  subprotocol name.
- ``piperack foxglove`` without --allow-parameters: no capability, and a request is refused with the
  message to restart with --allow-parameters.
"""
from __future__ import annotations

import os
import subprocess
import sys
import time
from dataclasses import dataclass

import pytest
from rcl_interfaces.msg import ParameterDescriptor
from rcl_interfaces.srv import DescribeParameters, GetParameters
from rclpy.parameter import parameter_value_to_python
from rosbags.highlevel import AnyReader

from piperack.bag import analyze
from piperack.bag.recorder import TYPESTORE
from piperack.nodes.foxglove_node import PARAMETERS_OFF
from piperack.viz.ws_client import FoxgloveWsClient

from system_helpers import ROOT, Run, ServiceCaller, command, domain, scenario, served_port

pytestmark = [pytest.mark.ros, pytest.mark.slow]
RUN_SLOT, NODE_SLOT = 9, 11   # slots 6..9 and 11: the viewer's tests
ANSWER_S = 30.0   # wall time a request may take on a loaded machine (each node answers within 2 s)
LEGACY = ['foxglove.websocket.v1']


def connected(port: int, subprotocols: list[str] | None = None) -> FoxgloveWsClient:
    client = FoxgloveWsClient(port, wanted=lambda channel: False, **({'subprotocols': subprotocols}
                                                                      if subprotocols else {}))
    client.start()
    deadline = time.monotonic() + 30
    while not client.server_info and client.is_alive() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert client.server_info, repr(client.error)
    return client


def request(client: FoxgloveWsClient, op: str, key: str, value, rid: str) -> tuple[dict | None, dict | None]:
    """(the parameterValues answer, the error status of the same id or None) of one request."""
    client.send({'op': op, key: value, 'id': rid})
    values = client.answer(lambda a: a['op'] == 'parameterValues' and a.get('id') == rid, ANSWER_S)
    status = client.answer(lambda a: a['op'] == 'status' and a.get('id') == rid, 0.5)
    return values, status


def settable_double(caller: ServiceCaller, names: list[str]) -> tuple[str, float, float]:
    """(name, value, a new value) of a double parameter of mpc_node that is not read-only, inside its range."""
    described = caller.call(DescribeParameters, '/mpc_node/describe_parameters',
                            DescribeParameters.Request(names=names))
    values = caller.call(GetParameters, '/mpc_node/get_parameters', GetParameters.Request(names=names)).values
    for name, d, v in zip(names, described.descriptors, values):
        if d.read_only or d.type != 3:   # PARAMETER_DOUBLE
            continue
        old = float(v.double_value)
        new = old * 1.25 if old else 0.5
        if d.floating_point_range:
            r = d.floating_point_range[0]
            new = r.from_value + 0.5 * (r.to_value - r.from_value)
            if new == old:
                continue
        return name, old, new
    raise AssertionError(f'no settable double parameter of mpc_node among {names}')


@dataclass
class Live:
    run: Run
    listed: dict
    listed_status: dict | None
    capabilities: list
    name: str
    old: float
    new: float
    set_answer: dict
    set_status: dict | None
    node_value: float
    fixed: tuple[dict | None, dict | None]   # the answer and the status of a set of a fixed parameter


@pytest.fixture(scope='module')
def live(tmp_path_factory) -> Live:
    tmp = tmp_path_factory.mktemp('parameters')
    run_dir = tmp / 'run'
    proc = subprocess.Popen(command(scenario('case1_stabilization.yaml'), run_dir, RUN_SLOT, '--duration', '10',
                                    '--foxglove', '0', '--allow-parameters', '--bag-dir', str(run_dir / 'bags')),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT)
    caller = None
    try:
        client = connected(served_port(run_dir / 'logs' / 'foxglove_node.log', proc))
        listed, listed_status = request(client, 'getParameters', 'parameterNames', [], 'all')
        assert listed is not None, (client.answers, proc.poll())
        caller = ServiceCaller(domain(RUN_SLOT), 'parameters_test')
        mpc = [p['name'].split('.', 1)[1] for p in listed['parameters'] if p['name'].startswith('/mpc_node.')]
        name, old, new = settable_double(caller, mpc)
        set_answer, set_status = request(client, 'setParameters', 'parameters',
                                         [{'name': f'/mpc_node.{name}', 'value': new}], 'set')
        fixed = request(client, 'setParameters', 'parameters', [{'name': '/mpc_node.mpc.horizon', 'value': 3}],
                        'fixed')
        got = caller.call(GetParameters, '/mpc_node/get_parameters', GetParameters.Request(names=[name]))
        node_value = parameter_value_to_python(got.values[0])
        assert proc.poll() is None, 'the run ended before the parameter was set: the test saw nothing of it live'
        out, _ = proc.communicate(timeout=400)
    finally:
        if caller is not None:
            caller.close()
        proc.kill()
    assert set_answer is not None, client.answers
    return Live(Run(proc.returncode, out, '', run_dir), listed, listed_status,
                client.server_info['capabilities'], name, old, new, set_answer, set_status, node_value, fixed)


def test_the_client_lists_the_running_control_nodes_parameters(live):
    assert 'parameters' in live.capabilities
    assert live.listed_status is None, live.listed_status
    names = {p['name'] for p in live.listed['parameters']}
    assert {'/mpc_node.mpc.horizon', '/plant_node.plant.initial_theta',
            '/arm_controller_node.arm_controller.stabilization.enabled'} <= names
    assert not any(n.startswith('/planner_node.') for n in names)   # not in Case 1
    horizon, = (p for p in live.listed['parameters'] if p['name'] == '/mpc_node.mpc.horizon')
    assert horizon['value'] == 10 and 'type' not in horizon   # an integer
    theta, = (p for p in live.listed['parameters'] if p['name'] == '/plant_node.plant.initial_theta')
    assert theta == {'name': '/plant_node.plant.initial_theta', 'type': 'float64', 'value': -0.1745}


def test_a_set_reaches_the_node_and_the_client_sees_the_nodes_value(live):
    assert live.run.returncode == 0, live.run.stdout
    assert live.set_status is None, live.set_status
    assert live.node_value == pytest.approx(live.new) and live.new != live.old
    assert live.set_answer['parameters'] == [{'name': f'/mpc_node.{live.name}', 'type': 'float64',
                                              'value': pytest.approx(live.new)}]


def test_a_fixed_parameter_is_refused_like_the_service_refuses_it(live):
    answer, status = live.fixed
    assert status is not None and status['level'] == 2, status
    assert 'mpc.horizon is fixed at start: restart the run with --set mpc.horizon=VALUE' in status['message']
    assert answer is not None and answer['parameters'] == [{'name': '/mpc_node.mpc.horizon', 'value': 10}]


def test_the_bag_holds_the_change_and_analyze_marks_it(live, tmp_path):
    bag, = (live.run.run_dir / 'bags').glob('*/')
    events = []
    with AnyReader([bag], default_typestore=TYPESTORE) as reader:
        for conn, _, raw in reader.messages([c for c in reader.connections if c.topic == '/parameter_events']):
            events.append(reader.deserialize(raw, conn.msgtype))
    changes = [(e.node, p.name, p.value.double_value) for e in events for p in e.changed_parameters]
    assert ('/mpc_node', live.name, pytest.approx(live.new)) in changes
    _, found = analyze.analyze(bag, tmp_path / 'analysis')
    change, = (c for c in found if c.node == 'mpc_node' and c.name == live.name)
    assert change.new == pytest.approx(live.new) and 0.0 <= change.t <= 10.0
    assert change.old in (None, pytest.approx(live.old))   # its declaration is in the bag when caught
    assert change.label in (tmp_path / 'analysis' / 'report.md').read_text()


@pytest.fixture(scope='module')
def refusing(tmp_path_factory):
    """An rclpy node named mpc_node (read-only ``mpc.horizon``, writable ``mpc.gain``) and ``piperack
    foxglove`` servers beside it, with and without --allow-parameters: (node, allowed port, plain port)."""
    tmp = tmp_path_factory.mktemp('refusing')
    caller = ServiceCaller(domain(NODE_SLOT), name='mpc_node')
    caller.node.declare_parameter('mpc.horizon', 10, ParameterDescriptor(read_only=True))
    caller.node.declare_parameter('mpc.gain', 1.0)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain(NODE_SLOT)), PYTHONUNBUFFERED='1')
    procs, ports = [], []
    try:
        for name, extra in (('allowed', ['--allow-parameters']), ('plain', [])):
            log = tmp / f'{name}.log'
            args = [sys.executable, '-m', 'piperack.cli.main', 'foxglove', '--port', '0', *extra]
            procs.append(subprocess.Popen(args, stdout=log.open('w'), stderr=subprocess.STDOUT, cwd=ROOT, env=env))
            ports.append(served_port(log, procs[-1]))
        yield caller.node, ports[0], ports[1]
    finally:
        for proc in procs:
            proc.kill()
            proc.wait(timeout=10)
        caller.close()


def test_a_refusal_reaches_the_client_as_the_nodes_reason_and_value(refusing):
    node, port, _ = refusing
    client = connected(port, LEGACY)   # through the front's renaming: the parameter messages pass too
    values, status = request(client, 'setParameters', 'parameters',
                             [{'name': '/mpc_node.mpc.horizon', 'value': 12}], 'ro')
    assert status is not None and status['level'] == 2, client.answers
    assert status['message'].startswith('/mpc_node.mpc.horizon: refused by /mpc_node: ')
    assert 'read-only' in status['message']   # rclpy's own reason
    assert values['parameters'] == [{'name': '/mpc_node.mpc.horizon', 'value': 10}]
    assert node.get_parameter('mpc.horizon').value == 10
    values, status = request(client, 'setParameters', 'parameters', [{'name': '/mpc_node.mpc.gain', 'value': 2}], 'rw')
    assert status is None, status
    assert values['parameters'] == [{'name': '/mpc_node.mpc.gain', 'type': 'float64', 'value': 2.0}]
    assert node.get_parameter('mpc.gain').value == 2.0   # a whole number for a double parameter: a double


def test_unknown_names_are_errors_naming_them(refusing):
    _, port, _ = refusing
    client = connected(port)
    _, status = request(client, 'getParameters', 'parameterNames',
                        ['/mpc_node.mpc.nope', '/other_node.x', 'horizon'], 'bad')
    assert status is not None, client.answers
    assert '/mpc_node.mpc.nope: /mpc_node has no such parameter' in status['message']
    assert '/other_node.x: /other_node is not a control node of this run' in status['message']
    assert "'horizon': not a parameter name" in status['message']


def test_without_allow_parameters_a_request_is_refused_with_how_to_allow_it(refusing):
    node, _, port = refusing
    for subprotocols in (None, LEGACY):
        client = connected(port, subprotocols)
        assert client.server_info['capabilities'] == []
        client.send({'op': 'setParameters', 'parameters': [{'name': '/mpc_node.mpc.gain', 'value': 3.0}], 'id': 'x'})
        status = client.answer(lambda a: a['op'] == 'status', ANSWER_S)
        assert status is not None and status['level'] == 2 and status['message'] == PARAMETERS_OFF, client.answers
        assert '--allow-parameters' in status['message']
    assert node.get_parameter('mpc.gain').value != 3.0
