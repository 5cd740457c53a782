"""The benchmark suite: JSON schema, every figure row in the generated document (timings never asserted)."""
from __future__ import annotations

import json

import numpy as np

from piperack.bench import physics_bench, report, scaling_bench, suite


def _check_schema(doc: dict, names: list[str]) -> None:
    assert doc['schema'] == report.SCHEMA
    assert set(doc['machine']) >= {'python', 'machine', 'processor', 'cpus', 'system'}
    assert set(doc['results']) | set(doc['errors']) == set(names)
    assert set(doc['elapsed_s']) == set(names)
    assert [f['key'] for f in doc['figures']] == [f.key for f in report.FIGURES]
    for row in doc['figures']:
        assert set(row) == {'key', 'figure', 'benchmark', 'target', 'ours', 'reference', 'ratio', 'met'}
        assert row['met'] in (True, False, None)


def test_suite_writes_json_and_every_figure_row(tmp_path):
    out, doc = tmp_path / 'quick.json', tmp_path / 'PERFORMANCE.md'
    assert suite.main(['model', 'controller', '--quick', '--out', str(out), '--doc', str(doc)]) == 0
    result = json.loads(out.read_text())
    _check_schema(result, ['model', 'controller'])
    assert result['quick'] is True
    rows = {r['key']: r for r in result['figures']}
    assert rows['controller']['ratio'] is not None and rows['controller']['met'] in (True, False)
    assert rows['mpc_step']['ours'] == 'not run'
    text = doc.read_text()
    assert 'do not edit by hand' in text and 'piperack bench --from-json' in text
    assert f"{result['machine']['cpus']} CPUs" in text
    for f in report.FIGURES:
        assert f'| {f.label} |' in text
    # The document is a function of the JSON alone.
    again = tmp_path / 'again.md'
    assert suite.main(['--from-json', str(out), '--doc', str(again)]) == 0
    assert again.read_text().replace('again', '') == text.replace('again', '')


def test_failed_benchmark_is_recorded_and_still_gets_its_row(tmp_path, monkeypatch):
    monkeypatch.setitem(suite.BENCHMARKS, 'plant', 'piperack.bench.no_such_benchmark')
    out, doc = tmp_path / 'r.json', tmp_path / 'P.md'
    assert suite.main(['plant', '--quick', '--out', str(out), '--doc', str(doc)]) == 1
    result = json.loads(out.read_text())
    _check_schema(result, ['plant'])
    assert 'ModuleNotFoundError' in result['errors']['plant']
    row = next(r for r in result['figures'] if r['key'] == 'plant')
    assert row['ours'].startswith('failed:') and row['met'] is None
    assert 'Benchmarks that failed' in doc.read_text()


def test_scaling_rows_tiny():
    mpc = scaling_bench.mpc_vs_horizon((10, 20), steps=5)
    assert [r['horizon'] for r in mpc] == [10, 20] and mpc[0]['over_K10'] == 1.0
    ctl = scaling_bench.controller_vs_joints((9,), repeats=3)
    assert ctl[0]['arm_joints'] == 9 and ctl[0]['modules'] == 6
    assert 'avoidance' in ctl[0]['active_tasks']


def _row(rate, it, rtf, theta):
    metrics = {k: 0.0 for k in physics_bench.TOLERANCES}
    metrics['theta_ss_error_rad'] = theta
    return {'physics_rate_hz': rate, 'solver_iterations': it, 'real_time_factor': rtf,
            'plant_step_median_ms': 10.0 / rtf,
            'metrics': metrics}


def test_physics_judge_picks_the_fastest_accepted_setting():
    tol = physics_bench.TOLERANCES['theta_ss_error_rad']
    rows = [_row(2000.0, 50, 1.0, 0.01), _row(500.0, 10, 9.0, 0.01 + 2 * tol), _row(1000.0, 20, 4.0, 0.01 + tol / 2)]
    verdict = physics_bench.judge(rows)
    assert verdict['reference'] == {'physics_rate_hz': 2000.0, 'solver_iterations': 50}
    assert verdict['recommended']['physics_rate_hz'] == 1000.0
    assert [r['within_tolerance'] for r in rows] == [True, False, True]
    assert np.isclose(rows[1]['deviation']['theta_ss_error_rad'], 2 * tol)


def test_physics_tolerance_widens_to_the_noise_floor():
    tol = physics_bench.TOLERANCES['theta_ss_error_rad']
    rows = [_row(2000.0, 50, 1.0, 0.01), _row(500.0, 10, 9.0, 0.01 + 2 * tol)]
    verdict = physics_bench.judge(rows, other_seed=_row(2000.0, 50, 1.0, 0.01 - 3 * tol))
    assert np.isclose(verdict['tolerance_applied']['theta_ss_error_rad'], 3 * tol)
    assert verdict['recommended']['physics_rate_hz'] == 500.0


def _whole_row(force_9):
    metrics = {k: 0.0 for k in physics_bench.WHOLE_TOLERANCES}
    metrics['force_rmse_N/9'] = force_9
    return {'physics_rate_hz': 500.0, 'solver_iterations': 10, 'sim_s': 43.5, 'metrics': metrics}


def test_whole_scenario_check_rejects_a_setting_that_fails_a_later_plateau():
    tol = physics_bench.WHOLE_TOLERANCES['force_rmse_N/9']
    bad = physics_bench.judge_whole(_whole_row(0.04 + 2 * tol), _whole_row(0.04))
    assert not bad['accepted'] and bad['failed'] == ['force_rmse_N/9']
    assert physics_bench.judge_whole(_whole_row(0.04 + tol / 2), _whole_row(0.04))['accepted']
