"""Fleet monitoring through a chain of two Zenoh routers (docs/ZENOH.md, "Fleet monitoring").

Three robots, each in a ROS domain of its own with its own bridge (a client of router A): rover1 live
(Case 1, lockstep, every node its own process, `piperack run --namespace rover1 --bridge`), rover2 and
rover3 replays of the committed sample bag (`piperack replay`) whose bridges put their keys under their
namespace.  Router B connects to router A; the fleet view is a client of router B.

Claims: the view sees all three robots; every ground-truth sample of every robot arrives (the stamps
equal the robot's own, none missing, none twice); the live robot's summary is the one of the run
without monitoring (tests/system/expected_summaries.json); a robot killed mid-run is stale within 1 s
and its last state stays readable; router A restarted mid-run: the view recovers by itself and the
robots never stall (the bridge took every sample the replay published).
"""
from __future__ import annotations

import json
import sys
import threading
import time
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from piperack import labels
from piperack.bridge import fleet

from system_helpers import ROOT, Run, scenario, summary_differences

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'bridge'))
from bridge_helpers import (  # noqa: E402
    PYTHON,
    Processes,
    client_session,
    free_port,
    start_router,
    wait_for,
    write_bridge_params,
)

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.timeout(240)]
SAMPLE_BAG = ROOT / 'bags' / 'samples' / 'case2_excerpt'
STALE_AFTER_S = 0.5
STALE_DEADLINE_S = 1.0     # the requirement: a killed robot shows as stale within 1 s


# This module's ROS domains, one per robot (the tests run one after the other).  Below 102: above, Fast
# DDS's ports fall in Linux's ephemeral port range, where any socket (a free_port() here) may hold them.
DOMAINS = {'rover1': 64, 'rover2': 65, 'rover3': 66}


def ros_env(domain: int) -> dict[str, str]:
    import os
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED='1')


def bag_truth_stamps(bag: Path) -> list[float]:
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == '/plant/truth']
        return [labels.as_mapping(msg.layout.dim[0].label, msg.data)['t']
                for msg in (reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=conns))]


class Mesh:
    """Router A (the robots'), router B (connected to A, the monitor's), and the robots' processes."""

    def __init__(self, processes: Processes, tmp: Path) -> None:
        self.processes, self.tmp = processes, tmp
        self.a = f'tcp/127.0.0.1:{free_port()}'
        self.b = f'tcp/127.0.0.1:{free_port()}'
        self.router_a = start_router(processes, self.a, 'router_a')
        self.router_b = start_router(processes, self.b, 'router_b', connect=self.a)

    def bridge_params(self, name: str, namespace: str = '/'):
        return write_bridge_params(self.tmp / f'{name}_bridge.yaml', mode='client', connect=[self.a], listen=[],
                                   namespace=namespace)

    def replay_robot(self, name: str, domain: int):
        """The bridge and the replay of a robot replayed from the sample bag; the replay waits for the
        bridge's subscription on every topic before its first message."""
        env = ros_env(domain)
        bridge = self.processes.start(f'{name}_bridge', [
            PYTHON, '-m', 'piperack.nodes.zenoh_bridge_node', '--ros-args', '--params-file',
            str(self.bridge_params(name, f'/{name}'))], env)
        replay = self.processes.start(f'{name}_replay', [
            PYTHON, '-m', 'piperack.cli.main', 'replay', str(SAMPLE_BAG), '--subscribers', '1', '--wait', '0.5',
            '--linger', '1.5'], env)
        return bridge, replay


def missing(seen: 'Recorder', bag: list[float]) -> str:
    """Per replayed robot: how many truth samples the view got, and the bag's stamps it did not get."""
    out = []
    for robot in ('rover2', 'rover3'):
        with seen.lock:
            got = set(seen.stamps.get(robot, ()))
        lost = [t for t in bag if t not in got]
        out.append(f'{robot}: {len(got)} of {len(bag)}, missing {len(lost)}'
                   + (f' (t = {lost[0]:.2f} .. {lost[-1]:.2f} s, {lost[:5]}...)' if lost else ''))
    return '; '.join(out)


class Recorder:
    """The fleet view's events and every ground-truth stamp per robot, from its callbacks."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.events: list[dict] = []
        self.stamps: dict[str, list[float]] = {}

    def on_event(self, event: dict) -> None:
        with self.lock:
            self.events.append(dict(event, wall=time.time()))

    def on_truth(self, robot: str, fields: dict[str, float], now: float) -> None:
        with self.lock:
            self.stamps.setdefault(robot, []).append(fields['t'])

    def appeared(self) -> set[str]:
        with self.lock:
            return {e['robot'] for e in self.events if e['event'] == 'appeared'}


def test_three_robots_through_two_routers(tmp_path, request):
    processes = Processes(tmp_path)
    try:
        mesh = Mesh(processes, tmp_path)
        seen = Recorder()
        session = client_session(mesh.b)
        view = fleet.FleetMonitor(session, STALE_AFTER_S, seen.on_event, seen.on_truth)
        try:
            replays = [mesh.replay_robot(name, DOMAINS[name]) for name in ('rover2', 'rover3')]
            run_dir = tmp_path / 'rover1'
            live = processes.start('rover1', [
                PYTHON, '-m', 'piperack.cli.main', 'run', str(scenario('case1_stabilization.yaml')), '--run-dir',
                str(run_dir), '--domain-id', str(DOMAINS['rover1']), '--namespace', 'rover1', '--bridge',
                str(mesh.bridge_params('rover1')), '--quiet'], None)
            assert live.wait(timeout=200) == 0, processes.output(live)
            for bridge, replay in replays:
                assert replay.wait(timeout=60) == 0, processes.output(replay)
            try:
                wait_for(lambda: all(len(seen.stamps.get(r, ())) >= 800 for r in ('rover2', 'rover3')), 20,
                         'the replays\' last samples at the view')
            except AssertionError as exc:   # which samples are missing says where they were lost
                raise AssertionError(f'{exc}: {missing(seen, bag_truth_stamps(SAMPLE_BAG))}') from None
            time.sleep(0.5)   # anything late (or twice) would arrive now
            rows = {row['robot']: row for row in view.tick()}
        finally:
            view.close()
            session.close()
    finally:
        processes.close()

    assert seen.appeared() == {'/rover1', '/rover2', '/rover3'}
    assert set(rows) == {'/rover1', '/rover2', '/rover3'}
    bag = bag_truth_stamps(SAMPLE_BAG)
    assert len(bag) == 800
    for robot in ('rover2', 'rover3'):
        assert seen.stamps[robot] == bag, f'{robot}: {len(seen.stamps[robot])} stamps against 800 in the bag'
    run = Run(0, '', '', run_dir)
    truth_t = [float(t) for t in run.series['truth']['t']]
    assert seen.stamps['rover1'] == truth_t, (len(seen.stamps['rover1']), len(truth_t))
    assert summary_differences(request.config, 'case1_stabilization', run.summary) == {}
    print(f'fleet view: {", ".join(f"/{r} {len(s)} truth samples" for r, s in sorted(seen.stamps.items()))}; '
          f'rover1 summary equal to the unmonitored run\'s')


def diagnostics_counters(raw: bytes, topic: str) -> dict[str, int] | None:
    """The bridge's counters of route ``topic`` in one of its /diagnostics arrays (None if absent)."""
    msg = get_typestore(Stores.ROS2_JAZZY).deserialize_cdr(raw, fleet.DIAGNOSTICS_TYPE)
    for status in msg.status:
        if status.name.endswith(f': {topic}'):
            return {kv.key: int(kv.value) for kv in status.values if kv.value.isdigit()}
    return None


@pytest.mark.exclusive  # its claims are wall-clock bounds (stale within 1 s): measured alone on the machine
def test_killed_robot_goes_stale_and_a_router_restart_heals(tmp_path):
    processes = Processes(tmp_path)
    try:
        mesh = Mesh(processes, tmp_path)
        view_proc = processes.start('fleet_view', [
            PYTHON, '-m', 'piperack.cli.main', 'telemetry', '--fleet', '--json', '--connect', mesh.b,
            '--stale-after', str(STALE_AFTER_S), '--timeout', '60'], None)
        session = client_session(mesh.b)
        counters: list[bytes] = []
        subscriber = session.declare_subscriber('rover2/diagnostics', lambda s: counters.append(s.payload.to_bytes()))
        robots = {name: mesh.replay_robot(name, DOMAINS[name]) for name in ('rover2', 'rover3')}

        def lines() -> list[dict]:
            return [json.loads(line) for line in processes.output(view_proc)[0].splitlines() if line.startswith('{')]

        def rows(robot: str, state: str, after: float = 0.0) -> list[dict]:
            return [r for r in lines() if r.get('robot') == robot and r.get('state') == state and r['wall'] > after]

        try:
            wait_for(lambda: rows('/rover2', 'running') and rows('/rover3', 'running'), 60, 'both replays running')
            time.sleep(1.0)
            processes.stop(robots['rover3'][1], kill=True)   # rover3's robot dies; its bridge stays up
            killed = time.time()
            wait_for(lambda: rows('/rover3', 'stale', killed), 10, 'rover3 stale')
            stale = rows('/rover3', 'stale', killed)[0]
            # rows come every 0.2 s and stale means 0.5 s without a sample: the last running row holds
            # the last sample the view received
            last_running = [r for r in rows('/rover3', 'running') if r['wall'] < stale['wall']][-1]

            before = rows('/rover2', 'running')[-1]
            processes.stop(mesh.router_a, kill=True)
            time.sleep(0.5)
            mesh.router_a = start_router(processes, mesh.a, 'router_a2')
            back = time.time()
            wait_for(lambda: rows('/rover2', 'running', back), 20, 'rover2 running again after the restart')
            recovered = rows('/rover2', 'running', back)[0]

            bridge2, replay2 = robots['rover2']
            assert replay2.wait(timeout=60) == 0, processes.output(replay2)
            published = int(dict(line.split(': ') for line in processes.output(replay2)[0].splitlines()
                                 if line.startswith('/'))['/plant/truth'])

            def final() -> dict[str, int] | None:
                values = diagnostics_counters(counters[-1], '/plant/truth') if counters else None
                return values if values and values['received'] == published else None

            wait_for(lambda: final() is not None, 20, "rover2's bridge counters for every published sample")
            stats = final()
            assert bridge2.poll() is None and robots['rover3'][0].poll() is None
        finally:
            subscriber.undeclare()
            session.close()
        processes.stop(view_proc)
    finally:
        processes.close()

    print(f'rover3 killed: stale after {stale["wall"] - killed:.3f} s (age {stale["age_s"]} s, last t '
          f'{stale["t"]}); router A restarted: rover2 running again {recovered["wall"] - back:.3f} s after it; '
          f'rover2 bridge counters {stats}')
    assert stale['wall'] - killed <= STALE_DEADLINE_S
    assert (stale['t'], stale['theta']) == (last_running['t'], last_running['theta'])  # last state readable
    assert recovered['t'] > before['t'] and recovered['samples'] > before['samples']
    # the robot never stalled: its bridge took every sample the replay published, outage or not
    assert published == 800
    assert stats['received'] == published
    assert stats['forwarded'] + stats['downsampled'] + stats['dropped'] == published
    events = [r['event'] for r in lines() if r.get('robot') == '/rover2' and 'event' in r]
    assert events[0] == 'appeared' and 'vanished' in events and events.count('appeared') >= 2
