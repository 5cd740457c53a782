"""Report statistics and layouts: Wilson interval, curves for one axis, Monte Carlo rates."""
from __future__ import annotations

import math

import pyarrow as pa
import pytest

from piperack.sweep.report import wilson, write_report
from piperack.sweep.spec import parse_spec


def test_wilson_interval():
    assert all(math.isnan(v) for v in wilson(0, 0))          # no cases: no interval
    lo, hi = wilson(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-4) and hi == pytest.approx(0.9433, abs=1e-4)
    assert wilson(10, 10)[1] == pytest.approx(1.0) and wilson(0, 10)[0] == pytest.approx(0.0)


def rows(spec, fell):
    cases = spec.cases()
    return pa.Table.from_pylist([
        {'case': c.index, 'case_key': c.key, 'status': 'ok', 'error': None, 'wall_s': 1.0, 'worker': 'w',
         'set': ' '.join(f'--set {a}' for a in c.assignments), **c.values, 'fell': f,
         'fall_reason': 'tipped' if f else None, 'theta_ss_error_rad': 0.01 * c.index,
         'max_wheel_slip_mps': 0.0, 'theta_max_abs_rad': 0.1 + 0.01 * c.index}
        for c, f in zip(cases, fell)])


def test_monte_carlo_report_has_the_rate_and_the_worst_cases(tmp_path):
    spec = parse_spec(tmp_path / 'mc.yaml', {'base': 'case1_stabilization.yaml', 'samples': 10, 'seed': 1,
                                             'axes': {'mu': {'key': 'plant.mu', 'uniform': [0.5, 1.0]}},
                                             'report': {'worst': 2}})
    path = write_report(spec, rows(spec, [False] * 8 + [True] * 2), tmp_path)
    text = path.read_text()
    assert 'Held in 8 of 10 cases: 0.800, Wilson 95 % interval [0.490, 0.943].' in text
    assert text.count('piperack run ') == 2 and 'case 9 (mu = ' in text and 'fell (tipped)' in text
    assert (tmp_path / 'figures' / 'monte_carlo.png').exists()


def test_one_axis_report_draws_curves(tmp_path):
    spec = parse_spec(tmp_path / 'one.yaml', {'base': 'case1_stabilization.yaml',
                                              'axes': {'mu': {'key': 'plant.mu', 'from': 0.5, 'to': 1.0, 'n': 3}}})
    text = write_report(spec, rows(spec, [True, False, False]), tmp_path).read_text()
    assert 'figures/curves.png' in text and (tmp_path / 'figures' / 'curves.png').exists()
