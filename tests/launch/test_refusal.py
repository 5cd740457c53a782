"""A node that refuses its configuration (piperack.nodes.common.spin_node: exit status 2, a refusal line
last in its log) is reported by the launcher in one line, its reason; the stack stays in the node's log.
A node that dies of anything else is reported with the tail of its log, as before."""
from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from piperack.core.arm_reference import ArmReferenceError
from piperack.core.config import REFUSAL_MARKER, refusal_line
from piperack.launch.supervise import _failure

from system_helpers import piperack_run, scenario

SLOT = 10
STACK = ['Traceback (most recent call last):', '  File "node.py", line 1, in <module>',
         'ArmReferenceError: t = 5.440 s: the arm cannot follow the plan']


@dataclass
class Dead:
    """A node process that has exited, as the launcher's check sees it (name, exit status, its log)."""

    name: str
    returncode: int
    log_path: Path
    lines: list[str]

    def tail(self, lines: int = 12) -> list[str]:
        return self.lines[-lines:]


def test_a_refusal_is_reported_by_its_reason_in_one_line(tmp_path):
    reason = refusal_line(ArmReferenceError('t = 5.440 s: the arm cannot\nfollow the plan'))
    message = _failure(Dead('arm_controller_node', 2, tmp_path / 'arm.log', [*STACK, reason, '']), 0.0)
    assert message == ('node "arm_controller_node" refused its configuration at sim time 0.00 s: ArmReferenceError: '
                       f't = 5.440 s: the arm cannot follow the plan (the stack: {tmp_path / "arm.log"})')


@pytest.mark.parametrize('code, lines', [(1, STACK), (2, STACK)], ids=['crash', 'exit 2 without a refusal line'])
def test_any_other_death_shows_the_tail_of_the_log(tmp_path, code, lines):
    message = _failure(Dead('mpc_node', code, tmp_path / 'mpc.log', lines), None)
    assert message.splitlines() == [f'node "mpc_node" died (exit status {code}) before the simulation started; '
                                    f'last lines of {tmp_path / "mpc.log"}:', *(f'    {line}' for line in lines)]


@pytest.mark.parametrize('error, stack', [('ConfigError', False), ('InfeasibleError', True)])
def test_a_node_refusing_at_start_gives_exit_status_2_and_the_line_last(error, stack):
    """spin_node's verdict on a refusal in the constructor: the stack first (none for a ConfigError, whose
    message names key and file), the refusal line last."""
    code = (f'import sys\nfrom piperack.core.config import {error}\nfrom piperack.nodes.common import spin_node\n'
            f'def build():\n    raise {error}("scenario.yaml: mpc.horizon: must be >= 1")\n'
            'sys.exit(spin_node(build))\n')
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120)
    lines = proc.stderr.splitlines()
    assert proc.returncode == 2, proc.stderr
    assert ('Traceback (most recent call last):' in lines) == stack, proc.stderr
    assert lines[-1] == f'{REFUSAL_MARKER}{error}: scenario.yaml: mpc.horizon: must be >= 1'


def refused_before_start(run, theta_0: str, run_dir: Path) -> str:
    """The one line of a Case-2 run the launcher refused before any node started (exit status 2, no
    traceback, no node log), from theta_0 as printed."""
    said = run.stderr.strip().splitlines()
    assert run.returncode == 2, run.stdout + run.stderr
    assert len(said) == 1 and said[0].startswith(f'piperack run: case2_inspection.yaml: infeasible from theta_0 = '
                                                 f'{theta_0} rad: whole-arm reference: t = '), run.stderr
    assert 'Traceback' not in run.stdout + run.stderr
    assert not (run_dir / 'logs').exists()
    return said[0]


@pytest.mark.ros
def test_the_launcher_refuses_an_infeasible_start_before_any_node_starts(tmp_path):
    """Case 2 with the rover level (initial theta 0): the arm cannot follow the plan.  The launcher
    builds the whole-arm reference before it starts a node (piperack.launch.feasibility) and refuses in
    one line naming what binds, where and what may free it: exit status 2, no traceback, no node."""
    run = piperack_run(scenario('case2_inspection.yaml'), tmp_path / 'run', SLOT, '--duration', '1', '--quiet',
                       '--set', 'plant.initial_theta=0.0', '--set', 'scenario.initial_theta=0.0')
    said = refused_before_start(run, '0.0000', tmp_path / 'run')
    assert 'position limit of arm_joint_2' in said and 'support_pipe' in said
    assert 'it may be freed by: a wider range of arm_joint_2 (arm.tilt_limit)' in said


@pytest.mark.ros
def test_a_rack_the_arm_cannot_reach_into_is_refused_before_any_node_starts(tmp_path):
    """The geometry atlas' first case (config/sweeps/geometry_atlas.yaml: the inspected pipe 0.44 m from the
    support pipe, 0.05 m lower, started at -0.25 rad): the run's world has that rack and the launcher refuses
    it in one line naming what binds and what may free it, exit status 2, before any node starts."""
    from piperack.core.params import load_description
    from piperack.sweep.spec import load_spec

    case = load_spec(Path(__file__).resolve().parents[2] / 'config' / 'sweeps' / 'geometry_atlas.yaml',
                     check=False).cases()[0]
    sets = [arg for a in case.assignments for arg in ('--set', a)]
    run = piperack_run(scenario('case2_inspection.yaml'), tmp_path / 'run', SLOT, '--duration', '1', '--quiet', *sets)
    said = refused_before_start(run, '-0.2500', tmp_path / 'run')
    assert 'position limit of arm_joint_2' in said and 'inspected_pipe' in said
    assert 'a wider gap between the pipes (now 0.440 m apart' in said
    rack = load_description(tmp_path / 'run' / 'world' / 'robot.yaml').rack       # the run's world: that rack
    assert rack.inspected.center == pytest.approx((rack.support.center[0] - 0.44, rack.support.center[1] - 0.05))
