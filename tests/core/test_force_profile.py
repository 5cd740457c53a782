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
