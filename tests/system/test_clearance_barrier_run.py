"""The d0 barrier (on by default) on a rack where the arm breaks d0 without it (docs/HYBRID_CONTROL.md,
"The d0 guarantee"): the paper's rack with the inspected pipe 0.05 m lower, the paper's start, lockstep up
to t = 10.5 s, where the end of the approach under the inspected pipe brought a link to 0.0276 m.  The
same case runs with the barrier turned off and as it is (slots 12 and 13); the plant's truth judges the
clearance."""
from __future__ import annotations

import numpy as np
import pytest

from system_helpers import piperack_runs, scenario

pytestmark = [pytest.mark.ros, pytest.mark.slow]
D0 = 0.03
LOWER_PIPE = ('--set', 'description.rack.inspected.height_offset=-0.05', '--duration', '10.5')
OFF = ('--set', 'arm_controller.barrier.enabled=false')


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    case = scenario('case2_inspection.yaml')
    off, on = piperack_runs([
        (case, tmp_path_factory.mktemp('off') / 'run', 12, *LOWER_PIPE, *OFF),
        (case, tmp_path_factory.mktemp('on') / 'run', 13, *LOWER_PIPE)])
    for run in (off, on):
        assert run.returncode == 0, run.stdout + run.stderr
    return off, on


def test_without_the_barrier_the_arm_breaks_d0(runs):
    off, _ = runs
    assert off.summary['min_obstacle_distance_m'] < D0
    assert not np.any(off.series['arm']['barrier_rows'])


def test_with_the_default_barrier_the_arm_keeps_d0_and_the_task_goes_on(runs):
    _, on = runs
    s = on.summary
    assert s['min_obstacle_distance_m'] >= D0
    assert np.any(on.series['arm']['barrier_rows'] > 0)
    assert not s['fell'] and s['constraint_violations'] == 0 and s['unplanned_contacts'] == 0
    assert s['ee_tracking_rmse_m'] < 0.005
