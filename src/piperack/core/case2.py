"""The Case-2 inspection plan (Sec. 8.2 with the planner of Sec. 5), built from a scenario file.

Timeline (``given`` timing, the paper's 6 s + 5 s):

1. unfold, 6 s: from the E-E pose of the rest configuration to the E-E pose of the first inspection
   configuration (the same joints with arm_joint_2 = pi/2: the coil tilted into the sagittal plane);
2. the planned path, 2 s in total shared by its segments equally (the paper's "1 s + 1 s through the
   waypoints" for its two segments) or in proportion to their lengths (``path_split: length``):
   Algorithm 1 in the sagittal plane at the constant x of the first inspection pose, from that pose
   to the approach point below the inspected pipe;
3. approach, 1.5 s: straight up to the inspection pose, the probe tip ``standoff`` below the lowest
   point of the inspected pipe, its z axis (the probing direction) pointing up at the surface, turned
   about that axis by ``probe_roll`` on the way (the wrist's clearance to the pipe in contact depends on
   it: docs/ARM_REFERENCE.md);
4. hold, 1.5 s.

E-E poses come from forward kinematics (piperack.core.model) placed in W with the rover standing on
the support pipe rolled so that the whole-robot CoM is at the scenario's initial angle theta_0, with
the rest configuration (piperack.core.geometry.standing_pose/roll_for_theta).  The plan assumes the
rover stays there; the controller tracks it in W.

Orientation: the rest and first-inspection orientations are the forward-kinematics ones; from the first
inspection pose on, every knot's orientation lies on the one geodesic from the first inspection
orientation to the inspection orientation (z up, x along the pipe), at the knot's fraction of the path
length, so the probe turns monotonically (for the paper's rack: down through the gap, towards the
inspected pipe, then up).

Checks: :func:`probe_clearance` (the probe tip against every true obstacle surface, sampled densely) and
:func:`reach_margin` (the tip stays within the arm's reach of the turret).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Mapping

import numpy as np
import pinocchio as pin

from piperack.core import config, geometry
from piperack.core import model as rm
from piperack.core.force_profile import ForceProfile
from piperack.core.params import Description, load_description
from piperack.core.planner import (
    Circle,
    Obstacle,
    PlannedPath,
    PlannerConfig,
    PlanningError,
    plan_path,
    polyline_length,
    segment_clearance,
)
from piperack.core.time_law import MotionLimits, PoseTrajectory, sample_uniformly, segment_duration
from piperack.core.trajectory import TrajectorySample

PLANNER_NODE = 'planner_node'
TILT_JOINT = 'arm_joint_2'
SUPPORT, INSPECTED = 'support_pipe', 'inspected_pipe'   # obstacle names of the two pipes


@dataclass(frozen=True)
class ScenarioConfig:
    """``/** scenario``: values every node of the scenario shares."""

    name: str = 'case2_inspection'
    description_file: str = 'robot.yaml'   # robot and rack description, relative to the scenario file
    initial_theta: float = -0.1745         # theta_0: whole-robot CoM angle at the start [rad]
    seed: int = 0                          # seed of every random draw of a run (noise)
    force_reference: ForceProfile = ForceProfile()


@dataclass(frozen=True)
class TimingConfig:
    """How the segment durations [s] are chosen.

    ``given`` (the paper's) or ``limits`` (derived from ``limits``, then only ``hold_s`` is used from
    here).
    """

    mode: Literal['given', 'limits'] = 'given'
    unfold_s: float = 6.0
    path_s: float = 2.0
    path_split: Literal['equal', 'length'] = 'equal'
    approach_s: float = 1.5
    hold_s: float = 1.5
    limits: MotionLimits = MotionLimits()

    def validate(self) -> None:
        """Raise ValueError naming the first parameter out of its range."""
        for name in ('unfold_s', 'path_s', 'approach_s'):
            if getattr(self, name) <= 0.0:
                raise ValueError(f'{name}: must be > 0, got {getattr(self, name)}')
        if self.hold_s < 0.0:
            raise ValueError(f'hold_s: must be >= 0, got {self.hold_s}')


@dataclass(frozen=True)
class FinalPoseConfig:
    """The inspection pose and its approach.

    The probe tip ``standoff`` below the inspected pipe's surface, reached by a vertical segment of
    ``approach_length`` from below [m], its x axis along the pipe turned by ``probe_roll`` [rad] about
    the probe axis (z, up) on that segment.
    """

    standoff: float = 0.01
    approach_length: float = 0.10
    probe_roll: float = 0.0   # rotation of the inspection pose about the probe axis, on the approach [rad]

    def validate(self) -> None:
        """Raise ValueError naming the first parameter out of its range."""
        if self.standoff < 0.0:
            raise ValueError(f'standoff: must be >= 0, got {self.standoff}')
        if self.approach_length <= 0.0:
            raise ValueError(f'approach_length: must be > 0, got {self.approach_length}')


@dataclass(frozen=True)
class PlannerNodeConfig:
    """The ``planner_node`` block."""

    planner: PlannerConfig = PlannerConfig()
    timing: TimingConfig = TimingConfig()
    final_pose: FinalPoseConfig = FinalPoseConfig()
    publish_rate_hz: float = 100.0   # samples per second on /planner/ee_trajectory (the control rate)
    use_sim_time: bool = True

    def validate(self) -> None:
        """Raise ValueError naming the first parameter out of its range."""
        if self.publish_rate_hz <= 0.0:
            raise ValueError(f'publish_rate_hz: must be > 0, got {self.publish_rate_hz}')


@dataclass(frozen=True)
class Case2Config:
    """The planner's whole configuration: the scenario (shared with the arm controller) and the node's own."""

    scenario: ScenarioConfig
    node: PlannerNodeConfig
    description: Description
    path: Path


def load_case2_config(path: str | Path, overrides: Mapping[str, Any] | None = None) -> Case2Config:
    """Read the scenario file: ``/** scenario`` and the ``planner_node`` block, strictly.

    ``overrides`` are dotted parameter names: ``scenario.*`` ones apply to the shared block, the others
    to planner_node (``planner.grid.connectivity``, ``timing.mode``).
    """
    path = Path(path)
    nodes = config.read_parameter_file(path)
    overrides = dict(overrides or {})
    shared = {k[len('scenario.'):]: v for k, v in overrides.items() if k.startswith('scenario.')}
    own = {k: v for k, v in overrides.items() if not k.startswith('scenario.')}
    scenario_tree = config.merge(nodes.get(config.SHARED_NODE, {}).get('scenario', {}), config.unflatten(shared))
    node_tree = config.merge(nodes.get(PLANNER_NODE, {}), config.unflatten(own))
    scenario = config.build(ScenarioConfig, scenario_tree, f'{path}: scenario')
    node = config.build(PlannerNodeConfig, node_tree, f'{path}: {PLANNER_NODE}')
    description_path = path.parent / scenario.description_file
    return Case2Config(scenario, node, load_description(description_path), path)


@dataclass(frozen=True)
class Case2Plan:
    """The timed Case-2 E-E trajectory in W, with what it was made from."""

    trajectory: PoseTrajectory
    path: PlannedPath               # Algorithm 1 result in the sagittal plane
    waypoints: tuple[np.ndarray, ...]  # knot positions (x, y, z) in W, hold excluded [m]
    durations: tuple[float, ...]    # one per moving segment [s]
    hold_s: float
    plane_x: float                  # constant x of the sagittal plan [m]
    rover_pose: pin.SE3             # T_s: S in W during the plan
    turret: np.ndarray              # joint-1/joint-2 intersection in W [m]
    reach: float                    # arm reach from the turret [m]
    obstacles: tuple[Obstacle, ...]  # true shapes: support pipe, inspected pipe, extras
    force: ForceProfile
    config: Case2Config

    @property
    def duration(self) -> float:
        """Duration of the planned motion [s]."""
        return self.trajectory.duration

    def sample(self, t: float) -> TrajectorySample:
        """Desired E-E pose, twist [v; w] and its derivative in W at t [s] (analytic)."""
        return self.trajectory.sample(t)

    def force_reference(self, t: float) -> float:
        """f_des(t) along the probe z axis [N]."""
        return self.force.value(t)

    def samples(self, rate_hz: float | None = None) -> list[TrajectorySample]:
        """The trajectory on every control tick (``publish_rate_hz`` by default), for transport."""
        return sample_uniformly(self.trajectory, rate_hz or self.config.node.publish_rate_hz)


def _first_inspection_configuration(model: rm.RobotModel) -> tuple[np.ndarray, np.ndarray]:
    rest = rm.ArmConfiguration.from_vector(model, rm.REST_CONFIGURATION)
    values = rest.as_dict()
    values[TILT_JOINT] = math.pi / 2
    return rest.values, rm.ArmConfiguration.from_mapping(model, values).values


def inspection_pose(pipe_center: tuple[float, float], pipe_radius: float, x: float, standoff: float) -> pin.SE3:
    """Probe tip ``standoff`` below the pipe's lowest point, z axis up (at the surface), x along the pipe."""
    return pin.SE3(np.eye(3), np.array([x, pipe_center[0], pipe_center[1] - pipe_radius - standoff]))


def _check_unplanned_segments(rest: np.ndarray, first: np.ndarray, approach: np.ndarray, goal: np.ndarray,
                              obstacles: tuple[Obstacle, ...], inflation: float) -> None:
    """Check that the two segments Algorithm 1 does not plan stay outside the inflated obstacles.

    They are the unfold (rest -> first inspection pose), and the approach except against the inspected
    pipe, which it meets from below by construction, ending ``standoff`` from its surface.  Exact, in
    y-z.
    """
    for o in obstacles:
        d = segment_clearance(rest[1:], first[1:], [o])
        if d <= inflation:
            raise PlanningError(f'unfold segment from the rest pose (y={rest[1]:.4f}, z={rest[2]:.4f}) to the '
                                f'first inspection pose (y={first[1]:.4f}, z={first[2]:.4f}) m passes {d:.4f} m '
                                f'from "{o.name}" (needs > {inflation:.4f} m)')
    for o in obstacles:
        d = segment_clearance(approach[1:], goal[1:], [o])
        if o.name != INSPECTED and d <= inflation:
            raise PlanningError(f'approach segment from (y={approach[1]:.4f}, z={approach[2]:.4f}) up to the '
                                f'inspection pose (y={goal[1]:.4f}, z={goal[2]:.4f}) m passes {d:.4f} m from '
                                f'"{o.name}" (needs > {inflation:.4f} m)')


def plan_case2(scenario_path: str | Path, overrides: Mapping[str, Any] | None = None,
               model: rm.RobotModel | None = None) -> Case2Plan:
    """Build the Case-2 plan from a scenario file (see the module docstring).

    Raises PlanningError if no collision-free path exists, ConfigError for a bad scenario file.
    """
    cfg = load_case2_config(scenario_path, overrides)
    model = model or rm.load_robot_model()
    data = rm.create_data(model)
    rover, rack = cfg.description.robot.rover, cfg.description.rack
    q_rest, q_inspect = _first_inspection_configuration(model)

    roll = geometry.roll_for_theta(rover, rack.support, rm.robot_com(model, data, q_rest),
                                   cfg.scenario.initial_theta)
    origin = geometry.standing_pose(rover, rack.support, roll)
    T_s = pin.SE3(rm.rover_rotation(roll), np.array([0.0, origin[0], origin[1]]))
    T_rest = T_s * rm.ee_pose(model, data, q_rest)
    T_first = T_s * rm.ee_pose(model, data, q_inspect)
    turret = T_s.act(data.arm.oMi[1].translation)

    fp = cfg.node.final_pose
    x = float(T_first.translation[0])
    T_goal = inspection_pose(rack.inspected.center, rack.inspected.radius, x, fp.standoff)
    approach = T_goal.translation - np.array([0.0, 0.0, fp.approach_length])

    obstacles = (Circle(rack.support.center, rack.support.radius, SUPPORT),
                 Circle(rack.inspected.center, rack.inspected.radius, INSPECTED),
                 *cfg.node.planner.obstacles())
    planned = plan_path(T_first.translation[1:], approach[1:], cfg.node.planner, obstacles)
    _check_unplanned_segments(T_rest.translation, T_first.translation, approach, T_goal.translation,
                              obstacles, cfg.node.planner.inflation)

    # Knots from the first inspection pose on, with orientations on one geodesic by path length.
    positions = [T_first.translation] + [np.array([x, p[0], p[1]]) for p in planned.waypoints[1:]] \
        + [T_goal.translation]
    lengths = np.array([np.linalg.norm(b - a) for a, b in zip(positions, positions[1:])])
    fraction = np.concatenate([[0.0], np.cumsum(lengths)]) / lengths.sum()
    psi = pin.log3(T_first.rotation.T @ T_goal.rotation)
    knots = [T_rest] + [pin.SE3(T_first.rotation @ pin.exp3(f * psi), p) for f, p in zip(fraction, positions)]
    T_goal = pin.SE3(T_goal.rotation @ pin.exp3(np.array([0.0, 0.0, fp.probe_roll])), T_goal.translation)
    knots[-1] = T_goal

    timing = cfg.node.timing
    if timing.mode == 'given':
        path_lengths = lengths[:-1]
        share = path_lengths / path_lengths.sum() if timing.path_split == 'length' \
            else np.full(len(path_lengths), 1.0 / len(path_lengths))
        durations = [timing.unfold_s, *(timing.path_s * share), timing.approach_s]
    else:
        durations = [segment_duration(a, b, timing.limits) for a, b in zip(knots, knots[1:])]
    poses, all_durations = list(knots), list(durations)
    if timing.hold_s > 0.0:
        poses.append(T_goal)
        all_durations.append(timing.hold_s)
    trajectory = PoseTrajectory.from_durations(poses, all_durations)
    return Case2Plan(trajectory, planned, tuple(k.translation.copy() for k in knots),
                     tuple(float(d) for d in durations), timing.hold_s, x, T_s, turret,
                     rm.reach(model, data), obstacles, cfg.scenario.force_reference, cfg)


# ---- checks --------------------------------------------------------------------------------------

def _times(plan: Case2Plan, dt: float) -> np.ndarray:
    n = int(math.ceil(plan.duration / dt))
    return np.linspace(plan.trajectory.start_time, plan.trajectory.end_time, n + 1)


def probe_clearance(plan: Case2Plan, dt: float = 0.01) -> tuple[float, float]:
    """The probe tip's closest approach to the obstacles, sampled every ``dt``.

    (smallest distance of the probe tip to any true obstacle surface [m], time it occurs [s]).
    """
    best, when = math.inf, 0.0
    for t in _times(plan, dt):
        yz = plan.sample(t).pose.translation[1:]
        d = min(o.distance(yz) for o in plan.obstacles)
        if d < best:
            best, when = d, float(t)
    return best, when


def reach_margin(plan: Case2Plan, dt: float = 0.01) -> tuple[float, float]:
    """(reach minus the largest turret-to-tip distance [m], time of that distance [s])."""
    worst, when = -math.inf, 0.0
    for t in _times(plan, dt):
        d = float(np.linalg.norm(plan.sample(t).pose.translation - plan.turret))
        if d > worst:
            worst, when = d, float(t)
    return plan.reach - worst, when


def plan_to_json(plan: Case2Plan) -> dict:
    """The plan as JSON-able values (``plan.json``): frame, waypoints, durations, obstacles, grid..."""
    grid = plan.config.node.planner.grid
    traj = plan.trajectory
    clearance, t_clear = probe_clearance(plan)
    margin, t_reach = reach_margin(plan)
    return {
        'frame': 'world',
        'scenario': plan.config.scenario.name,
        'initial_theta_rad': plan.config.scenario.initial_theta,
        'waypoints': [w.tolist() for w in plan.waypoints],
        'durations_s': list(plan.durations),
        'hold_s': plan.hold_s,
        'duration_s': plan.duration,
        'knots': {'times_s': list(traj.times),
                  'positions': [p.translation.tolist() for p in traj.poses],
                  'quaternions_xyzw': [pin.Quaternion(p.rotation).coeffs().tolist() for p in traj.poses]},
        'plane_x': plan.plane_x,
        'sagittal_path': {'raw': [p.tolist() for p in plan.path.raw],
                          'simplified': [p.tolist() for p in plan.path.waypoints],
                          'raw_length_m': polyline_length(plan.path.raw),
                          'simplified_length_m': polyline_length(plan.path.waypoints)},
        'obstacles': [o.as_dict(plan.path.inflation) for o in plan.obstacles],
        'grid': {'origin': list(grid.origin), 'size': list(grid.size), 'resolution': grid.resolution,
                 'connectivity': grid.connectivity, 'shape': list(grid.shape),
                 'blocked_cells': int(plan.path.grid.blocked.sum())},
        'rover_pose': {'position': plan.rover_pose.translation.tolist(),
                       'roll_rad': float(pin.rpy.matrixToRpy(plan.rover_pose.rotation)[0])},
        'checks': {'min_probe_clearance_m': clearance, 'min_probe_clearance_t_s': t_clear,
                   'reach_m': plan.reach, 'reach_margin_m': margin, 'reach_margin_t_s': t_reach},
        'force_reference': {'levels_N': list(plan.force.levels_N),
                            'ramp_start_s': list(plan.force.ramp_start_s),
                            'ramp_duration_s': plan.force.ramp_duration_s},
    }
