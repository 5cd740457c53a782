"""A whole sweep on a local cluster: one row per case, reproducible, and the report."""
from __future__ import annotations

import json

import pyarrow.parquet as pq
import pytest

from piperack.launch.inprocess import run_inprocess
from piperack.sweep.case import flatten
from piperack.sweep.spec import load_spec
from piperack.sweep.store import StoreError

from sweep_support import TIMING_COLUMNS


def test_local_sweep_has_a_row_per_case_with_inputs_and_metrics(local_sweep):
    out, result = local_sweep
    table = pq.read_table(out / 'results.parquet')
    rows = table.to_pylist()
    assert result.ran == 4 and result.skipped == 0
    assert [r['case'] for r in rows] == [0, 1, 2, 3]
    assert [(r['theta_0'], r['theta_dot_0']) for r in rows] == [(-0.1, 0.0), (-0.1, 1.5), (0.3, 0.0), (0.3, 1.5)]
    assert all(r['status'] == 'ok' and r['error'] is None and r['wall_s'] > 0 for r in rows)
    assert all(r['steps'] >= 2 and isinstance(r['fell'], bool) for r in rows)
    assert rows[3]['fell'] and not rows[0]['fell']          # 0.3 rad moving out at 1.5 rad/s is lost
    assert rows[1]['set'] == ('--set run.duration=0.3 --set plant.initial_theta=-0.1 '
                              '--set scenario.initial_theta=-0.1 --set plant.initial_theta_dot=1.5')
    assert not list((out / 'rows').glob('*.parquet'))     # gathered into results.parquet


def test_a_row_is_the_same_run_again(local_sweep, tiny_spec):
    _, result = local_sweep
    row = result.table.to_pylist()[2]
    spec = load_spec(tiny_spec, check=False)
    again = flatten(run_inprocess(spec.base, row['set'].replace('--set ', '').split()).summary)
    for key, value in again.items():
        if key not in TIMING_COLUMNS:
            assert row[key] == value, key


def test_report_has_maps_marks_and_reproducing_commands(local_sweep):
    out, _ = local_sweep
    text = (out / 'report.md').read_text()
    assert '4 cases: 3 held, 1 fell, 0 failed' in text
    for name in ('map_held.png', 'map_theta_ss_error_rad.png', 'map_max_wheel_slip_mps.png'):
        assert f'figures/{name}' in text and (out / 'figures' / name).stat().st_size > 1000
    assert 'piperack run ' in text and '--set plant.initial_theta=0.3 --set scenario.initial_theta=0.3' in text


def test_a_finished_directory_needs_resume_and_the_same_spec(local_sweep, tiny_spec, tmp_path):
    from piperack.sweep.runner import run_sweep

    out, _ = local_sweep
    spec = load_spec(tiny_spec, check=False)
    with pytest.raises(StoreError, match='--resume to finish it'):
        run_sweep(spec, out)
    again = run_sweep(spec, out, resume=True)            # nothing left: no case runs
    assert again.ran == 0 and again.skipped == 4 and again.table.num_rows == 4
    other = tmp_path / 'other.yaml'
    other.write_text(tiny_spec.read_text().replace('[-0.1, 0.3]', '[-0.1, 0.2]'))
    with pytest.raises(StoreError, match='holds another sweep'):
        run_sweep(load_spec(other, check=False), out, resume=True)
    assert json.loads((out / 'sweep.json').read_text())['spec'] == str(tiny_spec)
