"""One world per run, and whether it can be run, decided before any node starts.

:func:`write_run_world`: the run's world (robot and rack) is the scenario's own description
(``scenario.description_file``) with the run's ``--set description.KEY=VALUE`` overrides
(piperack.launch.description): the launcher writes it to RUN_DIR/world with the two URDFs generated
from it (piperack.urdf.write_world) and points the effective scenario at them (``scenario.description_file``
and ``run.world_dir``), so the plant loads the rack and robot the controllers plan for, whatever the
checkout's urdf/ holds (docs/SYSTEM.md).

:func:`check_feasible`: the plan (Algorithm 1, piperack.core.case2) and the whole-arm reference
(piperack.core.arm_reference.plan_posture, from the plant's start configuration) are computed as the
planner and the arm controller will compute them; an infeasible case is an InfeasibleCase (a ConfigError) of one
line (what binds, where, and what would free it), and the reference is left in the run's cache for the arm
controller (piperack.runtime.reference_cache).  Then the wheels must hold the largest pressing force at
the reference's inspection pose (:func:`check_pressing`, piperack.core.pressing_statics: the friction of
the wheel the pressing unloads), else the case is refused the same way.
"""
from __future__ import annotations

from pathlib import Path

from piperack import interface, resources
from piperack.core.arm_reference import ArmReference, ArmReferenceError, Binding
from piperack.core.case2 import INSPECTED, SUPPORT, plan_case2
from piperack.core.config import SHARED_NODE, ConfigError
from piperack.core.model import RobotModel, create_data, load_robot_model
from piperack.core.params import Description
from piperack.core.planner import PlanningError
from piperack.core.pressing_statics import PressingStatics, pressing_statics
from piperack.launch import description
from piperack.launch import scenario as scn
from piperack.nodes import conversions as cv
from piperack.runtime.reference_cache import arm_reference
from piperack.sim.params import initial_arm_position
from piperack.urdf import write_world

WORLD_DIR = 'world'
# robot.yaml key of each arm joint's position limit (piperack.urdf: turret, tilt, modules, wrist)
_LIMIT_KEYS = {1: 'arm.turret_limit', 2: 'arm.tilt_limit'}


def write_run_world(scenario: scn.Scenario, run_dir: Path) -> resources.WorldFiles:
    """RUN_DIR/world from the scenario's description; the effective scenario then names those files."""
    shared = scenario.blocks.setdefault(SHARED_NODE, {})
    source = description.source_of(scenario.path, shared)
    described = shared.setdefault('scenario', {})
    try:
        text, _ = description.described(source, description.overrides_of(scenario.overrides))
        world = write_world(source, run_dir / WORLD_DIR, text)
    except OSError as exc:
        raise ConfigError(f'{scenario.path}: scenario.description_file: cannot read {source}: '
                          f'{exc.strerror}') from None
    described['description_file'] = str(world.description)
    shared.setdefault(scn.RUN_SECTION, {})['world_dir'] = str(world.description.parent)
    return world


class InfeasibleCase(ConfigError):
    """A well-formed case that cannot be run: refused before start, in one line (what binds and what
    would free it).  A ConfigError, so ``piperack run`` / ``piperack plan`` exit with status 2; a sweep
    tells it from a bad configuration (its row is ``refused``)."""


def check_feasible(scenario: scn.Scenario, params_file: Path, world: resources.WorldFiles) -> ArmReference | None:
    """The whole-arm reference of the effective scenario ``params_file`` in ``world``, planned and built
    as the nodes will (and cached in ``world.arm_reference``); ConfigError of one line if the case is
    infeasible.  None without a planner (Case 1: nothing to check)."""
    if interface.PLANNER not in scenario.nodes or interface.ARM not in scenario.nodes:
        return None
    built = scn.validate(scenario)
    arm, plant = built[interface.ARM], built[interface.PLANT]['plant']
    theta = arm['scenario'].initial_theta
    where = f'{scenario.path.name}: infeasible from theta_0 = {theta:.4f} rad'
    model = load_robot_model(world.robot_urdf)
    try:
        plan = plan_case2(params_file, model=model)
    except PlanningError as exc:
        raise InfeasibleCase(f'{where}: {exc}') from None
    trajectory = cv.parse_trajectory(cv.trajectory_msg(plan.samples(), 0))   # as the arm controller gets it
    desc = plan.config.description
    try:
        reference, _ = arm_reference(world.arm_reference, model, desc.robot.rover, desc.rack, trajectory, theta,
                      initial_arm_position(plant, model), arm['arm_reference'], arm['arm_controller'].avoidance)
    except ArmReferenceError as exc:
        raise InfeasibleCase(f'{where}: whole-arm reference: {exc}'
                          f'{what_would_free(exc.binding, desc)}') from None
    check_pressing(model, desc, reference, max(arm['scenario'].force_reference.levels_N, default=0.0),
                   plant.mu, plant.wheel_torque_limit, where)
    return reference


def check_pressing(model: RobotModel, desc: Description, reference: ArmReference, force: float, mu: float,
                   wheel_torque_limit: float, where: str) -> PressingStatics | None:
    """InfeasibleCase when the wheels' friction cannot hold the largest pressing force at the reference's
    inspection pose (piperack.core.pressing_statics: statics, equal wheel torques as the MPC shares them).
    None without a pressing force."""
    if force <= 0.0:
        return None
    statics = pressing_statics(model, create_data(model), desc.robot.rover, desc.rack.support, reference.q[-1],
                               reference.world_position[-1], reference.world_rotation[-1][:, 2], force, mu,
                               wheel_torque_limit)
    wheel = statics.slipping_wheel
    if wheel is None:
        return statics
    k = wheel - 1
    spacing = abs(desc.rack.inspected.center[0] - desc.rack.support.center[0])
    raise InfeasibleCase(
        f'{where}: pressing {force:g} N at the inspection pose: wheel {wheel} would slip: its share of the '
        f'moment, {abs(statics.wheel_torque):.3f} N m ({abs(statics.tangential):.1f} N at the pipe), needs more '
        f'than its friction, mu N = {mu:g} x {statics.normal[k]:.1f} N = {mu * statics.normal[k]:.1f} N '
        f'(utilisation {statics.utilisation[k]:.3f}; statics, the wheel torques shared equally); it may be freed '
        f'by: a lower largest force level (scenario.force_reference.levels_N); or a nearer inspected pipe (now '
        f'{spacing:.3f} m from the support pipe\'s axis); or more wheel-pipe friction (plant.mu)') from None


def what_would_free(binding: tuple[Binding, ...], desc: Description) -> str:
    """Cheap remedies of the constraints that bind the whole-arm reference (empty if none binds)."""
    remedies = []
    n = desc.robot.arm.n_joints
    for joint in sorted({int(b.joint.rsplit('_', 1)[1]) for b in binding if b.kind == 'position'}):
        key = _LIMIT_KEYS.get(joint, 'arm.wrist_limit' if joint == n else 'arm.module_limit')
        remedies.append(f'a wider range of arm_joint_{joint} ({key})')
    if any(b.kind == 'velocity' for b in binding):
        remedies.append('a slower plan (planner_node timing: mode limits, or longer segments)')
    pipes = {b.pair[1] for b in binding if b.kind == 'clearance'}
    if INSPECTED in pipes:
        rack = desc.rack
        spacing = abs(rack.inspected.center[0] - rack.support.center[0])
        gap = spacing - rack.inspected.radius - rack.support.radius
        remedies.append(f'a wider gap between the pipes (now {spacing:.3f} m apart, {gap:.3f} m free)')
    if SUPPORT in pipes:
        remedies.append('another start angle (scenario.initial_theta and plant.initial_theta)')
    return f'; it may be freed by: {"; or ".join(remedies)}' if remedies else ''
