"""The physics-settings trade-off: Case 2 in one process at physics rates x solver iterations.

Every setting runs the whole Case 2 (the same effective scenario as ``piperack run``, in lockstep,
:func:`piperack.launch.inprocess.run_inprocess`) with ``plant.physics_rate`` and
``plant.solver_iterations`` overridden; the control period stays 10 ms (5, 10, 20 physics steps per
period).  Accuracy is judged against the most accurate setting of the grid (highest rate, most
iterations) by the scenario metrics of summary.json, each within a stated tolerance (TOLERANCES);
speed is the lockstep real-time factor.  The recommended setting is the fastest one within every
tolerance.  The row at the plant's default iterations is also the "RTF vs physics rate" scaling.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from piperack import resources
from piperack.bench.timing import machine
from piperack.launch.inprocess import run_inprocess
from piperack.sim.params import PlantParams

RATES_HZ = (500.0, 1000.0, 2000.0)
ITERATIONS = (10, 20, 50)
# Scenario metric -> largest accepted |change| against the reference setting (units of the metric).
# theta: a tenth of the paper's Case-2 steady-state error (0.0269 rad); E-E: a fifth of the 5 mm
# final-position bound; force: a tenth of the 0.3 N RMSE bound; contacts and falls must not change.
TOLERANCES: dict[str, float] = {
    'theta_ss_error_rad': 0.0027, 'theta_max_abs_rad': 0.0027, 'ee_final_position_error_m': 0.001,
    'ee_tracking_rmse_m': 0.001, 'force_rmse_N/3': 0.03, 'force_rmse_N/6': 0.03, 'force_rmse_N/9': 0.03,
    'force_overshoot_N': 0.1, 'fell': 0.0, 'unplanned_contacts': 0.0,
}


def metric(summary: dict, key: str) -> float | None:
    if '/' in key:
        outer, inner = key.split('/')
        value = (summary.get(outer) or {}).get(inner)
    else:
        value = summary.get(key)
    return None if value is None else float(value)


def setting(rate: float, iterations: int, duration: float | None) -> dict:
    r = run_inprocess(resources.config_path('case2_inspection.yaml'),
                      [f'plant.physics_rate={rate!r}', f'plant.solver_iterations={iterations}'], duration)
    return {'physics_rate_hz': rate, 'solver_iterations': iterations, 'real_time_factor': r.real_time_factor,
            'wall_s': r.wall_s, 'sim_s': r.sim_s,
            'plant_step_median_ms': float(np.median(r.part_s['plant_step']) * 1e3),
            'metrics': {k: metric(r.summary, k) for k in TOLERANCES}}


def judge(rows: list[dict]) -> dict:
    """Deviation of every row from the reference row, within-tolerance flags, the recommendation."""
    ref = max(rows, key=lambda r: (r['physics_rate_hz'], r['solver_iterations']))
    for row in rows:
        dev = {}
        for k, tol in TOLERANCES.items():
            a, b = row['metrics'][k], ref['metrics'][k]
            dev[k] = None if a is None or b is None else abs(a - b)
        row['deviation'] = dev
        row['within_tolerance'] = all(d is None or d <= TOLERANCES[k] + 1e-12 for k, d in dev.items())
    ok = [r for r in rows if r['within_tolerance']]
    best = max(ok, key=lambda r: r['real_time_factor'])
    default = PlantParams()
    return {'reference': {'physics_rate_hz': ref['physics_rate_hz'], 'solver_iterations': ref['solver_iterations']},
            'recommended': {'physics_rate_hz': best['physics_rate_hz'],
                            'solver_iterations': best['solver_iterations'],
                            'real_time_factor': best['real_time_factor']},
            'default': {'physics_rate_hz': default.physics_rate, 'solver_iterations': default.solver_iterations}}


def run(quick: bool = False, rates=RATES_HZ, iterations=ITERATIONS, duration: float | None = None) -> dict:
    if quick:   # the corners only, over the motion phase (the force phase starts at 11 s)
        rates, iterations, duration = (rates[0], rates[-1]), (iterations[0], iterations[-1]), duration or 3.0
    rows = [setting(r, i, duration) for r in rates for i in iterations]
    return {'benchmark': 'physics', 'duration_s': rows[0]['sim_s'], 'tolerances': TOLERANCES, 'rows': rows,
            **judge(rows), 'machine': machine()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='piperack bench physics', description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true')
    parser.add_argument('--out', type=Path)
    args = parser.parse_args(argv)
    text = json.dumps(run(args.quick), indent=2)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + '\n')
    print(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
