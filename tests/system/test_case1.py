"""Case 1 (Sec. 8.1) end to end: plant, MPC and arm controller as separate processes over DDS.

Claims: theta from -0.1745 rad to |theta| < 1e-3 rad within 3 s of sim time, the wheel torques
saturated at the start, zero constraint violations, no fall.
"""
from __future__ import annotations

import numpy as np
import pytest

from system_helpers import summary_differences

pytestmark = [pytest.mark.ros, pytest.mark.slow]


@pytest.fixture(scope='module')
def case1(case1_reference):
    """The session's Case-1 run (tests/conftest.py; also the fault suite's undisturbed reference)."""
    return case1_reference


def test_theta_converges_within_3_s(case1):
    truth = case1.series['truth']
    assert truth['theta'][0] == pytest.approx(-0.1745, abs=1e-4)
    after = truth['t'] >= 3.0
    assert after.any()
    assert np.max(np.abs(truth['theta'][after])) < 1e-3


def test_wheel_torques_saturate_at_the_start(case1):
    mpc = case1.series['mpc']
    start = mpc['t'] <= 0.03
    at_limit = 1.0 - 1e-4  # the +-1 N m box of eq. (9), to the QP solver's tolerance (mpc.eps_abs)
    assert np.all(np.abs(mpc['u_tau1'][start]) >= at_limit)
    assert np.all(np.abs(mpc['u_tau2'][start]) >= at_limit)
    assert np.all(mpc['u_fp'] == 0.0)  # F_p off in Case 1


def test_no_fall_and_a_clean_lockstep_run(case1):
    s = case1.summary
    assert s['fell'] is False
    assert s['steps'] == 401 and s['samples'] == {'truth': 401, 'mpc': 401, 'arm': 401}
    assert s['lockstep_timeouts'] == 0 and s['watchdog_holds'] == 0 and s['commands_rejected'] == 0


def test_zero_constraint_violations(case1):
    assert case1.summary['constraint_violations'] == 0


def test_summary_equals_the_committed_values(case1, pytestconfig):
    """The run's summary.json, wall-clock and CPU entries aside, equals the values committed in
    tests/system/expected_summaries.json: a lockstep run is deterministic, so a change that alters any
    metric, count or sample of this scenario fails here (regenerate deliberately with
    ``pytest tests/system --update-expected-summaries``, review the diff, commit it)."""
    differing = summary_differences(pytestconfig, 'case1_stabilization', case1.summary)
    assert not differing, differing
