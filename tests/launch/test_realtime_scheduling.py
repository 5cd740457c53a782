"""Real-time scheduling of a realtime run (piperack.launch.realtime, piperack.runtime.scheduling): the
policy each node was granted in summary.json, the one line at start when it is not granted, and the
launcher stopping a control-path node that spins at real-time priority."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from piperack.interface import CONTROL_PATH
from piperack.launch.supervisor import Supervisor, isolated_env
from piperack.runtime import scheduling

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'runtime'))
from scheduling_helpers import no_rtprio, unprivileged, wait_until  # noqa: E402

from system_helpers import ROOT, command, scenario  # noqa: E402   (tests/launch/conftest.py)

pytestmark = [pytest.mark.ros, pytest.mark.slow]
# exclusive: realtime runs and a spinning real-time process must not share the machine with other tests
# (the lockstep run below claims nothing of the machine: it runs in the parallel session).
PRIVILEGED = scheduling.may_raise_priority()
NOT_GRANTED = 'REAL-TIME SCHEDULING NOT GRANTED'


def realtime_run(run_dir: Path, slot: int, prefix: list[str] = (), preexec=None) -> subprocess.CompletedProcess:
    return subprocess.run([*prefix, *command(scenario('case1_stabilization.yaml'), run_dir, slot, '--duration', '2',
                                            '--mode', 'realtime')],
                          capture_output=True, text=True, timeout=300, cwd=ROOT, preexec_fn=preexec)


def summary(run_dir: Path) -> dict:
    return json.loads((run_dir / 'summary.json').read_text())


@pytest.mark.exclusive
@pytest.mark.skipif(not PRIVILEGED, reason='real-time policies need CAP_SYS_NICE here')
def test_a_realtime_run_schedules_the_control_path_fifo_and_records_it(tmp_path):
    proc = realtime_run(tmp_path / 'run', 26)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert NOT_GRANTED not in proc.stdout
    granted = summary(tmp_path / 'run')['scheduling']
    for node in CONTROL_PATH:
        assert granted[node]['scheduling_granted'] == 'fifo 50', granted
        assert granted[node]['memory_locked'] == 'true' and granted[node]['gc_frozen'] == 'true'
        assert 'scheduling_refused' not in granted[node]
    assert granted['piperack_launcher']['scheduling_granted'] == 'nice -10'


def test_a_lockstep_run_asks_for_no_scheduling(tmp_path):
    proc = subprocess.run(command(scenario('case1_stabilization.yaml'), tmp_path / 'run', 11, '--duration', '0.2'),
                          capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert 'scheduling' not in summary(tmp_path / 'run')


@pytest.mark.exclusive
def test_without_the_privilege_one_line_says_so_and_the_run_completes_best_effort(tmp_path):
    """A user without rtprio (here: no CAP_SYS_NICE, RLIMIT_RTPRIO 0, as in a container without
    --cap-add=sys_nice): one line before the start, the run completes, the summary says what was not
    granted to whom."""
    proc = realtime_run(tmp_path / 'run', 29, unprivileged(), no_rtprio)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = [line for line in proc.stdout.splitlines() if NOT_GRANTED in line]
    assert len(lines) == 1 and 'RLIMIT_RTPRIO is 0' in lines[0] and 'limits.conf' in lines[0], proc.stdout
    assert 'RLIMIT_MEMLOCK is 64 KiB' in lines[0]
    assert 'real-time scheduling not granted' not in proc.stdout   # the nodes leave it to that one line
    assert proc.stdout.index(NOT_GRANTED) < proc.stdout.index('run dir ')   # before any node starts
    s = summary(tmp_path / 'run')
    assert s['steps'] == 201 and s['fell'] is False   # t = 0 .. 2 s
    for node in CONTROL_PATH:
        assert s['scheduling'][node]['scheduling_granted'] == 'other'
        assert 'EPERM' in s['scheduling'][node]['scheduling_refused']
    assert 'EACCES' in s['scheduling']['piperack_launcher']['scheduling_refused']


@pytest.mark.exclusive
@pytest.mark.skipif(not PRIVILEGED, reason='real-time policies need CAP_SYS_NICE here')
def test_the_launcher_stops_a_control_path_node_spinning_at_real_time_priority(tmp_path):
    """The node is demoted at its RLIMIT_RTTIME (it reports the overrun), and the launcher's stop ends it."""
    run_dir = tmp_path / 'run'
    run_dir.mkdir()
    params = run_dir / 'scenario.yaml'
    params.write_text(yaml.safe_dump({'/**': {'ros__parameters': {'run': {
        'duration': 10.0, 'mode': 'realtime', 'realtime': {'rt_time_limit_s': 0.2}}}}}))
    env = isolated_env(61, run_dir)
    env['PYTHONPATH'] = os.pathsep.join([str(Path(__file__).parent), env.get('PYTHONPATH', '')])
    supervisor = Supervisor(run_dir, env)
    node = supervisor.start('mpc_node', 'spinning_node', params)
    pid = node.popen.pid
    try:
        def policies() -> set[int]:
            try:
                return {os.sched_getscheduler(t) for t in scheduling.threads(pid)}
            except (FileNotFoundError, ProcessLookupError):
                return set()
        assert wait_until(lambda: policies() == {os.SCHED_FIFO}, 60.0), node.tail()
        assert wait_until(lambda: policies() == {os.SCHED_OTHER}, 10.0), node.tail()
        assert node.returncode is None                 # demoted, still spinning: harmless now
    finally:
        codes = supervisor.stop_all(grace_s=2.0)
    assert codes['mpc_node'] is not None
    log = node.log_path.read_text()
    assert 'scheduling: fifo 50' in log and 'real-time overrun' in log, log
