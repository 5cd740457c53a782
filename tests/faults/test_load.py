"""Load: a CPU hog process saturating a core.  Realtime mode: deadline misses counted and reported, no
crash.  Lockstep mode: the results do not depend on the load (every time series bit for bit equal to
an undisturbed run, wall-time fields aside)."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from fault_helpers import run
from system_helpers import scenario

# exclusive: the hog's load is the measurement's condition; no other test may add to it or suffer it.
pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.exclusive]
GROUP = 'load'
CASE1 = scenario('case1_stabilization.yaml')


@pytest.fixture(scope='module')
def cpu_hog():
    hog = subprocess.Popen([sys.executable, '-c', 'while True: pass'])
    yield hog
    hog.kill()
    hog.wait()


def test_lockstep_results_do_not_depend_on_load(tmp_path, reliability, clean_case1, cpu_hog):
    """First in the module: the reference (a session fixture, set up before the module's hog) is run
    without the hog: by this session where it has not run it yet, or taken from `make test`'s parallel
    session (tests/conftest.py, PIPERACK_CASE1_REFERENCE)."""
    result = run(CASE1, tmp_path / 'run', 2, '--duration', '2')
    loaded, clean = result.series, clean_case1.series
    n = len(loaded['truth']['t'])   # the whole 2 s, against the same steps of the (longer) reference
    compared, differing = 0, []
    for key in ('truth', 'mpc', 'arm'):
        for name in sorted(set(clean[key]) | set(loaded[key])):
            if name.endswith('_ms'):  # wall-time measurements
                continue
            compared += 1
            a, b = loaded[key].get(name), clean[key].get(name)
            if a is None or b is None or not np.array_equal(a, b[:n], equal_nan=True):  # NaN: not computed
                differing.append(f'{key}.{name}')
    ok = result.returncode == 0 and n == 201 and compared > 0 and not differing and cpu_hog.poll() is None
    reliability(GROUP, 'lockstep mode (Case 1, 2 s) with a CPU hog saturating a core',
                'results unchanged by the load: every series bit for bit equal to an undisturbed run',
                f'exit {result.returncode}; {compared} series compared ({len(loaded["truth"]["t"])} steps), '
                f'differing: {differing or "none"}; lockstep timeouts {result.summary.get("lockstep_timeouts")}',
                'n/a', 'none', ok)
    assert ok, differing


def test_realtime_under_load_counts_deadline_misses(tmp_path, reliability, cpu_hog):
    result = run(CASE1, tmp_path / 'run', 1, '--duration', '1', '--mode', 'realtime')
    s = result.summary
    counted = isinstance(s.get('deadline_misses'), int) and 0 <= s['deadline_misses'] <= s['steps']
    reported = 'deadline misses' in result.stdout
    # A run that missed more than 0.5 % of its periods, or fell more than 0.5 % of its 1 s behind wall
    # time, says so loudly (and only then).
    behind = counted and (s['deadline_misses'] > 0.005 * s['steps'] or (s.get('schedule_slip_s') or 0.0) > 0.005)
    loud = ('REAL TIME NOT KEPT' in result.stdout and 'behind wall time' in s.get('realtime_verdict', '')
            if behind else 'realtime_verdict' not in s)
    ok = (result.returncode == 0 and counted and reported and loud and s['steps'] == 101
          and cpu_hog.poll() is None)
    reliability(GROUP, 'realtime mode (Case 1, 1 s) with a CPU hog saturating a core',
                'deadline misses counted and reported, a run behind real time said so loudly, no crash',
                f'exit {result.returncode}; {s.get("deadline_misses")} deadline misses in {s.get("steps")} steps '
                f'(summary.json and the printed table: {reported}; the verdict line when behind: {loud}); '
                f'sim time {s.get("schedule_slip_s")} s behind wall time; real-time factor '
                f'{s.get("real_time_factor", float("nan")):.2f}; fell: {s.get("fell")}',
                'n/a (late commands: last command for 1 period, then the safe default)', 'none', ok)
    assert ok, result.stdout + result.stderr
