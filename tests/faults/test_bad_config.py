"""Bad configuration: every error is clear at start-up, names the key and the file, exits non-zero and
leaves no partial run.  Errors found while loading (unknown key, wrong type, out-of-range value, a goal
below a pipe's surface) stop the launcher before anything starts (exit 2, no run directory); a goal the
planner finds inside an obstacle or unreachable is found by planner_node at its start (it refuses its
configuration: the launcher exits 1 quoting its one-line reason, before sim time starts; every other node
stopped; the summary carries the error, no metrics)."""
from __future__ import annotations

import pytest

from fault_helpers import run
from system_helpers import scenario

pytestmark = [pytest.mark.ros]
GROUP = 'bad configuration'
CASE1 = scenario('case1_stabilization.yaml')
CASE2 = scenario('case2_nominal.yaml')
OBSTACLES = 'planner_node.planner.extra_obstacles'


def _edited(tmp_path, old: str, new: str):
    text = CASE1.read_text()
    assert old in text
    path = tmp_path / 'edited.yaml'
    path.write_text(text.replace(old, new, 1))
    return path


def _box(y0: float, z0: float, y1: float, z1: float, t: float = 0.03) -> list[str]:
    """--set assignments of four walls enclosing (y0..y1, z0..z1) as extra planner obstacles."""
    walls = {'left': ([y0 - t, z0 - t], [y0, z1 + t]), 'right': ([y1, z0 - t], [y1 + t, z1 + t]),
             'bottom': ([y0 - t, z0 - t], [y1 + t, z0]), 'top': ([y0 - t, z1], [y1 + t, z1 + t])}
    out = []
    for name, (lower, upper) in walls.items():
        out += ['--set', f'{OBSTACLES}.{name}.shape=rectangle', '--set', f'{OBSTACLES}.{name}.lower={lower}',
                '--set', f'{OBSTACLES}.{name}.upper={upper}']
    return out


LOAD_ERRORS = [
    ('unknown key in the scenario file', lambda p: (_edited(p, '    plant:\n      initial_theta: -0.1745\n',
                                                            '    plant:\n      initial_theta: -0.1745\n'
                                                            '      wheel_gain: 3.0\n'), []),
     'plant.wheel_gain: unknown key'),
    ('wrong type in the scenario file', lambda p: (_edited(p, 'horizon: 10', 'horizon: ten'), []),
     "mpc.horizon: expected an integer, got str 'ten'"),
    ('out-of-range MPC horizon (--set mpc.horizon=0)', lambda p: (CASE1, ['--set', 'mpc.horizon=0']),
     'mpc_node.mpc: horizon: must be >= 1, got 0'),
    ('negative arm torque limit (--set plant.arm_torque_limit=-1)',
     lambda p: (CASE1, ['--set', 'plant.arm_torque_limit=-1.0']), 'arm_torque_limit: must be >= 0, got -1.0'),
    ('plan goal inside the inspected pipe (--set planner_node.final_pose.standoff=-0.05)',
     lambda p: (CASE2, ['--set', 'planner_node.final_pose.standoff=-0.05']),
     'planner_node.final_pose: standoff: must be >= 0, got -0.05'),
]


@pytest.mark.parametrize('fault, make, message', LOAD_ERRORS, ids=[f[0].split(' (')[0] for f in LOAD_ERRORS])
def test_load_errors_stop_before_anything_starts(tmp_path, reliability, fault, make, message):
    path, args = make(tmp_path)
    result = run(path, tmp_path / 'run', 8, '--duration', '1', *args)
    names_file = str(path) in result.stderr
    ok = (result.returncode == 2 and message in result.stderr and names_file and 'Traceback' not in result.stderr
          and not (tmp_path / 'run').exists())
    reliability(GROUP, fault, 'clear error naming key and file, exit status 2, nothing started',
                f'exit {result.returncode}; "{message}": {message in result.stderr}; file named: {names_file}; '
                f'run directory created: {(tmp_path / "run").exists()}',
                'n/a (refused before start)', 'n/a', ok)
    assert ok, result.stderr


PLANNING_ERRORS = [
    ('plan goal inside an obstacle (extra obstacle "pipe_3" on the approach point)',
     ['--set', f'{OBSTACLES}.pipe_3.shape=circle', '--set', f'{OBSTACLES}.pipe_3.center=[-1.71, 1.78]',
      '--set', f'{OBSTACLES}.pipe_3.radius=0.05'], 'is inside obstacle "pipe_3"'),
    ('unreachable plan goal (walled in by four extra obstacles)', _box(-1.82, 1.70, -1.60, 1.84), 'no path'),
]


@pytest.mark.slow
@pytest.mark.parametrize('fault, args, message', PLANNING_ERRORS, ids=['goal_in_obstacle', 'unreachable_goal'])
def test_planning_errors_refuse_the_run_before_any_node_starts(tmp_path, reliability, fault, args, message):
    """The launcher plans the case itself before it starts a node (piperack.launch.feasibility): one line
    naming the case and the cause, exit status 2, no node started, no summary."""
    result = run(CASE2, tmp_path / 'run', 8, '--duration', '1', *args)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    explained = (len(lines) == 1 and 'infeasible' in lines[0] and message in lines[0]
                 and 'Traceback' not in result.stdout + result.stderr)
    started = (tmp_path / 'run' / 'logs').exists() or (tmp_path / 'run' / 'nodes.json').exists()
    summary = (tmp_path / 'run' / 'summary.json').exists()
    ok = result.returncode == 2 and explained and not started and not summary
    reliability(GROUP, fault, 'refused before any node starts: one line naming the cause, exit status 2',
                f'exit {result.returncode}; one line with "{message}": {explained}; a node started: {started}; '
                f'summary written: {summary}', 'n/a (no sim step taken)', 'n/a', ok)
    assert ok, result.stdout + result.stderr
