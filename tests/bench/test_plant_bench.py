"""The plant benchmark runs and reports its fields (timings are printed, never asserted)."""
from __future__ import annotations

from piperack.bench import plant_bench


def test_quick_run_reports_the_fields():
    r = plant_bench.run(quick=True)
    assert r['benchmark'] == 'plant' and r['substeps'] == 10
    assert r['physics_step']['n'] == 10 * r['periods'] == 10 * r['plant_period']['n']
    assert r['held_theta_error_rad'] < 1e-3        # the scenario stayed the intended one
    print({k: r[k] for k in ('ratio_median', 'real_time_factor')})
