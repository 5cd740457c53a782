"""See the robot: the bag opens as a 3D robot and `piperack run --foxglove` serves it live.

Two short Case-2 nominal runs (exact sensing), both recorded: one plain, one with the Foxglove live
view and a WebSocket client written against the published Foxglove protocol, not the SDK's client
(piperack.viz.ws_client: ws-protocol v1, JSON ``serverInfo``/``advertise``, a ``subscribe``, binary
MESSAGE_DATA frames).
The bag is read with Foxglove's `mcap` and `mcap-ros2-support` readers, not piperack code.
"""
from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from mcap.reader import make_reader
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory

from piperack import interface
from piperack.viz import layout
from piperack.viz.frames import RobotFrames
from piperack.viz.ws_client import SUBPROTOCOLS, FoxgloveWsClient

from system_helpers import ROOT, Run, command, domain, scenario, served_port

pytestmark = [pytest.mark.ros, pytest.mark.slow]
DURATION = '2.0'
WANTED = ('/tf', '/plant/truth', '/robot_description', '/rack/markers', '/mpc/status', '/joint_states')
LEGACY = ['foxglove.websocket.v1']   # what ws-protocol's clients ask for (docs/VIEWING.md)
# Wall-time and CPU figures differ between any two runs; everything else of the summary must not.
TIMING = {'real_time_factor', 'mpc_solve_ms', 'controller_step_ms', 'command_wait_ms', 'plant_step_ms',
          'wall_time_s', 'run_dir', 'cpu_ms_per_step'}


def decoded(client: FoxgloveWsClient, topic: str) -> list:
    """The messages of ``topic`` the client received, decoded by mcap_ros2 from the schema the server
    advertised."""
    out, decoders = [], {}
    for r in client.received:
        ch = r.channel
        if ch['topic'] != topic:
            continue
        if ch['id'] not in decoders:
            assert ch['encoding'] == 'cdr' and ch['schemaEncoding'] == 'ros2msg'
            schema = Schema(id=ch['id'], name=ch['schemaName'], encoding='ros2msg', data=ch['schema'].encode())
            decoders[ch['id']] = DecoderFactory().decoder_for('cdr', schema)
        out.append(decoders[ch['id']](r.payload))
    return out


def start(run_dir: Path, slot: int, *args: str) -> subprocess.Popen:
    return subprocess.Popen(command(scenario('case2_nominal.yaml'), run_dir, slot, '--duration', DURATION,
                                    '--bag-dir', str(run_dir / 'bags'), *args),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT)


def finish(proc: subprocess.Popen, run_dir: Path) -> Run:
    out, _ = proc.communicate(timeout=300)
    return Run(proc.returncode, out, '', run_dir)


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    """(plain run, run with --foxglove, the client that watched the second, a second one asking for the
    protocol's former name only, subscribed to /joint_states)."""
    tmp = tmp_path_factory.mktemp('viewer')
    plain = finish(start(tmp / 'plain', 6), tmp / 'plain')
    client = FoxgloveWsClient(wanted=lambda channel: channel['topic'] in WANTED)
    legacy = FoxgloveWsClient(wanted=lambda channel: channel['topic'] == '/joint_states', subprotocols=LEGACY)
    client.start()
    legacy.start()
    proc = start(tmp / 'live', 7, '--foxglove', '0')
    try:
        client.port = legacy.port = served_port(tmp / 'live' / 'logs' / 'foxglove_node.log', proc)
        live = finish(proc, tmp / 'live')
    finally:
        for c in (client, legacy):
            c.stop.set()
        proc.kill()
        for c in (client, legacy):
            c.join(timeout=10)
    return plain, live, client, legacy


def bag_messages(run: Run, topics: list[str]) -> dict[str, list]:
    mcap_file, = (run.run_dir / 'bags').glob('*/*.mcap')
    out: dict[str, list] = {t: [] for t in topics}
    with mcap_file.open('rb') as f:
        for _, channel, _, decoded in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=topics):
            out[channel.topic].append(decoded)
    return out


def truth_rows(messages) -> dict[float, dict[str, float]]:
    rows = {}
    for m in messages:
        row = dict(zip(m.layout.dim[0].label.split(','), m.data))
        rows[round(row['t'], 6)] = row
    return rows


def tip_in_world(tf) -> np.ndarray:
    by_child = {t.child_frame_id: t for t in tf.transforms}
    frame, pose = 'probe_tip', pin.SE3.Identity()
    while frame != 'world':
        t = by_child[frame]
        r, p = t.transform.rotation, t.transform.translation
        pose = pin.SE3(pin.Quaternion(r.w, r.x, r.y, r.z).toRotationMatrix(), np.array([p.x, p.y, p.z])) * pose
        frame = t.header.frame_id
    return pose.translation


def test_bag_tf_places_every_link_and_the_probe_tip_of_the_truth(runs):
    plain, *_ = runs
    assert plain.returncode == 0, plain.stdout
    bag = bag_messages(plain, ['/tf', '/plant/truth', '/joint_states', '/robot_description', '/tf_static'])
    links = set(RobotFrames().links)
    truth = truth_rows(bag['/plant/truth'])
    # Every step of 2 s at 100 Hz (the plant re-sends the step-0 state until its commands arrive).
    steps = {(m.header.stamp.sec, m.header.stamp.nanosec) for m in bag['/joint_states']}
    assert len(bag['/tf']) == len(steps) == len(truth) == 201
    worst = 0.0
    for tf in bag['/tf']:
        assert {t.child_frame_id for t in tf.transforms} == links
        stamp = tf.transforms[0].header.stamp
        row = truth[round(stamp.sec + stamp.nanosec * 1e-9, 6)]
        worst = max(worst, float(np.abs(tip_in_world(tf) - [row['ee_x'], row['ee_y'], row['ee_z']]).max()))
    assert worst < 1e-4
    urdf, = bag['/robot_description']
    assert urdf.data.startswith('<?xml') and 'arm_joint_21' in urdf.data
    assert {t.child_frame_id for t in bag['/tf_static'][0].transforms} == {'rack_base', 'support_pipe',
                                                                            'inspected_pipe'}


def test_the_layout_plots_fields_the_nodes_publish(runs):
    plain, *_ = runs
    bag = bag_messages(plain, [interface.resolve(t) for t in layout.FIELDS])
    for topic, fields in layout.FIELDS.items():
        published = bag[interface.resolve(topic)][-1].layout.dim[0].label.split(',')
        assert set(fields) <= set(published), (topic, set(fields) - set(published))


def test_live_client_decodes_the_runs_transforms_and_theta(runs):
    """What the client decodes is the run: every /tf places the probe tip where the run's truth (its
    bag) has it at that stamp, every θ sample is the bag's.  No rate is asserted here: foxglove_node
    ticks per second of wall time (rate_hz, docs/VIEWING.md), so its updates per second of *sim* time
    depend on how fast this lockstep run steps on the machine (a bound of 20 per sim second failed
    whenever the stepping ran faster than 1.5x real time); piperack.bench.viewer_bench measures the
    rate per wall second."""
    _, live, client, _ = runs
    assert live.returncode == 0, live.stdout
    assert client.error is None, repr(client.error)
    assert client.subprotocol in SUBPROTOCOLS
    assert client.server_info['capabilities'] == []   # read-only: no publishing, services or parameters
    topics = {ch['topic'] for ch in client.channels.values()}
    assert set(WANTED) | {'/tf_static', '/arm/status', '/diagnostics'} <= topics
    truth = truth_rows(bag_messages(live, ['/plant/truth'])['/plant/truth'])
    tfs = decoded(client, '/tf')
    stamps = [t.transforms[0].header.stamp.sec + t.transforms[0].header.stamp.nanosec * 1e-9 for t in tfs]
    assert len(tfs) > 5 and np.all(np.diff(stamps) > 0)
    assert {t.child_frame_id for t in tfs[-1].transforms} == set(RobotFrames().links)
    worst = 0.0
    for tf, stamp in zip(tfs, stamps):
        row = truth[round(stamp, 6)]
        worst = max(worst, float(np.abs(tip_in_world(tf) - [row['ee_x'], row['ee_y'], row['ee_z']]).max()))
    assert worst < 1e-4
    thetas = [dict(zip(m.layout.dim[0].label.split(','), m.data)) for m in decoded(client, '/plant/truth')]
    t = np.array([row['t'] for row in thetas])
    assert len(t) > 5 and np.all(np.diff(t) > 0)
    for row in thetas:   # the same sample as the bag's (NaN where the bag has NaN)
        same = truth[round(row['t'], 6)]
        assert row.keys() == same.keys()
        assert np.array_equal(list(row.values()), list(same.values()), equal_nan=True), row['t']
    assert all(np.isfinite(row['theta']) for row in thetas)
    assert len(decoded(client, '/robot_description')) >= 1   # latched: sent to the client that subscribed
    assert any(m.ns == 'pipes' for a in decoded(client, '/rack/markers') for m in a.markers)


def test_live_joint_states_are_the_runs_decimated_and_reach_a_client_of_the_former_name(runs):
    """/joint_states is served for plots of the joint angles, to a client asking for the subprotocol
    ``foxglove.websocket.v1`` only (which the SDK alone refuses): each one it gets is the bag's of
    its stamp, in stamp order (the plant sends its first state again until its first commands come), and
    fewer than the run's (the newest per tick, as /tf)."""
    _, live, _, client = runs
    assert client.error is None, repr(client.error)
    assert client.subprotocol == LEGACY[0]
    states = bag_messages(live, ['/joint_states'])['/joint_states']
    bag = {stamp_s(m.header): m for m in states}
    got = decoded(client, '/joint_states')
    stamps = [stamp_s(m.header) for m in got]
    assert 5 < len(got) < len(states) and np.all(np.diff(stamps) >= 0) and stamps[-1] > stamps[0]
    for m, stamp in zip(got, stamps):
        assert list(m.name) == list(bag[stamp].name)
        assert np.array_equal(m.position, bag[stamp].position), stamp


def stamp_s(header) -> float:
    return round(header.stamp.sec + header.stamp.nanosec * 1e-9, 6)


def test_the_live_view_leaves_the_run_unchanged(runs):
    plain, live, *_ = runs
    assert plain.returncode == live.returncode == 0, plain.stdout + live.stdout
    a, b = plain.summary, live.summary
    assert {k: v for k, v in a.items() if k not in TIMING} == {k: v for k, v in b.items() if k not in TIMING}
    for name, values in plain.series['truth'].items():
        if name in ('command_wait_ms', 'plant_step_ms'):   # wall time
            continue
        assert np.array_equal(values, live.series['truth'][name], equal_nan=True), name
    assert 'foxglove_node' in b['cpu_ms_per_step'] and 'foxglove_node' not in a['cpu_ms_per_step']


def test_a_port_in_use_is_a_clear_error(tmp_path):
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain(8)))
        proc = subprocess.run([sys.executable, '-m', 'piperack.cli.main', 'foxglove', '--port', str(port)],
                              capture_output=True, text=True, timeout=60, cwd=ROOT, env=env)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert f'foxglove_node: cannot serve on 127.0.0.1:{port}' in proc.stderr
    assert 'Address already in use' in proc.stderr
