"""`piperack plan SCENARIO.yaml --out DIR`: plan.json and the Fig. 4 potential map."""
from __future__ import annotations

import json

import matplotlib.image as mpimg
import pytest

from piperack import resources
from piperack.cli import main as cli

SCENARIO = resources.config_path('case2_inspection.yaml')


def test_plan_writes_json_and_potential_map(tmp_path, capsys):
    # the scenario's timing, derived from limits (docs/ARM_REFERENCE.md): the arm can follow it
    assert cli.main(['plan', str(SCENARIO), '--out', str(tmp_path / 'out')]) == 0
    plan = json.loads((tmp_path / 'out' / 'plan.json').read_text())
    assert plan['frame'] == 'world'
    assert len(plan['waypoints']) == 5 and all(len(w) == 3 for w in plan['waypoints'])
    assert len(plan['durations_s']) == 4
    assert plan['duration_s'] == pytest.approx(sum(plan['durations_s']) + plan['hold_s'])
    assert plan['checks']['min_arm_pipe_clearance_m'] >= 0.03 and plan['checks']['max_arm_position_error_m'] < 0.01
    names = {o['name']: o for o in plan['obstacles']}
    assert names['inspected_pipe']['inflated_radius'] == pytest.approx(0.1368 + 0.0375)
    assert plan['grid'] == {**plan['grid'], 'resolution': 0.05, 'connectivity': 4, 'shape': [40, 40]}
    assert plan['checks']['min_probe_clearance_m'] >= 0.01 - 1e-12 and plan['checks']['reach_margin_m'] > 0
    assert len(plan['knots']['times_s']) == len(plan['knots']['quaternions_xyzw']) == 6
    image = mpimg.imread(tmp_path / 'out' / 'potential_map.png')
    assert image.shape[0] > 300 and image.shape[1] > 300 and image[..., :3].std() > 0.05
    assert '3 waypoints' in capsys.readouterr().out


def test_the_paper_s_given_timing_is_refused_naming_the_joint_speed(tmp_path, capsys):
    """The paper's 1 s + 1 s through the gap needs joint speeds beyond the limits (docs/ARM_REFERENCE.md)."""
    assert cli.main(['plan', str(SCENARIO), '--out', str(tmp_path / 'out'), '--set', 'timing.mode=given']) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith('piperack plan: case2_inspection.yaml: infeasible from ')
    assert 'velocity limit of arm_joint_' in err and 'a slower plan' in err
    assert not (tmp_path / 'out' / 'plan.json').exists()


def test_plan_failure_exits_2_with_the_reason(tmp_path, capsys):
    rc = cli.main(['plan', str(SCENARIO), '--out', str(tmp_path / 'x'),
                   '--set', 'planner.extra_obstacles.wall.shape=rectangle',
                   '--set', 'planner.extra_obstacles.wall.lower=[-2.3, 2.2]',
                   '--set', 'planner.extra_obstacles.wall.upper=[-0.1, 2.25]'])
    assert rc == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and 'infeasible' in err and 'no path' in err and 'start point (y=' in err
    assert not (tmp_path / 'x' / 'plan.json').exists()


def test_plan_override_connectivity(tmp_path):
    assert cli.main(['plan', str(SCENARIO), '--out', str(tmp_path), '--set', 'planner.grid.connectivity=8']) == 0
    assert json.loads((tmp_path / 'plan.json').read_text())['grid']['connectivity'] == 8
