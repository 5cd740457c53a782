"""The launcher `piperack run`: clear errors before anything starts, a dying node stops the run
naming it, --set reaches the nodes, realtime mode runs with its deadline accounting.

The configuration errors are raised before any process starts, so all but one of them are checked in
this process through the command's own entry point (piperack.cli.run_cmd.main); one runs as a real
`piperack run` process for its exit status and stderr."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

from piperack.cli import run_cmd

from system_helpers import ROOT, Run, command, domain, piperack_run, scenario

pytestmark = [pytest.mark.ros]
CASE1 = 'case1_stabilization.yaml'


def test_unknown_set_key_is_a_clear_error(tmp_path):
    run = piperack_run(scenario(CASE1), tmp_path / 'run', 20, '--set', 'mpc.horizn=5')
    assert run.returncode == 2
    assert 'mpc.horizn: unknown key' in run.stderr and 'mpc.horizon' in run.stderr  # a suggestion
    assert not (tmp_path / 'run').exists()  # nothing started


def _refused_in_process(capsys, scenario_path: Path, run_dir: Path, *args: str) -> str:
    """stderr of `piperack run` (its own entry point, in this process) refusing a bad scenario or override:
    exit status 2 and no run directory, raised before any process starts; the real process's exit status
    and stderr are test_unknown_set_key_is_a_clear_error's."""
    code = run_cmd.main([str(scenario_path), '--run-dir', str(run_dir), '--domain-id', str(domain(20)), '--quiet',
                         *args])
    err = capsys.readouterr().err
    assert code == 2, err
    assert not run_dir.exists()  # nothing started
    return err


@pytest.mark.parametrize('assignment, message', [
    ('mpc.horizon=ten', "mpc.horizon: expected an integer, got str 'ten'"),
    ('plant.noise.theta=-1.0', 'noise.theta: must be >= 0'),
    ('mpc.use_arm_force', 'expected KEY=VALUE'),
])
def test_bad_set_value_is_a_clear_error(tmp_path, capsys, assignment, message):
    assert message in _refused_in_process(capsys, scenario(CASE1), tmp_path / 'run', '--set', assignment)


def test_missing_and_malformed_scenarios_are_clear_errors(tmp_path, capsys):
    missing = _refused_in_process(capsys, tmp_path / 'nope.yaml', tmp_path / 'r1')
    assert 'configuration file not found' in missing
    bad_yaml = tmp_path / 'bad.yaml'
    bad_yaml.write_text('/**:\n  ros__parameters:\n    run: {duration: [\n')
    assert 'not valid YAML' in _refused_in_process(capsys, bad_yaml, tmp_path / 'r2')
    no_plant = tmp_path / 'no_plant.yaml'
    no_plant.write_text('/**:\n  ros__parameters:\n    run: {duration: 1.0}\n'
                        'mpc_node:\n  ros__parameters: {use_sim_time: true}\n'
                        'arm_controller_node:\n  ros__parameters: {use_sim_time: true}\n')
    assert 'node block "plant_node" is missing' in _refused_in_process(capsys, no_plant, tmp_path / 'r3')
    typo = tmp_path / 'typo.yaml'
    typo.write_text(scenario(CASE1).read_text().replace('    plant:\n', '    plnat:\n'))
    assert 'plant_node.plnat: unknown key' in _refused_in_process(capsys, typo, tmp_path / 'r4')


@pytest.fixture(scope='module')
def overridden(tmp_path_factory) -> Run:
    """One short Case-1 run with --set overrides, --duration and --bag-dir, read by two claims: the values
    reach the nodes and the duration ends the run; the bag's analysis matches the summary."""
    tmp = tmp_path_factory.mktemp('overridden')
    run = piperack_run(scenario(CASE1), tmp / 'run', 21, '--duration', '0.5', '--bag-dir', str(tmp / 'bags'),
                       '--set', 'plant.initial_theta=-0.05', '--set', 'scenario.initial_theta=-0.05')
    assert run.returncode == 0, run.stdout + run.stderr
    return run


def test_set_reaches_the_nodes_and_duration_ends_the_run(overridden):
    s = overridden.summary
    assert s['theta_initial_rad'] == pytest.approx(-0.05, abs=1e-4)
    assert s['steps'] == 51
    assert s['overrides'] == {'plant.initial_theta': -0.05, 'scenario.initial_theta': -0.05,
                              'run.duration': 0.5}
    effective = (overridden.run_dir / 'scenario.yaml').read_text()
    assert 'initial_theta: -0.05' in effective


@pytest.mark.exclusive  # realtime: a parallel test's load would change what is measured
def test_realtime_mode_counts_deadline_misses(tmp_path):
    run = piperack_run(scenario(CASE1), tmp_path / 'run', 22, '--duration', '1.0', '--mode', 'realtime')
    assert run.returncode == 0, run.stdout + run.stderr
    s = run.summary
    assert s['mode'] == 'realtime' and s['steps'] == 101
    assert isinstance(s['deadline_misses'], int) and 0 <= s['deadline_misses'] <= 100
    print(f"realtime: real-time factor {s['real_time_factor']:.3f}, deadline misses {s['deadline_misses']}")


@pytest.mark.slow
@pytest.mark.parametrize('victim, slot', [('plant_node', 23), ('mpc_node', 24), ('arm_controller_node', 25)])
def test_killing_a_node_stops_the_run_naming_it(tmp_path, victim, slot):
    run_dir = tmp_path / 'run'
    proc = subprocess.Popen(command(scenario(CASE1), run_dir, slot, '--duration', '60'), cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # The first plain progress line (not a TTY): the launcher follows sim time, the run has started.
        # (The next one comes at 10 % of the duration, 6 s of sim time: not worth waiting for.)
        for line in proc.stdout:
            if line.startswith('sim time'):
                break
        nodes = json.loads((run_dir / 'nodes.json').read_text())
        os.kill(nodes[victim]['pid'], signal.SIGKILL)
        t0 = time.monotonic()
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert time.monotonic() - t0 < 60
    assert proc.returncode == 1
    assert f'node "{victim}" died (killed by SIGKILL) at sim time' in err  # found while the run went on
    assert 'last lines of' in err
    for other in nodes:  # every other node was stopped
        with pytest.raises(ProcessLookupError):
            os.kill(nodes[other]['pid'], 0)


def test_bag_dir_records_a_bag_whose_analysis_matches_the_summary(overridden, tmp_path):
    (bag,) = (overridden.run_dir.parent / 'bags').iterdir()
    out = tmp_path / 'analysis'
    subprocess.run([sys.executable, '-m', 'piperack.cli.main', 'analyze', str(bag), '--out', str(out)],
                   check=True, capture_output=True, cwd=ROOT, timeout=300)
    analysed = json.loads((out / 'metrics.json').read_text())
    s = overridden.summary
    for key in ('theta_initial_rad', 'theta_ss_error_rad', 'constraint_violations', 'steps',
                'ee_final_position_error_m', 'min_obstacle_distance_m', 'mpc_solve_ms'):
        assert analysed[key] == s[key], key


def test_duplicated_values_must_agree(tmp_path, capsys):
    err = _refused_in_process(capsys, scenario(CASE1), tmp_path / 'run', '--set', 'plant.initial_theta=-0.1')
    assert 'plant.initial_theta = -0.1 but scenario.initial_theta = -0.1745' in err


@dataclass
class Interrupted:
    nodes: dict
    returncode: int
    stderr: str
    run_dir: Path
    second: Run   # a second launcher started in the same domain while the run went on


@pytest.fixture(scope='module')
def interrupted(tmp_path_factory) -> Interrupted:
    """One Case-1 run with the Zenoh bridge, read by two claims: while it runs, a second `piperack run` in
    its domain is refused (the second launcher leaves before starting a node: the run is undisturbed);
    then Ctrl-C (SIGINT to the launcher) stops it."""
    tmp = tmp_path_factory.mktemp('interrupted')
    run_dir = tmp / 'run'
    proc = subprocess.Popen(command(scenario(CASE1), run_dir, 28, '--duration', '60', '--bridge',
                                    '--set', 'zenoh_bridge_node.bridge.listen=[tcp/127.0.0.1:17462]'),
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for line in proc.stdout:
            if line.startswith('sim time') and not line.startswith('sim time 0.00'):
                break
        nodes = json.loads((run_dir / 'nodes.json').read_text())
        second = piperack_run(scenario(CASE1), tmp / 'second', 28, '--duration', '1')
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    return Interrupted(nodes, proc.returncode, err, run_dir, second)


def test_a_domain_in_use_is_refused(interrupted):
    assert interrupted.second.returncode == 1
    assert 'is in use by another run (found' in interrupted.second.stderr


def test_ctrl_c_stops_every_node_and_leaves_a_summary(interrupted):
    assert set(interrupted.nodes) == {'mpc_node', 'arm_controller_node', 'zenoh_bridge_node', 'plant_node'}
    assert interrupted.returncode == 130
    assert 'interrupted (Ctrl-C)' in interrupted.stderr
    for pid in (n['pid'] for n in interrupted.nodes.values()):
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
    summary = json.loads((interrupted.run_dir / 'summary.json').read_text())
    assert summary['error'] == 'interrupted (Ctrl-C)' and 0 < summary['steps'] < 6001


@pytest.mark.exclusive  # the launcher listens DISCOVERY_S (1 s of wall time) for the node: not under load
def test_a_node_started_by_hand_in_the_domain_is_found_and_no_node_of_the_run_joins(tmp_path):
    """A piperack node started by hand, with no profile named, names piperack's discovery profile itself
    (in its TMPDIR), so the launcher finds it within its domain check; the run's nodes, waiting at the
    start gate, leave without joining the domain."""
    env = {k: v for k, v in os.environ.items()
           if k not in ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')}
    env.update(ROS_DOMAIN_ID=str(domain(27)), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', TMPDIR=str(tmp_path),
               PYTHONUNBUFFERED='1')
    params = tmp_path / 'scenario.yaml'
    params.write_text(scenario(CASE1).read_text())
    hand = subprocess.Popen([sys.executable, '-m', 'piperack.nodes.mpc_node', '--ros-args', '-r', '__node:=mpc_node',
                             '--params-file', str(params)], env=env, cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        for line in hand.stdout:
            if 'waiting for state' in line:
                break
        assert hand.poll() is None, 'the hand-started node did not come up'
        run = piperack_run(scenario(CASE1), tmp_path / 'run', 27, '--duration', '0.5')
    finally:
        hand.kill()
        hand.wait()
    assert run.returncode == 1, run.stdout + run.stderr
    assert 'is in use by another run (found mpc_node)' in run.stderr
    assert (tmp_path / f'piperack-fastdds-{os.getuid()}.xml').is_file()
    logs = sorted((run.run_dir / 'logs').glob('*.log'))
    assert [p.stem for p in logs] == ['arm_controller_node', 'mpc_node', 'plant_node']
    for log in logs:
        assert 'the launcher did not start the run' in log.read_text(), log


def test_a_plant_whose_launcher_never_starts_it_says_where_the_start_is_stuck(tmp_path):
    """A plant whose run names a launcher waits for its /launcher/start (latched); without it the plant
    gives up after run.startup_timeout_s naming every missing edge and, for the start, which step failed:
    here the launcher's writer was never discovered (as against matched with its sample not received)."""
    params = yaml.safe_load(scenario(CASE1).read_text())
    params['/**']['ros__parameters']['run'].update(nodes=['plant_node', 'piperack_launcher'], startup_timeout_s=2.0)
    path = tmp_path / 'scenario.yaml'
    path.write_text(yaml.safe_dump(params))
    env = {**os.environ, 'ROS_DOMAIN_ID': str(domain(27)), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    out = subprocess.run([sys.executable, '-m', 'piperack.nodes.plant_node', '--ros-args', '-r', '__node:=plant_node',
                          '--params-file', str(path)], env=env, cwd=ROOT, capture_output=True, text=True, timeout=120)
    log = out.stdout + out.stderr
    assert out.returncode == 1, log
    assert 'TimeoutError: graph not connected after 2 s' in log
    assert 'piperack_launcher -> /launcher/start (its writer not discovered)' in log
