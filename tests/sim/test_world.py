"""World construction and contact classification (docs/PLANT.md "World")."""
from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from piperack.sim import world as sim_world
from piperack.sim.params import FallParams, NoiseParams, PlantParams
from piperack.sim.plant import BODY_CONTACT, WHEEL_OFF, Plant, PlantCommand

QUIET = NoiseParams(theta=0.0)


def test_contact_and_joint_settings_are_applied():
    prm = PlantParams(mu=0.7, arm_mu=0.2)
    w = sim_world.build_world(prm)
    try:
        kw = dict(physicsClientId=w.client)
        for j in w.wheel_links:
            info = p.getDynamicsInfo(w.robot, j, **kw)
            assert info[1] == pytest.approx(0.7)            # lateral friction (x pipe 1.0 = mu)
            assert info[5:8] == (0.0, 0.0, 0.0)              # restitution, rolling, spinning friction
        assert p.getDynamicsInfo(w.robot, w.probe_link, **kw)[1] == pytest.approx(0.2)
        for j in w.rack_link.values():
            assert p.getDynamicsInfo(w.rack, j, **kw)[1] == 1.0
        assert set(w.rack_link) == {sim_world.SUPPORT_PIPE, sim_world.INSPECTED_PIPE}
        # The URDF's inertia, not one PyBullet derives from the collision shape.
        assert p.getDynamicsInfo(w.robot, w.link['rover_body'], **kw)[2] == pytest.approx((0.108,) * 3)
        assert len(w.arm_joints) == 21 and len(w.gears) == 2
    finally:
        sim_world.disconnect(w)


def test_gear_couples_front_and_rear_wheels(robot_model):
    """Only the front wheel carries load; the geared rear wheel must still turn with it."""
    with Plant(PlantParams(noise=QUIET), model=robot_model) as plant:
        for _ in range(20):
            m = plant.step(PlantCommand(0.3, -0.2, np.zeros(21)))
    v = m.wheel_velocity
    assert abs(v[0]) > 0.1 and abs(v[2]) > 0.1
    assert v[1] == pytest.approx(v[0], abs=1e-3) and v[3] == pytest.approx(v[2], abs=1e-3)


def test_a_lifted_wheel_ends_the_episode(robot_model):
    prm = PlantParams(noise=QUIET, fall=FallParams(theta_limit=3.0, wheel_off_time=0.05))
    with Plant(prm, model=robot_model) as plant:
        m = plant.measure()
        while not m.done and m.t < 2.0:
            m = plant.step(PlantCommand.zero(21))
        off = [not w.in_contact for w in m.truth.wheels]
    assert m.reason in WHEEL_OFF and off[WHEEL_OFF.index(m.reason)]


def test_rover_body_on_a_pipe_is_a_fall(robot_model):
    # One 1 ms step from a pose with the body 1 mm into the pipe top (wheels and bogies deep inside).
    with Plant(PlantParams(noise=QUIET, control_period=0.001), model=robot_model) as plant:
        y, z = plant.description.rack.support.center
        top = z + plant.description.rack.support.radius + 0.5 * plant.description.robot.rover.body_size[2]
        sim_world.place(plant.world, np.array([y, top - 1e-3, 0.0]), np.zeros(4),
                        np.asarray(plant.params.initial_arm_configuration))
        m = plant.step(PlantCommand.zero(21))
    assert m.truth.body_contacts and m.reason == BODY_CONTACT
