"""Where the time goes: cProfile of the parts that miss their targets (docs/PERFORMANCE.md).

- ``controller``: 200 arm controller steps (controller_bench's setup, 21 joints);
- ``mpc``: the MPC closed loop of scaling_bench at K = 10 (Case-2 constraint set);
- ``inprocess``: Case 2 in one process (3 s of sim time; the plant, truth, MPC and arm controller);
- ``terminal_refresh``: the one optimisation made here, before/after (see :func:`terminal_refresh`).
For each: the functions with the largest own time (tottime) and cumulative time, as shares of the
profiled total [%].  cProfile's overhead inflates Python-heavy code: read the shares, not the times.
"""
from __future__ import annotations

import cProfile
import pstats
import sys
from pathlib import Path

from piperack import resources
from piperack.bench.timing import bench_main, machine

TOP = 12


def _table(profile: cProfile.Profile, top: int = TOP) -> dict:
    stats = pstats.Stats(profile)
    total = stats.total_tt
    rows = []
    for (file, line, name), (cc, nc, tt, ct, _) in stats.stats.items():
        where = f'{Path(file).parent.name}/{Path(file).name}:{line}' if line else file
        rows.append({'function': f'{name} ({where})', 'calls': nc, 'tottime_share': tt / total,
                     'cumtime_share': ct / total})
    own = sorted(rows, key=lambda r: -r['tottime_share'])[:top]
    cumulative = sorted(rows, key=lambda r: -r['cumtime_share'])[:top]
    return {'total_s': total, 'by_own_time': own, 'by_cumulative_time': cumulative}


def profile(fn) -> dict:
    prof = cProfile.Profile()
    prof.enable()
    fn()
    prof.disable()
    return _table(prof)


def controller(steps: int = 200) -> dict:
    from piperack.bench.controller_bench import time_step
    from piperack.core import model as rm
    m = rm.load_robot_model()
    return profile(lambda: time_step(m, steps))


def mpc(steps: int = 200) -> dict:
    from piperack.bench.scaling_bench import mpc_vs_horizon
    return profile(lambda: mpc_vs_horizon((10,), steps))


def inprocess(duration: float = 2.0) -> dict:
    from piperack.launch.inprocess import run_inprocess
    return profile(lambda: run_inprocess(resources.config_path('case2_inspection.yaml'), duration=duration))


def terminal_refresh(duration: float, tolerances=(1.0e-6, None)) -> list[dict]:
    """The optimisation of the MPC's terminal refresh, measured: Case 2 in one process with the old
    (1e-6) and the current ``mpc.TERMINAL_REFRESH_REL``; the MPC part's wall time and the metrics."""
    import numpy as np

    from piperack.core import mpc as mpc_module
    from piperack.launch.inprocess import run_inprocess
    current = mpc_module.TERMINAL_REFRESH_REL
    out = []
    try:
        for tol in tolerances:
            mpc_module.TERMINAL_REFRESH_REL = current if tol is None else tol
            r = run_inprocess(resources.config_path('case2_inspection.yaml'), duration=duration)
            s = r.summary
            out.append({'terminal_refresh_rel': mpc_module.TERMINAL_REFRESH_REL, 'duration_s': duration,
                        'mpc_median_ms': float(np.median(r.part_s['mpc']) * 1e3),
                        'mpc_p99_ms': float(np.percentile(r.part_s['mpc'], 99) * 1e3),
                        **{k: s[k] for k in ('theta_ss_error_rad', 'theta_max_abs_rad', 'ee_final_position_error_m',
                                             'constraint_violations', 'mpc_status_nonzero_steps')}})
    finally:
        mpc_module.TERMINAL_REFRESH_REL = current
    return out


def run(quick: bool = False) -> dict:
    return {'benchmark': 'profile', 'controller': controller(100 if quick else 300),
            'mpc': mpc(100 if quick else 300), 'inprocess': inprocess(1.0 if quick else 3.0),
            'terminal_refresh': terminal_refresh(3.0 if quick else 12.0), 'machine': machine()}


def main(argv: list[str] | None = None) -> int:
    return bench_main(run, 'piperack bench profile', __doc__, argv)


if __name__ == '__main__':
    sys.exit(main())
