"""foxglove_node: the run live in Foxglove, a Foxglove WebSocket server (the foxglove-sdk package).

Parameters (ROS 2, ``foxglove_node: ros__parameters``):
  ``port`` (int, 8765): the WebSocket port (0: any free one, logged); a port in use is a configuration
  error (exit status 2) naming it.
  ``address`` (str, ``127.0.0.1``): the interface to listen on (``0.0.0.0`` for another computer).
  ``rate_hz`` (float, 30): at most this many updates per second of wall time per channel.
  ``urdf`` (str): the robot's URDF (default: the one the plant loads, of the run's world ``run.world_dir``,
  whose rack it draws too).
  ``allow_parameters`` (bool, false): offer the control nodes' ROS 2 parameters to the clients (the
  protocol's ``parameters`` capability: Foxglove's Parameters panel; ``piperack run --foxglove
  --allow-parameters``, ``piperack foxglove --allow-parameters``), piperack.nodes.parameter_bridge.

It serves, as ROS 2 messages (CDR, ``ros2msg`` schemas, the topic names of the bag; docs/VIEWING.md):
the viewer's topics of piperack.viz.scene (``robot_description``, ``tf_static``, ``rack/markers``,
``tf``, ``rack/probe_force``), the time series ``plant/truth``, ``mpc/status``, ``arm/status`` with
``diagnostics``, and ``joint_states`` (for plots of the joint angles).  The newest sample per tick of each
(every diagnostics message), so a client gets at most ``rate_hz`` updates per second per channel.
Cheap by construction, so the control loop never waits for it:

- batched reception (piperack.nodes.executor) every 1/``rate_hz`` of wall time: a sample costs no
  wake-up of its own, and the subscriptions (raw CDR, no deserialisation) keep only the samples a tick
  uses (the newest one; a few joint states and odometries, to pair them by stamp; every diagnostics
  message);
- a tick after each batch (and every 1/``rate_hz`` while none comes; no timer, so no wake-up of its
  own) sends what is new since the last one, and only to channels a client subscribed to; transforms
  are computed per tick (the newest joint states with the odometry of the same stamp), not per control
  step, by the viewer's fast paths (piperack.viz.messages);
- the latched messages (``robot_description``, ``tf_static``, ``rack/markers``: the pipes and the
  planned path) are sent again whenever a client subscribes to them, and ``rack/markers`` when the
  path comes.

Read-only unless ``allow_parameters``: the server offers no publishing or services to its clients, and
parameters only when allowed (the names ``/mpc_node.mpc.horizon``, as foxglove_bridge's; a get or set
is forwarded to the node's parameter services on a thread of its own, never the ticks'; what a node
refuses, or a node that does not answer, reaches every client as an error status naming it, with the
request's id as the status's id).  Without it, a parameter request is refused by a status saying to
restart with ``--allow-parameters`` (:data:`PARAMETERS_OFF`).  Clients asking for
the WebSocket subprotocol ``foxglove.sdk.v1`` (the Foxglove app) or its former name
``foxglove.websocket.v1`` (ws-protocol's clients, older Lichtblick) are both served: the SDK's server
listens on a loopback port behind a front on ``address``:``port`` (piperack.viz.ws_front).
"""
from __future__ import annotations

import threading
import time
from collections import deque

import foxglove
from foxglove.websocket import Capability, StatusLevel, WebSocketServer
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from piperack import interface
from piperack.bag.recorder import message_class
from piperack.bag.viewer import viewer_stream
from piperack.core.config import ConfigError
from piperack.nodes import common
from piperack.nodes.common import PiperackNode, main_for
from piperack.nodes.executor import LeanExecutor
from piperack.nodes.parameter_bridge import Answer, ParameterBridge
from piperack.viz import messages as mx
from piperack.viz import scene
from piperack.viz.ws_front import WebSocketFront

NAME = interface.FOXGLOVE
# Contract topics forwarded as they are (their newest sample per tick; every /diagnostics message).
SERIES = {interface.TRUTH: 'std_msgs/msg/Float64MultiArray', interface.MPC_STATUS: 'std_msgs/msg/Float64MultiArray',
          interface.ARM_STATUS: 'std_msgs/msg/Float64MultiArray',
          interface.DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray'}
# Forwarded too: the joint states (the newest per tick, like /tf), so a Plot panel of joint angles works live.
FORWARDED = {**SERIES, scene.JOINT_STATES: scene.INPUTS[scene.JOINT_STATES]}
PAIRING_DEPTH = 4  # joint states and odometry kept to pair by stamp (they arrive within one period)
PARAMETERS_OFF = ('parameters are off in this live view: restart with --allow-parameters '
                  '(piperack run ... --foxglove --allow-parameters, or piperack foxglove --allow-parameters)')
# The SDK's refusals of parameter requests when the server does not offer them, said in our words by the
# front (piperack.viz.ws_front.StatusRewriter).
SDK_REFUSALS = {'Server does not support parameters capability': PARAMETERS_OFF,
                'Server does not support parametersSubscribe capability': PARAMETERS_OFF}


def _newest(depth: int) -> QoSProfile:
    """Reliable and volatile like the contract's state and series, but only ``depth`` samples kept: with
    batched reception a tick takes what is in the history, and it needs no older sample."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


class _Listener(foxglove.ServerListener):
    """Server listener (called on the SDK's threads): a client subscribed to a channel; the parameter
    requests, answered by ``parameters`` (only called when the server offers them)."""

    def __init__(self) -> None:
        self.topics: set[str] = set()
        self.lock = threading.Lock()
        self.parameters: ParameterBridge | None = None
        self.server: WebSocketServer | None = None

    def on_subscribe(self, client, channel) -> None:
        with self.lock:
            self.topics.add(channel.topic)

    def _answer(self, answer: Answer, request_id: str | None) -> list[foxglove.Parameter]:
        if answer.errors and self.server is not None:
            self.server.publish_status('; '.join(answer.errors), StatusLevel.Error, id=request_id)
        return answer.parameters

    def on_get_parameters(self, client, param_names: list[str], request_id: str | None = None
                          ) -> list[foxglove.Parameter]:
        assert self.parameters is not None   # the SDK calls it only with the capability
        return self._answer(self.parameters.get(param_names), request_id)

    def on_set_parameters(self, client, parameters: list[foxglove.Parameter], request_id: str | None = None
                          ) -> list[foxglove.Parameter]:
        assert self.parameters is not None
        return self._answer(self.parameters.set(parameters), request_id)

    def take(self) -> set[str]:
        with self.lock:
            out, self.topics = self.topics, set()
        return out


class FoxgloveNode(PiperackNode):
    def __init__(self) -> None:
        super().__init__(NAME)
        params = {n: p.value for n, p in self.get_parameters_by_prefix('').items()}
        port, address = int(params.get('port', 8765)), str(params.get('address', '127.0.0.1'))
        rate = float(params.get('rate_hz', 30.0))
        if not rate > 0.0:
            raise ConfigError(f'{common.params_file()}: {NAME}.rate_hz: must be > 0, got {rate}')
        self.reception_batch_s = 1.0 / rate
        self.stream = viewer_stream(params.get('urdf') or None, params.get('run.world_dir', ''))
        self._read_joints = mx.JointStateReader()
        allow = params.get('allow_parameters', False)
        if not isinstance(allow, bool):
            raise ConfigError(f'{common.params_file()}: {NAME}.allow_parameters: must be true or false, got {allow!r}')
        self.fox_context = foxglove.Context()
        self.listener = _Listener()
        # The SDK's server on a loopback port of its own, behind the front on the public address: the
        # front also admits clients asking for the protocol's former name (piperack.viz.ws_front).
        self.server = foxglove.start_server(name='piperack', host='127.0.0.1', port=0, context=self.fox_context,
                                            capabilities=[Capability.Parameters] if allow else [],
                                            server_listener=self.listener)
        self.listener.server = self.server
        try:
            self.front = WebSocketFront(address, port, self.server.port, refusals=None if allow else SDK_REFUSALS)
        except OSError as exc:
            self.server.stop()
            raise ConfigError(f'{NAME}: cannot serve on {address}:{port}: {exc.strerror or exc} '
                              '(choose another with --port)') from None
        self.port = self.front.port
        ns = self.get_namespace()
        if allow:
            self.listener.parameters = ParameterBridge(self.context, ns, self.server.publish_parameter_values)
        self.channels = {name: foxglove.Channel(
            interface.resolve(name, ns), message_encoding='cdr', context=self.fox_context,
            schema=foxglove.Schema(name=msgtype, encoding='ros2msg', data=mx.schema(msgtype).encode()))
            for name, msgtype in {**scene.OUTPUTS, **FORWARDED}.items()}
        self._joints: deque[bytes] = deque(maxlen=PAIRING_DEPTH)
        self._odom: deque[bytes] = deque(maxlen=PAIRING_DEPTH)
        self._newest: dict[str, bytes] = {}
        self._diagnostics: deque[bytes] = deque(maxlen=100)
        self._tf_stamp = -1
        self.viewer_error = ''
        self._resend = set(scene.LATCHED)
        self.sent = 0
        for name, msgtype in {**scene.INPUTS, **SERIES}.items():
            qos = (common.LATCHED if name == scene.PATH else common.SERIES if name == interface.DIAGNOSTICS
                   else _newest(PAIRING_DEPTH) if name in (scene.JOINT_STATES, scene.ODOM) else _newest(1))
            self.create_subscription(message_class(msgtype), name, lambda data, n=name: self._keep(n, data), qos,
                                     raw=True)
        self._period = 1.0 / rate
        self._fresh = False
        self._next_tick = 0.0
        offered = f'parameters of {", ".join(interface.PARAMETER_NODES)}' if allow else 'read-only'
        self.get_logger().info(f'Foxglove WebSocket server on ws://{address}:{self.port} ({rate:g} Hz, {offered})')
        self.diagnostics.report('OK', 'serving', url=f'ws://{address}:{self.port}')

    def _keep(self, name: str, data: bytes) -> None:
        self._fresh = True
        if name == scene.JOINT_STATES:
            self._joints.append(data)
            self._newest[name] = data
        elif name == scene.ODOM:
            self._odom.append(data)
        elif name == interface.DIAGNOSTICS:
            self._diagnostics.append(data)
        else:
            self._newest[name] = data

    def _log(self, name: str, data: bytes, ns: int) -> None:
        self.channels[name].log(data, log_time=ns)
        self.sent += 1

    def publish(self) -> None:
        """One tick: what is new since the last one, to the channels that have a subscriber."""
        now = self.get_clock().now().nanoseconds
        wanted = {name for name, ch in self.channels.items() if ch.has_sinks()}
        resend = self._resend | {n for n in scene.LATCHED
                                 if interface.resolve(n, self.get_namespace()) in self.listener.take()}
        self._resend = set()
        for name, data in self.stream.static() if resend else ():
            if name in resend and name in wanted:
                self._log(name, data, 0)
            elif name in resend:
                self._resend.add(name)  # no subscriber yet: at the first one
        if scene.TF in wanted and not self.viewer_error:
            try:
                self._transforms()
            except ValueError as exc:  # joint states that do not match the URDF: the rest is still served
                self.viewer_error = f'no transforms: {exc}'
                self.diagnostics.report('ERROR', self.viewer_error)
        for name in (scene.PATH, scene.WRENCH):
            data = self._newest.pop(name, None)
            if data is not None:
                for out, payload in self.stream.feed(name, data):  # the scene keeps the path for later
                    if out in wanted:
                        self._log(out, payload, now)
        for name in FORWARDED:
            data = self._newest.pop(name, None)
            if data is not None and name in wanted:
                self._log(name, data, now)
        while self._diagnostics:
            data = self._diagnostics.popleft()
            if interface.DIAGNOSTICS in wanted:
                self._log(interface.DIAGNOSTICS, data, now)

    def _transforms(self) -> None:
        """/tf of the newest joint states whose odometry (same stamp) is in, if not sent yet."""
        if not self._joints:
            return
        poses = dict(mx.odometry_pose(data) for data in self._odom)
        for data in reversed(self._joints):
            stamp, names, positions = self._read_joints(data)
            if stamp <= self._tf_stamp:
                return
            if stamp in poses:
                self._tf_stamp = stamp
                self._log(scene.TF, self.stream.transforms(stamp, names, positions, scene.rover_pose(poses[stamp])),
                          stamp)
                return

    def run(self, executor: LeanExecutor) -> None:
        """Spin; a tick (:meth:`publish`) after each batch of samples (taken every 1/rate_hz: batched
        reception) and every 1/rate_hz while none come (the latched messages for a client subscribing
        to a paused graph): the ticks need no timer, so they cost no wake-up of their own."""
        try:
            while self.context.ok():
                executor.spin_once(timeout_sec=self._period)
                now = time.monotonic()
                if self._fresh or now >= self._next_tick:
                    self._fresh, self._next_tick = False, now + self._period
                    self.publish()
        finally:   # the SDK first: it closes its clients' WebSockets properly, through the front
            self.server.stop()
            self.front.stop()
            if self.listener.parameters is not None:
                self.listener.parameters.close()


def main(args: list[str] | None = None) -> int:
    return main_for(FoxgloveNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
