"""piperack.metrics: each definition of docs/BAGS.md on small hand-made series."""
import math

import numpy as np
import pytest

from piperack import metrics


def truth_series(n=500, ts=0.01, theta=None):
    t = np.arange(n) * ts
    theta = np.full(n, 0.01) if theta is None else theta
    ones, zeros = np.ones(n), np.zeros(n)
    return {'t': t, 'theta': theta, 'theta_dot': zeros, 'roll': theta, 'wheel_1_normal_N': 40 * ones,
            'wheel_2_normal_N': 40 * ones, 'wheel_1_slip_mps': zeros.copy(), 'wheel_2_slip_mps': zeros.copy(),
            'wheel_1_contact': ones.copy(), 'wheel_2_contact': ones.copy(), 'tau_w1_applied': zeros.copy(),
            'tau_w2_applied': zeros.copy(), 'ee_x': zeros, 'ee_y': zeros, 'ee_z': zeros,
            'min_obstacle_distance_m': 0.1 * ones, 'min_self_distance_m': 0.2 * ones,
            'unplanned_contacts': zeros.copy(), 'fell': zeros.copy()}


def test_theta_steady_state_is_mean_abs_over_final_two_seconds():
    n = 500
    theta = np.where(np.arange(n) < 290, -0.2, 0.0)
    theta[300:] = np.where(np.arange(200) % 2 == 0, 0.02, -0.02)  # |theta| = 0.02 over the last 2 s
    m = metrics.theta_metrics(truth_series(n, theta=theta))
    assert m['theta_ss_error_rad'] == pytest.approx(0.02, abs=1e-12)
    assert m['theta_initial_rad'] == -0.2 and m['theta_max_abs_rad'] == pytest.approx(0.2)


def test_constraint_violations_count_steps_of_7_8_9():
    truth = truth_series(100)
    truth['wheel_1_contact'][10] = 0.0          # (7) support lost
    truth['wheel_2_slip_mps'][20] = 0.01         # (8) slip
    truth['tau_w1_applied'][30] = 1.5            # (9) torque box
    truth['theta'][40] = math.radians(25.0)      # (9) state bound
    truth['tau_w2_applied'][50] = 1.0            # on the bound: allowed
    assert np.flatnonzero(metrics.constraint_violation_steps(truth)).tolist() == [10, 20, 30, 40]
    # The initial sample (before any physics step: no contact forces yet) is not a control step.
    truth['wheel_1_contact'][0] = truth['wheel_1_normal_N'][0] = 0.0
    assert np.flatnonzero(metrics.constraint_violation_steps(truth)).tolist() == [10, 20, 30, 40]


def test_fall_reason_names_the_state_at_the_first_fallen_step():
    truth = truth_series(100)
    truth['fell'][60:] = 1.0
    truth['theta'][60:] = -0.5
    truth['wheel_2_contact'][60:] = 0.0
    fell, reason = metrics.fall(truth)
    assert fell and 'wheel 2 lost contact' in reason and 't = 0.60 s' in reason and '0.500 rad' in reason
    assert metrics.fall(truth_series(100)) == (False, None)


def test_force_rmse_per_plateau_after_settling_and_overshoot():
    t = np.arange(0, 6, 0.01)
    f_des = np.where(t < 1, 3.0 * t, 3.0)
    f_des = np.where(t >= 3, np.minimum(3.0 + 3.0 * (t - 3), 6.0), f_des)
    f_meas = f_des.copy()
    on3 = np.abs(f_des - 3.0) < 1e-6
    settled = on3 & (t >= t[np.argmax(on3)] + 0.5)
    f_meas[on3 & ~settled] = 3.4                  # settling: excluded from the RMSE, counts for overshoot
    f_meas[settled] = 3.1
    arm = {'t': t, 'f_des_N': f_des, 'f_meas_N': f_meas}
    m = metrics.force_metrics(arm)
    assert m['force_rmse_N']['3'] == pytest.approx(0.1, abs=1e-9)
    assert m['force_rmse_N']['6'] == pytest.approx(0.0, abs=1e-12)
    assert list(m['force_rmse_N']) == ['3', '6']  # 9 N is never reached: no plateau, no key
    assert m['force_overshoot_N'] == pytest.approx(0.4, abs=1e-9)


def stepped_force(levels, offsets, ts=0.01, start=1.0, ramp=0.5, hold=2.0):
    """Linear ramps 0 -> levels[0] -> ... with ``hold`` s plateaus; f_meas = f_des + offsets[k] once
    plateau k has settled (0.5 s after it is reached), f_des + 1.0 before: the RMSE of plateau k is
    |offsets[k]| and the overshoot max(1, offsets)."""
    t = np.arange(0.0, start + len(levels) * (ramp + hold), ts)
    f_des, f_meas = np.zeros_like(t), np.zeros_like(t)
    lo = 0.0
    for k, (level, offset) in enumerate(zip(levels, offsets)):
        t0 = start + k * (ramp + hold)
        ramping = (t >= t0) & (t < t0 + ramp)
        f_des[ramping] = lo + (level - lo) * (t[ramping] - t0) / ramp
        on = t >= t0 + ramp
        f_des[on] = level
        f_meas[on] = level + np.where(t[on] >= t0 + ramp + 0.5, offset, 1.0)
        lo = level
    ramping = f_meas == 0.0
    f_meas[ramping] = f_des[ramping]
    return {'t': t, 'f_des_N': f_des, 'f_meas_N': f_meas}


@pytest.mark.parametrize('levels, keys', [((2.0, 5.0, 8.0), ['2', '5', '8']), ((2.5, 7.0), ['2.5', '7']),
                                          ((3.0, 6.0, 9.0), ['3', '6', '9'])])
def test_one_force_rmse_per_level_the_reference_holds(levels, keys):
    offsets = [0.05 * (k + 1) for k in range(len(levels))]
    m = metrics.force_metrics(stepped_force(levels, offsets))
    assert list(m['force_rmse_N']) == keys
    for key, offset in zip(keys, offsets):
        assert m['force_rmse_N'][key] == pytest.approx(offset, abs=1e-9)
    assert m['force_overshoot_N'] == pytest.approx(1.0, abs=1e-9)


def test_force_levels_skip_zero_short_holds_and_repeats():
    t = np.arange(0.0, 10.0, 0.01)
    f_des = np.zeros_like(t)
    f_des[(t >= 1.0) & (t < 1.3)] = 4.0          # held 0.3 s < settling time: no plateau
    f_des[(t >= 2.0) & (t < 4.0)] = 3.0
    f_des[(t >= 4.0) & (t < 6.0)] = 3.0 + 4e-7   # within the tolerance: the same plateau
    f_des[(t >= 7.0) & (t < 8.0)] = 3.0          # met again: still one key
    arm = {'t': t, 'f_des_N': f_des, 'f_meas_N': f_des.copy()}
    assert metrics.force_levels(arm) == (3.0,)
    assert list(metrics.force_metrics(arm)['force_rmse_N']) == ['3']
    # Exactly the settling time is enough: the plateau's last sample is its first settled one.
    f_des[(t >= 1.0) & (t < 1.505)] = 4.0
    assert metrics.force_levels(arm) == (4.0, 3.0)
    assert metrics.force_levels({'t': t, 'f_des_N': np.zeros_like(t)}) == ()


@pytest.mark.parametrize('levels', [(3.0, 6.0, 9.0), (2.0, 5.0, 8.0), (2.5, 7.0), (0.1, 0.3, 0.7)])
def test_levels_from_the_series_are_the_scenarios(levels):
    """The scenario's force reference, sampled as the arm controller publishes it (100 Hz over the
    whole Case-2 run), gives back exactly its levels_N."""
    from piperack.core.force_profile import ForceProfile
    profile = ForceProfile(levels_N=levels, ramp_start_s=(11.0, 23.0, 37.0)[:len(levels)])
    t = np.arange(4351) * 0.01
    f_des = np.array([profile.value(x) for x in t])
    found = metrics.force_levels({'t': t, 'f_des_N': f_des})
    assert [metrics.plateau_key(f) for f in found] == [metrics.plateau_key(f) for f in levels]
    assert found == pytest.approx(levels, abs=1e-12)


def test_plateau_keys_are_stable_for_any_float_level():
    assert [metrics.plateau_key(v) for v in (3.0, 6.0, 9.0, 2.5, 10.0, 0.1 + 0.2, 12.3456789, 7)] == \
        ['3', '6', '9', '2.5', '10', '0.3', '12.345679', '7']


def old_force_metrics(arm, settings=metrics.MetricSettings()):
    """force_metrics as it was with the paper's fixed 3 / 6 / 9 N plateaus, kept as the reference."""
    t, f_des, f_meas = arm['t'], arm['f_des_N'], arm['f_meas_N']
    rmse, overshoot = {}, 0.0
    for value in (3.0, 6.0, 9.0):
        on = np.abs(f_des - value) < settings.plateau_tolerance_N
        settled = np.zeros_like(on)
        if on.any():
            settled = on & (t >= t[np.argmax(on)] + settings.force_settle_s)
        err = f_meas[settled] - f_des[settled]
        rmse[f'{value:g}'] = float(np.sqrt(np.mean(err ** 2))) if err.size else None
        if on.any():
            overshoot = max(overshoot, float(np.max(f_meas[on] - float(f'{value:g}'))))
    return {'force_rmse_N': rmse, 'force_overshoot_N': overshoot}


@pytest.mark.parametrize('seed', [3, 7, 11])
def test_paper_levels_keep_their_keys_and_values(seed):
    from piperack.bag.synthetic import synthetic_run
    arm = synthetic_run(duration_s=8.0, seed=seed).series['/arm/status']
    new, old = metrics.force_metrics(arm), old_force_metrics(arm)
    assert list(new['force_rmse_N']) == list(old['force_rmse_N']) == ['3', '6', '9']
    assert new == old   # the same doubles, not approximately
    arm = stepped_force((3.0, 6.0, 9.0), (0.02, 0.04, 0.06))
    assert metrics.force_metrics(arm) == old_force_metrics(arm)


def test_other_levels_had_no_rmse_with_the_paper_plateaus():
    arm = stepped_force((2.0, 5.0, 8.0), (0.1, 0.2, 0.3))
    assert all(v is None for v in old_force_metrics(arm)['force_rmse_N'].values())
    assert all(v is not None for v in metrics.force_metrics(arm)['force_rmse_N'].values())


def test_ee_metrics_and_timings():
    truth = truth_series(3)
    truth['ee_y'] = np.array([0.0, 0.0, 0.003])
    truth['ee_z'] = np.array([0.0, 0.0, 0.004])
    arm = {'ee_x_des': np.zeros(3), 'ee_y_des': np.zeros(3), 'ee_z_des': np.zeros(3),
           'lambda': np.array([0.0, 0.0, 1.0]), 'ee_pos_err_m': np.array([0.003, 0.004, 9.0])}
    m = metrics.ee_metrics(truth, arm)
    assert m['ee_final_position_error_m'] == pytest.approx(0.005)
    assert m['ee_pose_reached_error_m'] == pytest.approx(0.005)  # no force phase: the final sample
    # A force phase from t[2] on: the pose is judged at t[1], before the probe presses.
    arm['f_des_N'] = np.array([0.0, 0.0, 3.0])
    truth['ee_z'] = np.array([0.0, 0.002, 0.009])
    m = metrics.ee_metrics(truth, arm)
    assert m['ee_pose_reached_error_m'] == pytest.approx(0.002)
    assert m['ee_final_position_error_m'] == pytest.approx(math.hypot(0.003, 0.009))
    assert m['ee_tracking_rmse_m'] == pytest.approx(math.sqrt((0.003 ** 2 + 0.004 ** 2) / 2))
    p = metrics.percentiles_ms(np.arange(101.0))
    assert p == {'median': 50.0, 'p99': 99.0}
    assert metrics.real_time_factor(10.0, 4.0) == 2.5 and metrics.real_time_factor(10.0, None) is None


def test_summarize_has_every_summary_json_key():
    from piperack.bag.synthetic import synthetic_run
    s = synthetic_run(duration_s=8.0).series
    out = metrics.summarize(s['/plant/truth'], s['/mpc/status'], s['/arm/status'], wall_duration_s=4.0)
    keys = {'theta_initial_rad', 'theta_final_rad', 'theta_ss_error_rad', 'theta_max_abs_rad', 'fell',
            'fall_reason', 'constraint_violations', 'max_wheel_slip_mps', 'ee_final_position_error_m',
            'ee_tracking_rmse_m', 'force_rmse_N', 'force_overshoot_N', 'min_obstacle_distance_m',
            'min_self_distance_m', 'unplanned_contacts', 'mpc_solve_ms', 'controller_step_ms',
            'real_time_factor', 'deadline_misses', 'steps'}
    assert keys <= set(out)
    assert set(out['force_rmse_N']) == {'3', '6', '9'} and all(v is not None for v in out['force_rmse_N'].values())
    assert out['steps'] == 800 and out['real_time_factor'] == pytest.approx(7.99 / 4.0)
