"""Generate the robot and pipe-rack URDFs from ``config/robot.yaml``.

One URDF is the single source of truth for Pinocchio and PyBullet.  Tree of ``piperack.urdf``::

    rack_anchor ─rover_y (prismatic, y)─ rover_y_link ─rover_z (prismatic, z)─ rover_z_link
      ─rover_roll (revolute, x)─ rover_body = S
          ├─ bogie_1, bogie_2, base_plate (fixed)
          ├─ wheel_{1,2}_{front,rear} (continuous, x)   side 1 = +y of S, side 2 = -y of S
          └─ arm_joint_1 (z, turret) ─ arm_joint_2 (x, tilt) ─ arm_joint_3..20 (z, modules)
               ─ arm_joint_21 (y, probe wrist) ─ probe_tip (fixed; z axis = probing direction)

The planar joints' origins are the identity, so with rover_y = rover_z = rover_roll = 0 the frame S
coincides with the anchor frame; the plant places the anchor at the world origin (W) and sets the
rover joints to stand it on the support pipe.  Wheels collide as spheres of the wheel radius: a single
contact point on the pipe (stable, unlike a cylinder-cylinder line contact) with the same rolling
geometry in the sagittal plane.
"""
from __future__ import annotations

import argparse
import math
import sys
from html import escape  # XML-safe (&, <, >, quotes); xml.sax.saxutils would import urllib and http
from pathlib import Path

from piperack import resources
from piperack.core.config import check_output_dir
from piperack.core.params import ArmParams, Description, RackParams, RoverParams, load_description

ROVER_JOINTS = ('rover_y', 'rover_z', 'rover_roll')
WHEEL_SIDES = (1, 2)
WHEEL_POSITIONS = ('front', 'rear')
PROBE_TIP_FRAME = 'probe_tip'
ROVER_FRAME = 'rover_body'
TINY_MASS = 1.0e-4
TINY_INERTIA = 1.0e-8


def arm_joint_names(n_joints: int) -> list[str]:
    return [f'arm_joint_{i}' for i in range(1, n_joints + 1)]


def _f(x: float) -> str:
    return f'{x:.10g}'


def _vec(v) -> str:
    return ' '.join(_f(x) for x in v)


def _inertial(mass: float, inertia: float, xyz=(0.0, 0.0, 0.0)) -> str:
    i = _f(inertia)
    return (f'    <inertial>\n      <origin xyz="{_vec(xyz)}" rpy="0 0 0"/>\n'
            f'      <mass value="{_f(mass)}"/>\n'
            f'      <inertia ixx="{i}" ixy="0" ixz="0" iyy="{i}" iyz="0" izz="{i}"/>\n'
            f'    </inertial>\n')


def _geometry(kind: str, xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0), **dims) -> str:
    attrs = ' '.join(f'{k}="{_vec(v) if isinstance(v, (tuple, list)) else _f(v)}"'
                     for k, v in dims.items())
    return (f'      <origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>\n'
            f'      <geometry><{kind} {attrs}/></geometry>\n')


def _link(name: str, inertial: str, visual: str = '', collision: str = '', material: str = '') -> str:
    out = f'  <link name="{escape(name)}">\n{inertial}'
    if visual:
        mat = f'      <material name="{material}"/>\n' if material else ''
        out += f'    <visual>\n{visual}{mat}    </visual>\n'
    if collision:
        out += f'    <collision>\n{collision}    </collision>\n'
    return out + '  </link>\n'


def _joint(name: str, kind: str, parent: str, child: str, xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0),
           axis=None, limit: tuple[float, float, float, float] | None = None,
           friction: float | None = None) -> str:
    out = (f'  <joint name="{escape(name)}" type="{kind}">\n'
           f'    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
           f'    <origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>\n')
    if axis is not None:
        out += f'    <axis xyz="{_vec(axis)}"/>\n'
    if limit is not None:
        lo, hi, effort, velocity = limit
        out += f'    <limit lower="{_f(lo)}" upper="{_f(hi)}" effort="{_f(effort)}" velocity="{_f(velocity)}"/>\n'
    if friction is not None:
        out += f'    <dynamics damping="0" friction="{_f(friction)}"/>\n'
    return out + '  </joint>\n'


def _rover(r: RoverParams) -> str:
    tiny = _inertial(TINY_MASS, TINY_INERTIA)
    out = _link('rack_anchor', _inertial(0.0, 0.0))
    out += _joint('rover_y', 'prismatic', 'rack_anchor', 'rover_y_link', axis=(0, 1, 0),
                  limit=(-10.0, 10.0, 0.0, 10.0))
    out += _link('rover_y_link', tiny)
    out += _joint('rover_z', 'prismatic', 'rover_y_link', 'rover_z_link', axis=(0, 0, 1),
                  limit=(-10.0, 10.0, 0.0, 10.0))
    out += _link('rover_z_link', tiny)
    out += _joint('rover_roll', 'revolute', 'rover_z_link', ROVER_FRAME, axis=(1, 0, 0),
                  limit=(-math.pi, math.pi, 0.0, 20.0))
    out += _link(ROVER_FRAME, _inertial(r.body_mass, r.body_inertia),
                 _geometry('box', size=r.body_size), _geometry('box', size=r.body_size), 'body')
    for k, x in enumerate(r.bogie_x, start=1):
        out += _joint(f'bogie_{k}_mount', 'fixed', ROVER_FRAME, f'bogie_{k}', xyz=(x, 0.0, r.bogie_z))
        out += _link(f'bogie_{k}', _inertial(r.bogie_mass, r.bogie_inertia),
                     _geometry('box', size=(0.08, 0.2, 0.03)), material='bogie')
    out += _joint('base_plate_mount', 'fixed', ROVER_FRAME, 'base_plate')
    out += _link('base_plate', _inertial(r.plate_mass, r.plate_inertia))
    for side, y in zip(WHEEL_SIDES, (r.wheel_y, -r.wheel_y)):
        for pos, x in zip(WHEEL_POSITIONS, r.wheel_x):
            name = f'wheel_{side}_{pos}'
            out += _joint(name, 'continuous', ROVER_FRAME, f'{name}_link', xyz=(x, y, r.wheel_z),
                          axis=(1, 0, 0), limit=(0.0, 0.0, r.wheel_torque_limit, r.wheel_velocity_limit))
            out += _link(f'{name}_link', _inertial(r.wheel_mass, r.wheel_inertia),
                         _geometry('cylinder', rpy=(0.0, math.pi / 2, 0.0), radius=r.wheel_radius,
                                   length=r.wheel_width),
                         _geometry('sphere', radius=r.wheel_radius), 'wheel')
    return out


def _arm(a: ArmParams) -> str:
    names = arm_joint_names(a.n_joints)
    effort, vel, fr = a.effort_limit, a.velocity_limit, a.joint_friction
    cube = (a.module_size,) * 3
    # Revolute rather than continuous: Pinocchio models a continuous joint with (cos, sin), nq != nv.
    out = _joint(names[0], 'revolute', ROVER_FRAME, 'arm_link_1', xyz=a.turret_position, axis=(0, 0, 1),
                 limit=(-a.turret_limit, a.turret_limit, effort, vel), friction=fr)
    out += _link('arm_link_1', _inertial(a.turret_mass, a.turret_inertia),
                 _geometry('cylinder', radius=0.02, length=0.02), material='arm')
    out += _joint(names[1], 'revolute', 'arm_link_1', 'arm_link_2', axis=(1, 0, 0),
                  limit=(-a.tilt_limit, a.tilt_limit, effort, vel), friction=fr)
    mid = tuple(0.5 * c for c in a.first_module_offset)
    tilt_box = (abs(a.first_module_offset[0]), 0.03, 0.03)
    out += _link('arm_link_2', _inertial(a.tilt_mass, a.tilt_inertia, mid),
                 _geometry('box', xyz=mid, size=tilt_box), _geometry('box', xyz=mid, size=tilt_box), 'arm')
    parent, offset = 'arm_link_2', a.first_module_offset
    for k in range(a.n_modules):
        j = k + 3
        link = f'arm_link_{j}'
        out += _joint(names[j - 1], 'revolute', parent, link, xyz=offset, axis=(0, 0, 1),
                      limit=(-a.module_limit, a.module_limit, effort, vel), friction=fr)
        nxt = (-a.module_pitch, 0.0, 0.0) if k < a.n_modules - 1 else a.probe_offset
        com = tuple(0.5 * c for c in nxt)
        out += _link(link, _inertial(a.module_mass, a.module_inertia, com),
                     _geometry('box', xyz=com, size=cube), _geometry('box', xyz=com, size=cube), 'arm')
        parent, offset = link, nxt
    probe = f'arm_link_{a.n_joints}'
    out += _joint(names[-1], 'revolute', parent, probe, xyz=offset, axis=(0, 1, 0),
                  limit=(-a.wrist_limit, a.wrist_limit, effort, vel), friction=fr)
    half = (-0.5 * a.probe_length, 0.0, 0.0)
    cyl = dict(xyz=half, rpy=(0.0, math.pi / 2, 0.0), radius=a.probe_radius, length=a.probe_length)
    out += _link(probe, _inertial(a.probe_mass, a.probe_inertia, half),
                 _geometry('cylinder', **cyl), _geometry('cylinder', **cyl), 'probe')
    # The tip frame's z axis points out of the probe (along -x of S at home): the probing direction.
    out += _joint('probe_tip_mount', 'fixed', probe, PROBE_TIP_FRAME, xyz=(-a.probe_length, 0.0, 0.0),
                  rpy=(0.0, -math.pi / 2, 0.0))
    out += _link(PROBE_TIP_FRAME, _inertial(0.0, 0.0))
    return out


_MATERIALS = ('  <material name="body"><color rgba="0.3 0.3 0.35 1"/></material>\n'
              '  <material name="bogie"><color rgba="0.5 0.5 0.5 1"/></material>\n'
              '  <material name="wheel"><color rgba="0.1 0.1 0.1 1"/></material>\n'
              '  <material name="arm"><color rgba="0.9 0.6 0.1 1"/></material>\n'
              '  <material name="probe"><color rgba="0.1 0.6 0.9 1"/></material>\n')

_HEADER = '<?xml version="1.0"?>\n<!-- Generated by `piperack urdf` from config/robot.yaml: do not edit. -->\n'


def robot_urdf(desc: Description) -> str:
    """URDF text of the rover with its arm (see the module docstring for the tree)."""
    return (_HEADER + '<robot name="piperack">\n' + _MATERIALS + _rover(desc.robot.rover)
            + _arm(desc.robot.arm) + '</robot>\n')


def rack_urdf(rack: RackParams) -> str:
    """URDF text of the pipe rack: a static base with the two pipes (capsules along world x)."""
    out = _HEADER + '<robot name="pipe_rack">\n  <material name="pipe"><color rgba="0.6 0.6 0.65 1"/></material>\n'
    out += _link('rack_base', _inertial(0.0, 0.0))
    for name, pipe in (('support_pipe', rack.support), ('inspected_pipe', rack.inspected)):
        geo = dict(rpy=(0.0, math.pi / 2, 0.0), radius=pipe.radius, length=pipe.length)
        out += _joint(f'{name}_mount', 'fixed', 'rack_base', name, xyz=(0.0, *pipe.center))
        # PyBullet reads <capsule>; a long capsule gives smooth contact with the wheel spheres.
        out += _link(name, _inertial(0.0, 0.0), _geometry('cylinder', **geo), _geometry('capsule', **geo),
                     'pipe')
    return out + '</robot>\n'


def generate(config_path: Path, out_dir: Path) -> list[Path]:
    """Write ``piperack.urdf`` and ``pipe_rack.urdf`` into ``out_dir``; return their paths."""
    desc = load_description(config_path)
    out_dir.mkdir(parents=True, exist_ok=True)
    robot, rack = out_dir / resources.ROBOT_URDF_FILE, out_dir / resources.RACK_URDF_FILE
    robot.write_text(robot_urdf(desc))
    rack.write_text(rack_urdf(desc.rack))
    return [robot, rack]


def write_world(description: Path, world_dir: Path, text: str | None = None) -> resources.WorldFiles:
    """The world of a run in ``world_dir``: a copy of the ``description`` file (robot and rack), or
    ``text`` in its place (the description with a run's overrides), and the two URDFs generated from
    that copy, so every node of the run reads one world (docs/SYSTEM.md)."""
    world_dir.mkdir(parents=True, exist_ok=True)
    files = resources.world_files(world_dir)
    files.description.write_text(Path(description).read_text() if text is None else text)
    generate(files.description, world_dir)
    return files


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='piperack urdf', description=__doc__.splitlines()[0])
    parser.add_argument('--config', type=Path, default=resources.config_path('robot.yaml'))
    parser.add_argument('--out', type=Path, default=resources.urdf_dir())
    args = parser.parse_args(argv)
    for path in generate(args.config, check_output_dir(args.out, '--out')):
        print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
