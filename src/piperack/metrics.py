"""Summary metrics of a run (the keys of ``summary.json``) from the time series of the labelled topics.

Pure functions of columns: ``truth`` holds the fields of ``/plant/truth``, ``mpc`` those of
``/mpc/status``, ``arm`` those of ``/arm/status`` (docs/INTERFACES.md), each as field name -> 1-D array
in publication order.  Every series carries a column ``t`` [s, sim time]: ``/plant/truth`` publishes it;
for the status topics it is their own ``t`` field when published, otherwise the bag's receive stamp
(``piperack.bag.analyze``).  The launcher's summary.json and ``piperack analyze`` both call
:func:`summarize`, so the two agree by construction (docs/BAGS.md lists every definition).

Units: rad, m, N, ms; booleans travel as 0/1 floats in the arrays.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

Columns = Mapping[str, np.ndarray]

@dataclass(frozen=True)
class MetricSettings:
    """Thresholds of the metric definitions (docs/BAGS.md).

    ``steady_window_s``: theta steady state = mean |theta| over the final window (issue 7: 2 s).
    ``theta_limit_rad``: the +-20 deg state bound of eq. (9).  ``tau_limit_Nm``: the +-1 N m wheel box
    of eq. (9).  ``slip_tolerance_mps``: slip speed above which the no-slip constraint (8) counts as
    failed.  ``force_settle_s``: time after a force plateau is reached before its RMSE counts, and the
    shortest hold of the desired force that makes a plateau.  ``plateau_tolerance_N``: |f_des - F|
    below which a sample belongs to plateau F.
    """

    steady_window_s: float = 2.0
    theta_limit_rad: float = math.radians(20.0)
    tau_limit_Nm: float = 1.0
    tau_tolerance_Nm: float = 1e-6
    slip_tolerance_mps: float = 1e-3
    force_settle_s: float = 0.5
    plateau_tolerance_N: float = 1e-6


def columns(rows: Sequence[Mapping[str, float]]) -> dict[str, np.ndarray]:
    """Field -> array from a sequence of labelled samples (``piperack.labels.as_mapping`` output).

    Fields missing from some samples raise KeyError: a topic's layout does not change within a run.
    """
    if not rows:
        return {}
    names = list(rows[0])
    return {n: np.array([float(r[n]) for r in rows]) for n in names}


def percentiles_ms(samples: np.ndarray) -> dict[str, float | None]:
    """{median, p99} of a timing series [ms] (None for an empty series)."""
    s = np.asarray(samples, dtype=float)
    if s.size == 0:
        return {'median': None, 'p99': None}
    return {'median': float(np.median(s)), 'p99': float(np.percentile(s, 99))}


def theta_metrics(truth: Columns, settings: MetricSettings = MetricSettings()) -> dict[str, float]:
    """theta_initial/final, steady-state error (mean |theta| over the final window, which starts strictly
    after t_end - window: 200 samples for 2 s at 100 Hz), max |theta| [rad]."""
    t, theta = truth['t'], truth['theta']
    final = t > t[-1] - settings.steady_window_s + 1e-6  # 1 us of slack: stamps are whole ns
    return {'theta_initial_rad': float(theta[0]), 'theta_final_rad': float(theta[-1]),
            'theta_ss_error_rad': float(np.mean(np.abs(theta[final]))),
            'theta_max_abs_rad': float(np.max(np.abs(theta)))}


def fall(truth: Columns, settings: MetricSettings = MetricSettings()) -> tuple[bool, str | None]:
    """(fell, reason): the plant's ``fell`` flag, with the state at the first fallen step as the reason."""
    fell = truth['fell'] > 0.5
    if not fell.any():
        return False, None
    k = int(np.argmax(fell))
    reasons = []
    if abs(truth['theta'][k]) > settings.theta_limit_rad:
        reasons.append(f'|theta| = {abs(truth["theta"][k]):.3f} rad beyond {settings.theta_limit_rad:.3f}')
    for w in (1, 2):
        if truth[f'wheel_{w}_contact'][k] < 0.5:
            reasons.append(f'wheel {w} lost contact')
    reason = ', '.join(reasons) if reasons else 'plant reported a fall'
    return True, f'{reason} at t = {truth["t"][k]:.2f} s'


def constraint_violation_steps(truth: Columns, settings: MetricSettings = MetricSettings()) -> np.ndarray:
    """Per control step: True where the plant's truth breaks (7), (8) or (9).

    (7) the resultant leaves the support cone: a wheel with no contact or a non-positive normal force;
    (8) a wheel slips: |slip speed| > slip tolerance;  (9) |tau_w applied| above the box, or
    |theta| beyond the state bound.  The first sample is the initial condition, published before any
    physics step: no contact force exists yet, so it is not a control step and is never counted.
    """
    bad = np.zeros(truth['t'].shape, dtype=bool)
    for w in (1, 2):
        bad |= (truth[f'wheel_{w}_contact'] < 0.5) | (truth[f'wheel_{w}_normal_N'] <= 0.0)
        bad |= np.abs(truth[f'wheel_{w}_slip_mps']) > settings.slip_tolerance_mps
        bad |= np.abs(truth[f'tau_w{w}_applied']) > settings.tau_limit_Nm + settings.tau_tolerance_Nm
    bad |= np.abs(truth['theta']) > settings.theta_limit_rad
    bad[:1] = False
    return bad


def plateau_key(level_N: float) -> str:
    """Key of a force level [N] in ``force_rmse_N``: rounded to 1e-6 N with trailing zeros dropped, so
    integer levels keep the paper's keys ("3", "6", "9") and others read "2.5", "0.3"."""
    key = np.format_float_positional(round(float(level_N), 6), trim='-')
    return '0' if key == '-0' else key


def force_levels(arm: Columns, settings: MetricSettings = MetricSettings()) -> tuple[float, ...]:
    """Levels [N] of the plateaus that the desired force ``f_des_N`` holds, in order of first arrival.

    A plateau is a stretch of consecutive samples within the plateau tolerance of the stretch's first
    sample that lasts at least the settling time (so its RMSE has samples); its level is the value
    f_des takes most often there (on a ramped reference: exactly the scenario's level).  0 N is no
    plateau: it is the reference before and without contact.  A level met again is the same plateau.
    """
    t, f_des = arm['t'], arm['f_des_N']
    tol = settings.plateau_tolerance_N
    levels: list[float] = []
    first = 0
    for k in range(1, f_des.size + 1):
        if k < f_des.size and abs(f_des[k] - f_des[first]) < tol:
            continue
        if t[k - 1] >= t[first] + settings.force_settle_s:
            values, counts = np.unique(f_des[first:k], return_counts=True)
            level = float(values[np.argmax(counts)])
            if abs(level) >= tol and all(abs(level - other) >= tol for other in levels):
                levels.append(level)
        first = k
    return tuple(levels)


def force_plateau_masks(arm: Columns, settings: MetricSettings = MetricSettings()
                        ) -> dict[str, tuple[float, np.ndarray, np.ndarray]]:
    """Plateau key (:func:`plateau_key`) -> (level [N], samples on the plateau, samples on it after the
    settling time), for every level of :func:`force_levels`."""
    t, f_des = arm['t'], arm['f_des_N']
    out = {}
    for value in force_levels(arm, settings):
        on = np.abs(f_des - value) < settings.plateau_tolerance_N
        settled = on & (t >= t[np.argmax(on)] + settings.force_settle_s)
        out[plateau_key(value)] = (value, on, settled)
    return out


def force_metrics(arm: Columns, settings: MetricSettings = MetricSettings()) -> dict[str, object]:
    """force_rmse_N [N] per plateau the run holds (after settling) and force_overshoot_N [N] (max
    f_meas - F on any plateau F, >= 0)."""
    f_meas, f_des = arm['f_meas_N'], arm['f_des_N']
    rmse: dict[str, float | None] = {}
    overshoot = 0.0
    for key, (level, on, settled) in force_plateau_masks(arm, settings).items():
        err = f_meas[settled] - f_des[settled]
        rmse[key] = float(np.sqrt(np.mean(err ** 2))) if err.size else None
        overshoot = max(overshoot, float(np.max(f_meas[on] - level)))
    return {'force_rmse_N': rmse, 'force_overshoot_N': overshoot}


def ee_metrics(truth: Columns, arm: Columns) -> dict[str, float | None]:
    """E-E position metrics [m]:

    - ``ee_final_position_error_m``: truth E-E at the end of the run vs the final desired position;
      in a pressing phase it includes the motion along the force-controlled axis (the probe closes its
      planned stand-off to touch the surface), so it measures where the probe ends, not tracking;
    - ``ee_pose_reached_error_m``: the same at the last sample before the force reference first becomes
      positive (the probe has reached and held its planned pose; the run's final sample if it never does);
    - ``ee_tracking_rmse_m``: RMSE of the controller's pose error over the motion-controlled samples
      (lambda < 0.5, i.e. before the force-control switch).
    """
    def error_at(t_truth: float, k_arm: int) -> float:
        k = int(np.searchsorted(truth['t'], t_truth, side='right')) - 1
        position = np.array([truth['ee_x'][k], truth['ee_y'][k], truth['ee_z'][k]])
        goal = np.array([arm['ee_x_des'][k_arm], arm['ee_y_des'][k_arm], arm['ee_z_des'][k_arm]])
        return float(np.linalg.norm(position - goal))

    last = len(arm['ee_x_des']) - 1
    pressing = np.flatnonzero(np.asarray(arm.get('f_des_N', np.zeros(last + 1))) > 0.0)
    before = int(pressing[0]) - 1 if pressing.size and pressing[0] > 0 else last
    arm_t = arm.get('t', truth['t'])
    free = arm['lambda'] < 0.5
    err = arm['ee_pos_err_m'][free]
    return {'ee_final_position_error_m': error_at(float(truth['t'][-1]), last),
            'ee_pose_reached_error_m': error_at(float(arm_t[before]), before),
            'ee_tracking_rmse_m': float(np.sqrt(np.mean(err ** 2))) if err.size else None}


def real_time_factor(sim_duration_s: float, wall_duration_s: float | None) -> float | None:
    """Simulated seconds per wall-clock second (None when the wall duration is unknown)."""
    if wall_duration_s is None or wall_duration_s <= 0.0:
        return None
    return float(sim_duration_s / wall_duration_s)


def summarize(truth: Columns, mpc: Columns, arm: Columns, *, wall_duration_s: float | None = None,
              settings: MetricSettings = MetricSettings()) -> dict[str, object]:
    """Every metric of summary.json that the time series determine (the launcher adds scenario,
    overrides and seed).  ``wall_duration_s``: wall-clock length of the run, for real_time_factor."""
    fell, reason = fall(truth, settings)
    slip = np.maximum(np.abs(truth['wheel_1_slip_mps']), np.abs(truth['wheel_2_slip_mps']))
    out: dict[str, object] = dict(theta_metrics(truth, settings))
    out.update({
        'fell': fell, 'fall_reason': reason,
        'constraint_violations': int(np.count_nonzero(constraint_violation_steps(truth, settings))),
        'max_wheel_slip_mps': float(np.max(slip)),
    })
    out.update(ee_metrics(truth, arm))
    out.update(force_metrics(arm, settings))
    out.update({
        'min_obstacle_distance_m': float(np.min(truth['min_obstacle_distance_m'])),
        'min_self_distance_m': float(np.min(truth['min_self_distance_m'])),
        'unplanned_contacts': int(np.count_nonzero(truth['unplanned_contacts'] > 0.5)),
        'mpc_solve_ms': percentiles_ms(mpc['solve_ms']),
        'controller_step_ms': percentiles_ms(arm['step_ms']),
        'real_time_factor': real_time_factor(float(truth['t'][-1] - truth['t'][0]), wall_duration_s),
        'deadline_misses': int(truth['deadline_misses'][-1]) if 'deadline_misses' in truth else None,
        'steps': int(truth['t'].size),
        'mpc_status_nonzero_steps': int(np.count_nonzero(mpc['status'] != 0)),
    })
    return out
