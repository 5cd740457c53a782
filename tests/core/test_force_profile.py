"""Force reference of Case 2: plateaus 3, 6, 9 N joined by smooth quintic ramps."""
from __future__ import annotations

import numpy as np
import pytest

from piperack.core.config import ConfigError, build
from piperack.core.force_profile import ForceProfile


def test_plateaus_and_zero_before_contact():
    f = ForceProfile(levels_N=(3.0, 6.0, 9.0), ramp_start_s=(11.0, 23.0, 37.0), ramp_duration_s=2.0)
    assert f.value(0.0) == 0.0 and f.value(11.0) == 0.0
    assert f.value(13.0) == pytest.approx(3.0) and f.value(20.0) == pytest.approx(3.0)
    assert f.value(25.0) == pytest.approx(6.0) and f.value(60.0) == pytest.approx(9.0)
    assert f.value(12.0) == pytest.approx(1.5)     # quintic midpoint
    assert f.contact_time == 11.0


def test_smooth_and_rate_matches_finite_differences():
    f = ForceProfile()
    t = np.linspace(0.0, 45.0, 45001)
    values = np.array([f.value(x) for x in t])
    assert np.max(np.abs(np.diff(values))) < 3.0 * 1.875 / 2.0 * 1e-3 + 1e-9   # no steps
    assert np.all(np.diff(values) >= -1e-12)                                    # monotone for rising levels
    for x in (11.3, 12.0, 24.1, 38.7, 30.0):
        h = 1e-6
        assert f.rate(x) == pytest.approx((f.value(x + h) - f.value(x - h)) / (2 * h), abs=1e-6)
    assert f.rate(11.0) == 0.0 and f.rate(13.0) == 0.0


def test_invalid_profiles_rejected_with_key():
    with pytest.raises(ConfigError, match='ramp_start_s'):
        build(ForceProfile, {'levels_N': [3.0, 6.0], 'ramp_start_s': [11.0, 12.0]}, 'f.yaml: force')
    with pytest.raises(ConfigError, match='same'):
        build(ForceProfile, {'levels_N': [3.0], 'ramp_start_s': [11.0, 23.0]}, 'f.yaml: force')


PAPER = ForceProfile((3.0, 6.0, 9.0), (13.0, 24.5, 38.5), 2.0)


def _reference_value(profile: ForceProfile, t: float) -> float:
    """The profile's f_des written out plainly: the last ramp started before t, from the previous level."""
    f, previous = 0.0, 0.0
    for start, level in zip(profile.ramp_start_s, profile.levels_N):
        if t <= start:
            break
        tau = min(1.0, (t - start) / profile.ramp_duration_s)
        f = previous + (level - previous) * tau ** 3 * (10.0 - 15.0 * tau + 6.0 * tau ** 2)
        previous = level
    return f


def test_schedule_equals_the_plain_profile():
    schedule = PAPER.schedule()
    for t in np.linspace(0.0, 45.0, 4501):
        assert schedule.value(t) == pytest.approx(_reference_value(PAPER, t), abs=1e-12)


def test_retarget_on_a_plateau_ramps_to_the_new_level_without_a_step():
    new = PAPER.schedule().retarget(30.0, (3.0, 7.0, 9.0))
    t = np.arange(0.0, 45.0, 0.001)
    f = np.array([new.value(x) for x in t])
    old = np.array([PAPER.value(x) for x in t])
    assert np.array_equal(f[t <= 30.0], old[t <= 30.0])            # the past is unchanged
    assert np.max(np.abs(np.diff(f))) < 7.0 * 0.001                  # no step: at most ~1.9 N/s x 1 ms
    assert new.value(32.0) == 7.0 and new.value(38.0) == 7.0
    assert new.value(38.5 + 2.0) == 9.0                              # the next ramp goes from 7 N to 9 N
    assert new.value(39.5) == pytest.approx(8.0)


def test_retarget_mid_ramp_starts_a_ramp_from_the_current_value():
    schedule = PAPER.schedule()
    f_now = schedule.value(25.0)
    new = schedule.retarget(25.0, (3.0, 7.0, 9.0))
    assert new.value(25.0) == f_now and new.value(25.001) == pytest.approx(f_now, abs=1e-3)
    assert new.value(27.0) == 7.0
    assert new.rate(26.0) > 0.0 and new.rate(27.5) == 0.0


def test_retarget_before_contact_and_of_a_future_plateau():
    new = PAPER.schedule().retarget(5.0, (4.0, 6.0, 8.0))
    assert new.value(10.0) == 0.0 and new.value(15.0) == 4.0 and new.value(40.5) == 8.0
    # A later ramp that would start before the retargeting ramp ends waits for it.
    late = PAPER.schedule().retarget(38.0, (3.0, 5.0, 9.0))
    assert late.value(38.6) < 6.0 and late.value(40.0) == 5.0 and late.value(42.0) == 9.0


def test_retarget_keeps_the_number_of_plateaus():
    with pytest.raises(ValueError, match='expected 3 levels'):
        PAPER.schedule().retarget(30.0, (3.0, 7.0))
