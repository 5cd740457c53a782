"""The physics-settings trade-off: Case 2 in one process at physics rates x solver iterations.

Every setting runs the first FULL_DURATION_S of Case 2 (the same effective scenario as ``piperack
run``, in lockstep, :func:`piperack.launch.inprocess.run_inprocess`) with ``plant.physics_rate`` and
``plant.solver_iterations`` overridden; the control period stays 10 ms (5, 10, 20 physics steps per
period).  Accuracy is judged against the most accurate setting of the grid (highest rate, most
iterations) by the scenario metrics of summary.json, each within a stated tolerance (TOLERANCES, or
the metric's change under another noise seed at the reference setting when that is larger); speed is
the plant's control period measured round-robin over all settings (:func:`interleaved_plant_cost`;
the scenario runs' own plant times and real-time factors are reported too).  The recommended
setting is the fastest one within every tolerance.
The row at the plant's default iterations is also the "RTF vs physics rate" scaling.
The grid's runs stop after the first force plateau; the full run then checks the recommended setting
on the whole scenario against the plant's defaults (every plateau, WHOLE_TOLERANCES) before it is
called a choice.
"""
from __future__ import annotations

import dataclasses
import sys
import time

import numpy as np

from piperack import resources
from piperack.bench.timing import bench_main, machine
from piperack.launch.inprocess import run_inprocess
from piperack.sim.params import PlantParams
from piperack.sim.plant import Plant
from piperack.sim.policies import HoldPolicy

RATES_HZ = (500.0, 1000.0, 2000.0)
# The unfold and path (11 s), the first force ramp (11-13 s) and 3 s of its 3 N plateau: every kind of
# contact of the scenario, at a third of the whole 42 s (9 settings must fit in the full suite).
FULL_DURATION_S = 16.0
QUICK_DURATION_S = 3.0
OTHER_SEED = 8    # the scenario's seed is 7
ITERATIONS = (10, 20, 50)
# Scenario metric -> largest accepted |change| against the reference setting (units of the metric).
# theta: a tenth of the paper's Case-2 steady-state error (0.0269 rad); E-E: a fifth of the 5 mm
# final-position bound; force: a tenth of the 0.3 N RMSE bound; contacts and falls must not change.
TOLERANCES: dict[str, float] = {
    'theta_ss_error_rad': 0.0027, 'theta_max_abs_rad': 0.0027, 'ee_final_position_error_m': 0.001,
    'ee_tracking_rmse_m': 0.001, 'force_rmse_N/3': 0.03,
    'force_overshoot_N': 0.1, 'fell': 0.0, 'unplanned_contacts': 0.0,
}

# The whole-scenario check adds the later plateaus and the constraint count.
WHOLE_TOLERANCES: dict[str, float] = {**TOLERANCES, 'force_rmse_N/6': 0.03, 'force_rmse_N/9': 0.03,
                                      'constraint_violations': 0.0}


def metric(summary: dict, key: str) -> float | None:
    if '/' in key:
        outer, inner = key.split('/')
        value = (summary.get(outer) or {}).get(inner)
    else:
        value = summary.get(key)
    return None if value is None else float(value)


def setting(rate: float, iterations: int, duration: float | None, extra: tuple[str, ...] = (),
            tolerances: dict[str, float] = TOLERANCES) -> dict:
    r = run_inprocess(resources.config_path('case2_inspection.yaml'),
                      [f'plant.physics_rate={rate!r}', f'plant.solver_iterations={iterations}', *extra], duration)
    return {'physics_rate_hz': rate, 'solver_iterations': iterations, 'real_time_factor': r.real_time_factor,
            'wall_s': r.wall_s, 'sim_s': r.sim_s,
            'plant_step_median_ms': float(np.median(r.part_s['plant_step']) * 1e3),
            'metrics': {k: metric(r.summary, k) for k in tolerances}}


def interleaved_plant_cost(settings: list[tuple[float, int]], rounds: int, periods: int) -> dict:
    """Median wall time of one control period of ``Plant.step`` [ms] per (rate, iterations), measured
    round-robin: every round times ``periods`` periods of each setting in turn (plant_bench's holding
    policy from its start pose), so a load burst on the shared machine hits all settings alike."""
    plants = []
    for rate, iterations in settings:
        plant = Plant(dataclasses.replace(PlantParams(), physics_rate=rate, solver_iterations=iterations))
        plants.append((plant, HoldPolicy(plant), [plant.reset()], []))
    try:
        clock = time.perf_counter
        for _ in range(rounds):
            for plant, policy, last, samples in plants:
                m = last[0]
                for _ in range(periods):
                    cmd = policy(m)
                    t0 = clock()
                    m = plant.step(cmd)
                    samples.append(clock() - t0)
                    if m.done:
                        m = plant.reset()
                last[0] = m
    finally:
        for plant, *_ in plants:
            plant.close()
    return {f'{rate:g}/{it}': float(np.median(p[3]) * 1e3) for (rate, it), p in zip(settings, plants)}


def _deviation(row: dict, ref: dict, tolerances: dict[str, float] = TOLERANCES) -> dict[str, float | None]:
    a, b = row['metrics'], ref['metrics']
    return {k: None if a[k] is None or b[k] is None else abs(a[k] - b[k]) for k in tolerances}


def judge_whole(recommended: dict, default: dict) -> dict:
    """The recommended setting's whole-scenario run against the defaults' (rows of :func:`setting`)."""
    dev = _deviation(recommended, default, WHOLE_TOLERANCES)
    failed = sorted(k for k, d in dev.items() if d is not None and d > WHOLE_TOLERANCES[k] + 1e-12)
    return {'duration_s': default['sim_s'], 'tolerances': WHOLE_TOLERANCES, 'recommended': recommended,
            'default': default, 'deviation': dev, 'failed': failed, 'accepted': not failed}


def whole_scenario_check(recommended: dict, default: dict) -> dict:
    """Run the recommended setting and the plant's defaults over the whole scenario; :func:`judge_whole`."""
    rows = [setting(r['physics_rate_hz'], r['solver_iterations'], None, tolerances=WHOLE_TOLERANCES)
            for r in (recommended, default)]
    return judge_whole(*rows)


def judge(rows: list[dict], other_seed: dict | None = None) -> dict:
    """Deviation of every row from the reference row, within-tolerance flags, the recommendation.

    ``other_seed``: the reference setting with another measurement-noise seed; a metric's tolerance is
    then the larger of TOLERANCES and that run's deviation (the scenario's own noise floor: a physics
    setting cannot be judged more finely than the noise moves the metric)."""
    ref = max(rows, key=lambda r: (r['physics_rate_hz'], r['solver_iterations']))
    floor = _deviation(other_seed, ref) if other_seed is not None else {}
    tolerance = {k: max(t, floor.get(k) or 0.0) for k, t in TOLERANCES.items()}
    for row in rows:
        dev = _deviation(row, ref)
        row['deviation'] = dev
        row['within_tolerance'] = all(d is None or d <= tolerance[k] + 1e-12 for k, d in dev.items())
    ok = [r for r in rows if r['within_tolerance']]
    # Ranked by the plant period measured round-robin (the only part the settings change; the
    # sequential runs' own times drift with the machine's load), else by their plant step.
    best = min(ok, key=lambda r: r.get('plant_period_interleaved_ms', r['plant_step_median_ms']))
    default = PlantParams()
    return {'reference': {'physics_rate_hz': ref['physics_rate_hz'], 'solver_iterations': ref['solver_iterations']},
            'noise_floor': floor, 'tolerance_applied': tolerance,
            'recommended': {'physics_rate_hz': best['physics_rate_hz'],
                            'solver_iterations': best['solver_iterations'],
                            'real_time_factor': best['real_time_factor'],
                            'plant_step_median_ms': best['plant_step_median_ms'],
                            'plant_period_interleaved_ms': best.get('plant_period_interleaved_ms')},
            'default': {'physics_rate_hz': default.physics_rate, 'solver_iterations': default.solver_iterations}}


def run(quick: bool = False, rates=RATES_HZ, iterations=ITERATIONS, duration: float | None = None) -> dict:
    """The grid over ``duration`` [s] of Case 2 (default FULL_DURATION_S; quick: the grid's corners over
    QUICK_DURATION_S of the motion phase)."""
    if quick:
        rates, iterations = (rates[0], rates[-1]), (iterations[0], iterations[-1])
    duration = duration or (QUICK_DURATION_S if quick else FULL_DURATION_S)
    rows = [setting(r, i, duration) for r in rates for i in iterations]
    cost = interleaved_plant_cost([(r, i) for r in rates for i in iterations], 3 if quick else 10, 20)
    for row in rows:
        row['plant_period_interleaved_ms'] = cost[f'{row["physics_rate_hz"]:g}/{row["solver_iterations"]}']
    other_seed = setting(max(rates), max(iterations), duration,
                         (f'plant.noise.seed={OTHER_SEED}', f'scenario.seed={OTHER_SEED}'))
    verdict = judge(rows, other_seed)
    key = ('physics_rate_hz', 'solver_iterations')
    if not quick and [verdict['recommended'][k] for k in key] != [verdict['default'][k] for k in key]:
        verdict['whole_scenario'] = whole_scenario_check(verdict['recommended'], verdict['default'])
    return {'benchmark': 'physics', 'duration_s': duration, 'tolerances': TOLERANCES, 'rows': rows,
            'other_seed': other_seed, **verdict, 'machine': machine()}


def main(argv: list[str] | None = None) -> int:
    return bench_main(run, 'piperack bench physics', __doc__, argv)


if __name__ == '__main__':
    sys.exit(main())
