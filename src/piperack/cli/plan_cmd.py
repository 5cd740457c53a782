"""`piperack plan`: the Case-2 E-E plan (Sec. 5) as DIR/plan.json and DIR/potential_map.png (Fig. 4).

``piperack plan SCENARIO.yaml --out DIR [--set NAME=VALUE ...]``; before writing them it builds the
whole-arm reference from the start as ``piperack run`` does (piperack.launch.feasibility; the run's world
and the reference's cache go to DIR too).  Exit status 2 (piperack.cli.main) in one line when the case is
infeasible (no collision-free plan, or the arm cannot follow it: what binds, where) or when the scenario
file, an override or --out is bad.  ``--set description.KEY=VALUE`` plans in a changed rack (or robot):
the run's world, written to DIR/world (piperack.launch.description).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from piperack.core.case2 import Case2Plan, plan_case2, plan_to_json
from piperack.core.config import ConfigError, check_output_dir
from piperack.core.model import load_robot_model
from piperack.core.planner import BLOCKED, UNREACHED, Circle, PlanningError
from piperack.launch import description
from piperack.launch.feasibility import check_feasible, write_run_world
from piperack.launch.prepare import RunOptions, prepare
from piperack.launch.scenario import parse_assignment


def draw_potential_map(plan: Case2Plan, path: Path) -> None:
    """Fig. 4: potential heat map, inflated obstacles, raw cell path, simplified path, start and goal."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle as CirclePatch
    from matplotlib.patches import Rectangle as RectanglePatch

    planned = plan.path
    grid = planned.grid
    (y0, z0), (y1, z1) = grid.bounds()
    potential = np.ma.masked_where(planned.potential < 0, planned.potential.astype(float))
    fig, ax = plt.subplots(figsize=(6.4, 6.0))
    image = ax.imshow(potential.T, origin='lower', extent=(y0, y1, z0, z1), cmap='viridis',
                      interpolation='nearest')
    blocked = np.ma.masked_where(planned.potential != BLOCKED, np.ones(grid.shape))
    ax.imshow(blocked.T, origin='lower', extent=(y0, y1, z0, z1), cmap='Greys', vmin=0, vmax=1.6,
              interpolation='nearest')
    unreached = np.ma.masked_where(planned.potential != UNREACHED, np.ones(grid.shape))
    ax.imshow(unreached.T, origin='lower', extent=(y0, y1, z0, z1), cmap='Reds', vmin=0, vmax=3,
              interpolation='nearest')
    fig.colorbar(image, ax=ax, label='potential (cells to goal)', fraction=0.046, pad=0.04)
    for o in planned.obstacles:
        if isinstance(o, Circle):
            ax.add_patch(CirclePatch(o.center, o.radius, fill=False, color='white', lw=1.5))
            ax.add_patch(CirclePatch(o.center, o.radius + planned.inflation, fill=False, color='white',
                                     ls=':', lw=1.2))
        else:
            w, h = o.upper[0] - o.lower[0], o.upper[1] - o.lower[1]
            ax.add_patch(RectanglePatch(o.lower, w, h, fill=False, color='white', lw=1.5))
    raw = np.array(planned.raw)
    simple = np.array(planned.waypoints)
    ax.plot(raw[:, 0], raw[:, 1], 'k.-', lw=1.0, ms=4, label=f'cell path ({len(planned.cells)} cells)')
    ax.plot(simple[:, 0], simple[:, 1], '-', color='orange', lw=2.0,
            label=f'simplified ({len(simple)} waypoints)')
    goal = plan.waypoints[-1][1:]
    ax.plot([simple[-1, 0], goal[0]], [simple[-1, 1], goal[1]], '--', color='orange', lw=1.5,
            label='approach from below')
    ax.plot(*simple[0], 'o', color='red', ms=8, label='start')
    ax.plot(*simple[-1], 'o', color='red', ms=8, mfc='none', label='goal cell point')
    ax.plot(*goal, '^', color='red', ms=8, label='inspection pose')
    ax.set_xlabel('y in W [m]')
    ax.set_ylabel('z in W [m]')
    ax.set_title(f'Navigation function, x = {plan.plane_x:.3f} m, '
                 f'{grid.resolution:.3g} m cells, {planned.connectivity}-connected', fontsize=10)
    ax.set_aspect('equal')
    ax.legend(loc='lower right', fontsize=7, framealpha=0.8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='piperack plan', description=__doc__.splitlines()[0])
    parser.add_argument('scenario', type=Path, help='scenario parameter file (config/case2_inspection.yaml)')
    parser.add_argument('--out', type=Path, required=True, help='output directory')
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                        help='override a parameter (planner.grid.connectivity=8, scenario.initial_theta=0)')
    args = parser.parse_args(argv)
    check_output_dir(args.out, '--out')
    overrides = dict(parse_assignment(item) for item in args.set)
    model = None
    if any(description.is_description_key(key) for key in overrides):
        # --set description.*: the plan in the run's world (written to --out), as the planner node plans it
        world = write_run_world(prepare(RunOptions(args.scenario, overrides=list(args.set))), args.out)
        overrides = {k: v for k, v in overrides.items() if not description.is_description_key(k)}
        overrides['scenario.description_file'] = str(world.description)
        model = load_robot_model(world.robot_urdf)
    try:
        plan = plan_case2(args.scenario, overrides, model=model)
    except PlanningError as exc:
        raise ConfigError(f'{args.scenario.name}: infeasible: {exc}') from None
    args.out.mkdir(parents=True, exist_ok=True)
    # The whole-arm reference from the start, as `piperack run` checks it (its world and cache in --out).
    scenario = prepare(RunOptions(args.scenario, overrides=list(args.set)))
    world = write_run_world(scenario, args.out)   # first: the effective scenario then names the run's world
    reference = check_feasible(scenario, scenario.write(args.out / 'scenario.yaml'), world)
    result = plan_to_json(plan)
    if reference is not None:
        result['checks'].update(min_arm_pipe_clearance_m=reference.min_pipe_distance,
                                min_arm_self_clearance_m=reference.min_self_distance,
                                max_arm_position_error_m=reference.max_position_error)
    (args.out / 'plan.json').write_text(json.dumps(result, indent=2) + '\n')
    draw_potential_map(plan, args.out / 'potential_map.png')
    checks = result['checks']
    print(f"plan: {len(result['waypoints'])} waypoints, {result['duration_s']:.2f} s, "
          f"cell path {len(plan.path.cells)} cells -> {len(plan.path.waypoints)} waypoints; "
          f"min probe clearance {checks['min_probe_clearance_m']:.4f} m, "
          f"reach margin {checks['reach_margin_m']:.4f} m; wrote {args.out}/plan.json, "
          f"{args.out}/potential_map.png")
    return 0
