"""The geometry atlas (config/sweeps/geometry_atlas.yaml): its spec, and the held / refused / failed
verdicts of its report (docs/RACKS.md).  The atlas run itself is the measurement; no case runs here."""
from __future__ import annotations

import pyarrow as pa
import pytest

from piperack.sweep.report import Rows, write_report
from piperack.sweep.spec import SpecError, load_spec, parse_spec

from sweep_support import ROOT

ATLAS = ROOT / 'config' / 'sweeps' / 'geometry_atlas.yaml'
REFUSAL = ('case2_inspection.yaml: infeasible from theta_0 = -0.2500 rad: whole-arm reference: t = 6.080 s: the '
           'arm cannot follow the plan: E-E error 0.0101 m / 0.0217 rad (tolerance 0.01 m / 0.03 rad); binding '
           'at 6.070 s: position limit of arm_joint_2 (upper), clearance arm_link_19 - inspected_pipe; it may be '
           'freed by: a wider range of arm_joint_2 (arm.tilt_limit)')


def test_the_atlas_spec_checks_against_case2_and_expands_to_its_cases():
    spec = load_spec(ATLAS)            # every key and value checked against case2_inspection.yaml
    cases = spec.cases()
    assert len(cases) >= 60 and len({c.key for c in cases}) == len(cases)
    keys = {k for a in spec.axes for k in a.keys}
    assert {'description.rack.inspected.spacing', 'description.rack.inspected.height_offset',
            'description.rack.inspected.radius', 'description.rack.support.radius',
            'plant.initial_theta', 'scenario.initial_theta'} <= keys
    assert {(b.column, b.kind, b.value) for b in spec.report.bounds} == {
        ('constraint_violations', 'max', 0.0), ('min_obstacle_distance_m', 'min', 0.03),
        ('force_rmse_N_*', 'below', 0.3)}
    paper = [c for c in cases if c.values == {'spacing': 0.48, 'height_offset': 0.0, 'inspected_radius': 0.1368,
                                              'support_radius': 0.1368, 'theta_0': -0.1745}]
    assert len(paper) == 1


def test_a_bound_of_an_unknown_kind_is_named(tmp_path):
    with pytest.raises(SpecError, match=r'report\.bounds\.min_obstacle_distance_m\.atleast: unknown bound'):
        parse_spec(tmp_path / 's.yaml', {'base': 'case1_stabilization.yaml', 'axes': {'plant.mu': [0.5]},
                                         'report': {'bounds': {'min_obstacle_distance_m': {'atleast': 0.03}}}})


def test_the_report_tells_held_refused_and_failed_apart(tmp_path):
    spec = parse_spec(tmp_path / 'atlas.yaml', {
        'base': 'case2_inspection.yaml',
        'axes': {'spacing': {'key': 'description.rack.inspected.spacing', 'values': [0.44, 0.48, 0.56]},
                 'theta_0': {'keys': ['plant.initial_theta', 'scenario.initial_theta'], 'values': [-0.25, -0.1745]}},
        'report': {'x': 'spacing', 'y': 'theta_0', 'bounds': {'min_obstacle_distance_m': {'min': 0.03},
                                                              'force_rmse_N_*': {'below': 0.3}}}})
    cases = spec.cases()
    outcome = [('refused', None, None, None), ('refused', None, None, None), ('ok', False, 0.032, 0.1),
               ('ok', False, 0.025, 0.1), ('ok', False, 0.033, 0.35), ('ok', True, 0.031, 0.1)]
    table = pa.Table.from_pylist([
        {'case': c.index, 'case_key': c.key, 'status': s, 'error': REFUSAL if s == 'refused' else None,
         'wall_s': 1.0, 'worker': 'w', 'set': ' '.join(f'--set {a}' for a in c.assignments), **c.values,
         'fell': fell, 'fall_reason': 'tipped' if fell else None, 'min_obstacle_distance_m': d,
         'force_rmse_N_3': 0.1 if s == 'ok' else None, 'force_rmse_N_9': rmse, 'theta_max_abs_rad': 0.2}
        for c, (s, fell, d, rmse) in zip(cases, outcome)])
    rows = Rows.of(table, spec.report.bounds)
    assert rows.get('verdict') == ['refused', 'refused', 'held', 'failed', 'failed', 'failed']
    assert rows.get('why')[0] == 'position limit of arm_joint_2 (upper), clearance arm_link_19 - inspected_pipe'
    assert rows.get('why')[3] == 'min_obstacle_distance_m = 0.025 (bound: >= 0.03)'
    assert rows.get('why')[4] == 'force_rmse_N_9 = 0.35 (bound: < 0.3)' and rows.get('why')[5].startswith('fell')
    text = write_report(spec, table, tmp_path).read_text()
    assert ('6 cases: 1 held, 2 refused before the start, 3 failed (started, then fell or broke a bound), '
            '0 errors') in text
    assert '| position limit of arm_joint_2 (upper) | 2 |' in text     # what binds in the refused cases
    assert '| 2 | 0.48 | -0.25 | held | 0.100 | 0.0320 |  |' in text
    assert (tmp_path / 'figures' / 'map_verdict.png').stat().st_size > 1000
    assert 'figures/map_min_obstacle_distance_m.png' in text


def test_an_atlas_case_refused_in_process_is_a_refused_row_in_its_own_world():
    """The sweep's in-process path refuses as piperack run does (its first case: 0.44 m apart)."""
    from piperack.sweep.case import STATUS_REFUSED, CaseTask, run_case

    spec = load_spec(ATLAS, check=False)
    first = spec.cases()[0]
    row = run_case(CaseTask(first.index, first.key, first.values, str(spec.base), first.assignments, 60.0))
    assert row['status'] == STATUS_REFUSED and row['wall_s'] < 60.0
    assert 'position limit of arm_joint_2 (upper)' in row['error'] and '\n' not in row['error']
    assert 'a wider gap between the pipes (now 0.440 m apart' in row['error']
    assert row['spacing'] == 0.44 and 'fell' not in row


def test_each_case_writes_its_own_world(tmp_path):
    """Two cases of the atlas, two worlds: each its own rack, nothing shared."""
    from piperack.core.params import load_description
    from piperack.launch.feasibility import write_run_world
    from piperack.launch.inprocess import effective_scenario

    spec = load_spec(ATLAS, check=False)
    racks = []
    for case in (spec.cases()[0], spec.cases()[-1]):
        scenario, _ = effective_scenario(spec.base, list(case.assignments))
        racks.append(load_description(write_run_world(scenario, tmp_path / str(case.index)).description).rack)
    assert racks[0].inspected.center[0] == pytest.approx(racks[0].support.center[0] - 0.44)
    assert racks[1].inspected.center[0] == pytest.approx(racks[1].support.center[0] - 0.64)
    assert (racks[0].inspected.radius, racks[1].inspected.radius) == (0.1368, 0.165)
