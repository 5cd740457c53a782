"""The committed URDFs equal a fresh generation from config/robot.yaml, and both libraries read them alike."""
import numpy as np
import pinocchio as pin
import pybullet
import pytest

from piperack import resources, urdf
from piperack.core.params import load_description


def test_committed_urdfs_equal_fresh_generation(tmp_path):
    generated = urdf.generate(resources.config_path('robot.yaml'), tmp_path)
    for path in generated:
        committed = resources.urdf_dir() / path.name
        assert committed.read_text() == path.read_text(), (
            f'{committed.name} is stale: run `piperack urdf` and commit the result')


def test_generation_follows_the_config(tmp_path):
    cfg = tmp_path / 'robot.yaml'
    cfg.write_text(resources.config_path('robot.yaml').read_text().replace('n_modules: 18', 'n_modules: 9'))
    robot, _ = urdf.generate(cfg, tmp_path)
    model = pin.buildModelFromUrdf(str(robot))
    assert sum(name.startswith('arm_joint_') for name in model.names) == 12


def test_pybullet_and_pinocchio_agree_on_masses_and_joints():
    model = pin.buildModelFromUrdf(str(resources.robot_urdf_path()))
    client = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(str(resources.robot_urdf_path()), useFixedBase=True, physicsClientId=client)
        n = pybullet.getNumJoints(body, physicsClientId=client)
        masses = [pybullet.getDynamicsInfo(body, i, physicsClientId=client)[0] for i in range(-1, n)]
        movable = {pybullet.getJointInfo(body, i, physicsClientId=client)[1].decode() for i in range(n)
                   if pybullet.getJointInfo(body, i, physicsClientId=client)[2] != pybullet.JOINT_FIXED}
    finally:
        pybullet.disconnect(client)
    assert sum(masses) == pytest.approx(sum(i.mass for i in model.inertias))
    assert movable == set(model.names[1:])
    desc = load_description(resources.config_path('robot.yaml'))
    assert sum(masses) == pytest.approx(11.296, abs=1e-3)
    assert desc.robot.arm.n_joints == 21


def test_wheels_collide_as_spheres_and_pipes_as_capsules():
    text = resources.robot_urdf_path().read_text()
    assert text.count('<sphere radius="0.035"/>') == 4
    assert resources.rack_urdf_path().read_text().count('<capsule') == 2
    assert np.isclose(load_description(resources.config_path('robot.yaml')).rack.support.radius, 0.1368)
