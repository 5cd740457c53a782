"""summary.json of a run and its table next to the paper's numbers and the issue's bounds."""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

# force_rmse_N has one entry per force level the run held, and the levels are the scenario's: its row
# below is a template that the table repeats for each level.
FORCE_RMSE = 'force_rmse_N'

# summary key -> (label, the paper's number or statement, the bound the project checks)
PAPER: tuple[tuple[str, str, str, str], ...] = (
    ('theta_initial_rad', 'theta initial [rad]', '-0.1745', ''),
    ('theta_final_rad', 'theta final [rad]', '-> 0', ''),
    ('theta_ss_error_rad', 'theta steady-state error [rad]', '0.0269 (Case 2)', '<= 0.0269'),
    ('theta_max_abs_rad', 'max |theta| [rad]', '', '< 0.349 (20 deg)'),
    ('fell', 'fell', 'no', 'false'),
    ('constraint_violations', 'steps violating (7)-(9)', '0 (Fig. 7c-f, 8c-f)', '0'),
    ('max_wheel_slip_mps', 'max wheel slip [m/s]', '', ''),
    ('ee_pose_reached_error_m', 'probe pose error before pressing [m]', '', '< 0.005 (Case 2)'),
    ('ee_final_position_error_m', 'probe final position error (pressed) [m]', '', ''),
    ('ee_tracking_rmse_m', 'E-E tracking RMSE [m]', '', ''),
    (FORCE_RMSE, "force RMSE on the scenario's {} N level [N]", 'tracked (Fig. 9)', '< 0.3'),
    ('force_overshoot_N', 'force overshoot [N]', 'none (Fig. 9)', '< 10 % of plateau'),
    ('min_obstacle_distance_m', 'min arm-pipe distance [m]', 'd0 = 0.03', '>= 0.03'),
    ('min_self_distance_m', 'min self distance [m]', '', ''),
    ('unplanned_contacts', 'unplanned contact steps', '0', '0'),
    ('mpc_solve_ms.median', 'MPC solve median [ms]', '', ''),
    ('mpc_solve_ms.p99', 'MPC solve p99 [ms]', '', ''),
    ('controller_step_ms.median', 'arm controller step median [ms]', '', ''),
    ('controller_step_ms.p99', 'arm controller step p99 [ms]', '', ''),
    ('command_wait_ms.median', 'state out -> commands in, median [ms]', '', ''),
    ('command_wait_ms.p99', 'state out -> commands in, p99 [ms]', '', ''),
    ('plant_step_ms.median', 'physics step (10 x 1 ms) median [ms]', '', ''),
    ('real_time_factor', 'real-time factor', '', ''),
    ('deadline_misses', 'deadline misses', '', ''),
    ('steps', 'control steps', '', ''),
)


def lookup(summary: dict[str, Any], key: str) -> Any:
    value: Any = summary
    for part in key.split('.'):
        if not isinstance(value, dict) or part not in value:
            return None
        value = value[part]
    return value


def _fmt(value: Any) -> str:
    if value is None:
        return '-'
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        if not math.isfinite(value):
            return str(value)
        return f'{value:.4g}' if abs(value) >= 1e-3 or value == 0.0 else f'{value:.3e}'
    return str(value)


def _rows(summary: dict[str, Any]) -> list[tuple[str, str, str, str]]:
    rows = []
    for key, label, paper, bound in PAPER:
        if key != FORCE_RMSE:
            rows.append((label, _fmt(lookup(summary, key)), paper, bound))
            continue
        # Level keys such as '2.5' hold a dot, so they are read directly, not through lookup().
        per_level = summary.get(FORCE_RMSE) or {}
        if not per_level:
            rows.append(("force RMSE on the scenario's levels (none held) [N]", '-', paper, bound))
        rows += [(label.format(level), _fmt(value), paper, bound) for level, value in per_level.items()]
    return rows


def table(summary: dict[str, Any]) -> str:
    rows = [('metric', 'this run', 'paper', 'bound')]
    rows += _rows(summary)
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    lines = [f'scenario {summary.get("scenario")}  overrides {summary.get("overrides") or "{}"}  '
             f'mode {summary.get("mode")}  seed {summary.get("seed")}']
    for i, row in enumerate(rows):
        lines.append('  '.join(c.ljust(w) for c, w in zip(row, widths)).rstrip())
        if i == 0:
            lines.append('  '.join('-' * w for w in widths))
    if summary.get('fall_reason'):
        lines.append(f'fall reason: {summary["fall_reason"]}')
    return '\n'.join(lines)


def write(summary: dict[str, Any], path: Path) -> Path:
    path.write_text(json.dumps(summary, indent=2, sort_keys=False) + '\n')
    return path
