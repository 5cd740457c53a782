"""The robot's transform tree: every URDF link, placed by Pinocchio as the plant places it."""
import numpy as np
import pytest

from piperack.core.model import WHEEL_JOINTS
from piperack.sim.params import NoiseParams, PlantParams
from piperack.sim.plant import Plant, PlantCommand
from piperack.viz.frames import WORLD_FRAME, RobotFrames, compose, robot_axes

ARM = [f'arm_joint_{i}' for i in range(1, 22)]


@pytest.fixture(scope='module')
def frames() -> RobotFrames:
    return RobotFrames()


def test_one_transform_per_link_in_one_tree(frames):
    transforms = frames.transforms(ARM + list(WHEEL_JOINTS), np.zeros(25), -1.2, 2.2, 0.1)
    assert sorted(t.child for t in transforms) == sorted(frames.links)
    assert len(frames.links) == 33 and 'probe_tip' in frames.links and 'wheel_2_rear_link' in frames.links
    parents = {t.child: t.parent for t in transforms}
    for link in frames.links:  # every link reaches the world frame
        frame, hops = link, 0
        while frame != WORLD_FRAME:
            frame, hops = parents[frame], hops + 1
            assert hops < 40
    for t in transforms:
        assert abs(np.linalg.norm(t.rotation) - 1.0) < 1e-12


def test_rover_body_is_the_odometry_pose(frames):
    pose = compose(frames.transforms(ARM + list(WHEEL_JOINTS), np.zeros(25), -1.2, 2.2, 0.3), 'rover_body')
    assert np.allclose(pose.translation, [0.0, -1.2, 2.2], atol=1e-12)
    assert np.allclose(pose.rotation[1:, 1:], [[np.cos(0.3), -np.sin(0.3)], [np.sin(0.3), np.cos(0.3)]])


def test_probe_tip_matches_the_plant(frames):
    """Joint states and odometry of the PyBullet plant, composed from the world: its probe tip."""
    with Plant(PlantParams(noise=NoiseParams(theta=0.0))) as plant:
        plant.reset()
        rng = np.random.default_rng(3)
        for _ in range(20):
            m = plant.step(PlantCommand(0.2, -0.1, rng.normal(0.0, 2.0, 21)))
    positions = np.concatenate([m.arm_position, m.wheel_position])
    order = np.random.default_rng(1).permutation(25)  # the names' order is the message's, not the URDF's
    names = [(ARM + list(WHEEL_JOINTS))[i] for i in order]
    tip = compose(frames.transforms(names, positions[order], *m.rover_pose), 'probe_tip')
    assert np.abs(tip.translation - m.truth.ee_position).max() < 1e-6
    assert np.abs(tip.rotation - m.truth.ee_rotation).max() < 1e-6


@pytest.mark.parametrize('names, message', [
    (ARM[:-1] + list(WHEEL_JOINTS), r"lacks URDF joints \['arm_joint_21'\]"),
    (ARM + list(WHEEL_JOINTS) + ['gripper'], r"names joints the URDF does not have: \['gripper'\]"),
    (ARM + list(WHEEL_JOINTS[:3]) + ['arm_joint_1'], 'repeats a joint name'),
])
def test_joint_names_that_do_not_match_the_urdf_are_refused(frames, names, message):
    with pytest.raises(ValueError, match=message):
        frames.transforms(names, np.zeros(len(names)), 0.0, 0.0, 0.0)


def test_not_the_piperack_robot(tmp_path):
    urdf = tmp_path / 'arm.urdf'
    urdf.write_text('<robot name="a"><link name="base"/><link name="l1"/><joint name="j1" type="revolute">'
                    '<parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>'
                    '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>')
    with pytest.raises(ValueError, match='no rover joint'):
        RobotFrames(urdf)


def test_compose_names_a_missing_frame(frames):
    with pytest.raises(KeyError, match='gripper'):
        compose(frames.transforms(ARM + list(WHEEL_JOINTS), np.zeros(25), 0.0, 0.0, 0.0), 'gripper')


def test_every_link_composes_to_pinocchios_forward_kinematics(frames):
    """The per-joint poses (origin, then the joint's motion) against the whole robot's FK, every link."""
    rng = np.random.default_rng(4)
    names = ARM + list(WHEEL_JOINTS)
    for _ in range(5):
        positions, (y, z, roll) = rng.uniform(-3.0, 3.0, 25), rng.uniform(-3.0, 3.0, 3)
        transforms = frames.transforms(names, positions, y, z, roll)
        placed = frames.placements(frames.configuration(names, positions, y, z, roll))
        for link in frames.links:
            assert np.abs(compose(transforms, link).homogeneous - placed[link].homogeneous).max() < 1e-12, link


def test_a_joint_read_otherwise_than_pinocchio_reads_it_is_refused(tmp_path, frames):
    """The axes come from the URDF text, the origins from Pinocchio: a disagreement is an error."""
    urdf = tmp_path / 'robot.urdf'
    urdf.write_text(frames.urdf_path.read_text())
    r = RobotFrames(urdf)
    r.urdf_text = r.urdf_text.replace('<axis xyz="0 1 0"/>', '<axis xyz="1 0 0"/>', 1)
    with pytest.raises(ValueError, match='does not follow its joint'):
        r._setup_poses(robot_axes(r.urdf_text))
