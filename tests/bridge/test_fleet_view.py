"""The fleet view: robots from keys, states and events (pure), and the zenoh monitor fed by real sessions
through a real router (`piperack zenoh-router`), with the bridge's route tokens and CDR payloads."""
from __future__ import annotations

import io
import json
import threading

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from piperack.bridge import fleet
from piperack.bridge.tokens import QosKey, route_token

from bridge_helpers import client_session, free_port, start_router, wait_for

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def truth_cdr(t: float, theta: float, force: float = 0.0, fell: float = 0.0) -> bytes:
    T = TYPESTORE.types
    names = ('t', 'theta', 'probe_force_z_N', 'fell')
    msg = T['std_msgs/msg/Float64MultiArray'](
        layout=T['std_msgs/msg/MultiArrayLayout'](
            dim=[T['std_msgs/msg/MultiArrayDimension'](label=','.join(names), size=4, stride=4)], data_offset=0),
        data=np.array([t, theta, force, fell], dtype=np.float64))
    return bytes(TYPESTORE.serialize_cdr(msg, fleet.TRUTH_TYPE))


def diagnostics_cdr(statuses: list[tuple[str, int, str]]) -> bytes:
    T = TYPESTORE.types
    msg = T['diagnostic_msgs/msg/DiagnosticArray'](
        header=T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](sec=0, nanosec=0), frame_id=''),
        status=[T['diagnostic_msgs/msg/DiagnosticStatus'](level=level, name=name, message=message, hardware_id='',
                                                          values=[])
                for name, level, message in statuses])
    return bytes(TYPESTORE.serialize_cdr(msg, fleet.DIAGNOSTICS_TYPE))


# ------------------------------------------------------------------------------------------- pure
@pytest.mark.parametrize('key, robot', [('rover1/plant/truth', 'rover1'), ('plant/truth', ''),
                                        ('site/a/rover2/plant/truth', 'site/a/rover2'),
                                        ('rover1/plant/truth/x', None), ('rover1/xplant/truth', None),
                                        ('rover1/diagnostics', None)])
def test_robot_of_truth_keys(key, robot):
    assert fleet.robot_of(key, fleet.TRUTH_SUFFIX) == robot


def test_robot_of_route_knows_both_topics():
    assert fleet.robot_of_route('rover3/diagnostics') == 'rover3'
    assert fleet.robot_of_route('rover3/plant/truth') == 'rover3'
    assert fleet.robot_of_route('rover3/joint_states') is None


def test_states_and_events_of_a_robot_through_its_life():
    state = fleet.FleetState(stale_after_s=0.5)
    events = state.route_announced('rover1/plant/truth', 'z1', now=10.0)
    assert events == [{'event': 'appeared', 'robot': '/rover1'}]
    assert state.route_announced('rover1/diagnostics', 'z1', now=10.0) == []
    assert state.rows(10.1)[0]['state'] == 'stale'          # announced, no ground truth yet
    assert state.truth('rover1', {'t': 0.01, 'theta': -0.17, 'probe_force_z_N': 0.0}, now=10.2) == []
    row = state.rows(10.3)[0]
    assert (row['state'], row['theta'], row['samples'], row['t']) == ('running', -0.17, 1, 0.01)
    assert state.tick(10.6) == []                            # 0.4 s old: still running
    assert state.tick(10.8) == [{'event': 'stale', 'robot': '/rover1', 'age_s': 0.6, 't': 0.01}]
    assert state.tick(11.0) == []                            # reported once
    stale = state.rows(11.0)[0]
    assert (stale['state'], stale['age_s'], stale['theta']) == ('stale', 0.8, -0.17)  # last state kept
    assert state.truth('rover1', {'t': 0.02, 'theta': -0.16}, now=11.1) == [
        {'event': 'running', 'robot': '/rover1', 't': 0.02}]
    assert state.truth('rover1', {'t': 0.03, 'theta': 0.4, 'fell': 1.0}, now=11.2) == [
        {'event': 'fell', 'robot': '/rover1', 't': 0.03}]
    assert state.rows(20.0)[0]['state'] == 'fell'            # a fall stays a fall, however old
    assert state.route_retired('rover1/plant/truth', now=20.0) == []
    assert state.route_retired('rover1/diagnostics', now=20.0) == [
        {'event': 'vanished', 'robot': '/rover1', 'age_s': 8.8}]   # fallen: stays 'fell'
    assert state.rows(20.0)[0]['announced'] is False
    assert state.route_announced('rover1/plant/truth', 'z2', now=21.0) == [{'event': 'appeared', 'robot': '/rover1'}]


def test_a_robot_whose_bridge_left_is_stale_at_once():
    state = fleet.FleetState(stale_after_s=10.0)
    state.route_announced('r/plant/truth', 'z', now=0.0)
    state.truth('r', {'t': 1.0, 'theta': 0.01}, now=1.0)
    assert state.route_retired('r/plant/truth', now=1.1) == [
        {'event': 'vanished', 'robot': '/r', 'age_s': 0.1}, {'event': 'stale', 'robot': '/r', 'age_s': 0.1, 't': 1.0}]
    assert state.rows(1.1)[0]['state'] == 'stale'


def test_data_before_tokens_makes_one_appearance():
    state = fleet.FleetState()
    assert state.truth('r', {'t': 0.0, 'theta': 0.0}, now=1.0) == [{'event': 'appeared', 'robot': '/r'}]
    assert state.route_announced('r/plant/truth', 'z', now=1.0) == []


def test_diagnostics_aggregate_the_latest_level_of_every_status():
    state = fleet.FleetState()
    state.diagnostics('r', [('mpc_node', 0, 'ok'), ('arm_controller_node', 1, 'holding')], now=1.0)
    record = state.robots['r']
    assert (record.level, record.worst_status) == (1, 'arm_controller_node: holding')
    state.diagnostics('r', [('arm_controller_node', 0, 'tracking')], now=2.0)
    assert record.level == 0
    state.diagnostics('r', [('plant_node', 2, 'fell')], now=3.0)
    assert (record.level, record.worst_status) == (2, 'plant_node: fell')
    assert record.diagnostics_latency_s is None
    state.diagnostics('r', [], now=4.0, latency_s=0.3)
    state.diagnostics('r', [], now=5.0, latency_s=0.1)
    row = state.rows(5.0)[0]
    assert (row['diagnostics_latency_s'], row['diagnostics_latency_max_s']) == (0.1, 0.3)


def test_stale_after_must_be_positive():
    with pytest.raises(ValueError, match='stale_after_s must be positive'):
        fleet.FleetState(0.0)


def test_table_shows_state_age_and_gone_robots():
    state = fleet.FleetState(0.5)
    state.route_announced('rover2/plant/truth', 'z', now=0.0)
    state.truth('rover2', {'t': 1.5, 'theta': 0.00123, 'probe_force_z_N': 6.01}, now=0.0)
    state.diagnostics('rover2', [('plant_node', 1, 'late')], now=0.0, latency_s=0.0421)
    state.route_retired('rover2/plant/truth', now=2.0)
    table = fleet.render_fleet_table(state.rows(2.0))
    line = table.splitlines()[2]
    assert line.split()[:10] == ['/rover2', 'stale', '2.0s', '(gone)', '1.50', '0.00123', '6.010', 'WARN', '0.042', '1']
    assert line.endswith('plant_node: late')


def test_truth_fields_need_their_labels():
    T = TYPESTORE.types
    msg = T['std_msgs/msg/Float64MultiArray'](layout=T['std_msgs/msg/MultiArrayLayout'](dim=[], data_offset=0),
                                              data=np.zeros(2))
    with pytest.raises(ValueError, match='without its label'):
        fleet.truth_fields(msg)


# ------------------------------------------------------------------------------ through a router
@pytest.fixture
def router(processes):
    endpoint = f'tcp/127.0.0.1:{free_port()}'
    start_router(processes, endpoint)
    return endpoint


def robot_session(endpoint: str, robot: str):
    """A zenoh session announcing and publishing like a robot's bridge with namespace /<robot>."""
    session = client_session(endpoint)
    zid = str(session.zid())
    qos = QosKey(type_hash=None)
    tokens = [session.liveliness().declare_token(route_token('MP', zid, f'{robot}/{topic}', ros_type, qos))
              for topic, ros_type in ((fleet.TRUTH_SUFFIX, fleet.TRUTH_TYPE),
                                      (fleet.DIAGNOSTICS_SUFFIX, fleet.DIAGNOSTICS_TYPE))]
    return session, tokens


def test_monitor_sees_robots_appear_report_and_vanish(router):
    events: list[dict] = []
    truths: list[tuple[str, float]] = []
    lock = threading.Lock()

    def on_event(event):
        with lock:
            events.append(event)

    def on_truth(robot, fields, now):
        truths.append((robot, fields['t']))

    monitor_session = client_session(router)
    monitor = fleet.FleetMonitor(monitor_session, 0.5, on_event, on_truth)
    robots = {name: robot_session(router, name) for name in ('rover1', 'rover2')}
    try:
        wait_for(lambda: {e['robot'] for e in events if e['event'] == 'appeared'} == {'/rover1', '/rover2'}, 10,
                 'both robots announced')
        r1, _ = robots['rover1']
        r1.put('rover1/diagnostics', diagnostics_cdr([('plant_node', 1, 'slow')]))
        r1.put('rover1/plant/truth', b'\x00\x01\x00\x00garbage')
        for k in range(50):
            for name, (session, _) in robots.items():
                session.put(f'{name}/plant/truth', truth_cdr(0.01 * k, -0.1 + 0.001 * k))
        wait_for(lambda: len(truths) == 100 and monitor.records()['rover1'].level == 1, 10,
                 'every sample of both robots')
        assert 0.0 <= monitor.records()['rover1'].diagnostics_latency_s < 5.0  # stamped by the sender
        for name in ('rover1', 'rover2'):
            assert [t for robot, t in truths if robot == name] == [0.01 * k for k in range(50)]
        assert [e['event'] for e in events if e['robot'] == '/rover1'].count('undecodable') == 1
        assert monitor.records()['rover1'].decode_errors == 1
        session2, tokens2 = robots.pop('rover2')
        for token in tokens2:
            token.undeclare()
        session2.close()
        wait_for(lambda: any(e['event'] == 'vanished' and e['robot'] == '/rover2' for e in events), 10,
                 'rover2 vanished')
        assert any(e['event'] == 'stale' and e['robot'] == '/rover2' for e in events)
        rows = {row['robot']: row for row in monitor.tick()}
        assert rows['/rover2']['state'] == 'stale' and rows['/rover2']['announced'] is False
        assert rows['/rover2']['theta'] == pytest.approx(-0.1 + 0.049)  # last state stays readable
    finally:
        monitor.close()
        monitor_session.close()
        for session, _ in robots.values():
            session.close()


class RunningSeen(io.StringIO):
    """The watch's output; ``seen`` is set once a JSON row shows the robot running with its truth."""

    def __init__(self) -> None:
        super().__init__()
        self.seen = threading.Event()

    def write(self, text: str) -> int:
        for line in text.splitlines():
            row = json.loads(line)
            if row.get('state') == 'running' and row.get('force_N') == 3.0:
                self.seen.set()
        return super().write(text)


def test_watch_json_lines(router):
    """The JSON lines of `piperack telemetry fleet --json`: the robot's appearance, then rows that show it
    running with its truth.  The watch ends at the first such row (``stop``): how long the route from
    the robot to this session takes on a loaded machine is not the test's business (60 s bound)."""
    session = client_session(router)
    robot, _ = robot_session(router, 'rover7')
    out = RunningSeen()
    stop = threading.Event()

    def publish():
        k = 0
        while not stop.is_set():
            robot.put('rover7/plant/truth', truth_cdr(0.01 * k, 0.002, 3.0))
            k += 1
            stop.wait(0.01)

    publisher = threading.Thread(target=publish)
    publisher.start()
    try:
        assert fleet.watch(lambda on_event, on_truth: fleet.FleetMonitor(session, 0.5, on_event, on_truth), 'json',
                           timeout=60.0, out=out, refresh=0.1, stop=out.seen) == 0
    finally:
        stop.set()
        publisher.join()
        robot.close()
        session.close()
    lines = [json.loads(line) for line in out.getvalue().splitlines()]
    assert {'event': 'appeared', 'robot': '/rover7'}.items() <= lines[0].items()
    rows = [line for line in lines if 'state' in line]
    assert rows and rows[-1]['state'] == 'running' and rows[-1]['force_N'] == 3.0 and rows[-1]['theta'] == 0.002


def test_fleet_plot_draws_theta_and_force_of_every_robot(tmp_path):
    from matplotlib.figure import Figure
    plot = fleet.FleetPlot()
    for k in range(20):
        plot('rover1', {'theta': 0.01 * k, 'probe_force_z_N': 3.0}, now=100.0 + 0.01 * k)
        plot('rover2', {'theta': -0.01 * k}, now=100.0 + 0.01 * k)
    figure = Figure()
    plot.draw(figure)
    theta_axes, force_axes = figure.axes
    assert [line.get_label() for line in theta_axes.lines] == ['/rover1', '/rover2']
    assert list(force_axes.lines[0].get_ydata()) == [3.0] * 20
    assert all(y != y for y in force_axes.lines[1].get_ydata())   # no force field: NaN, not 0
    figure.savefig(tmp_path / 'fleet.png')
