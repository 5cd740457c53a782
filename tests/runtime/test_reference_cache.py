"""The whole-arm reference cache: bit-identical round trip, taken only under the key of its inputs."""
from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin

from piperack import resources
from piperack.core.arm_params import ArmReferenceParams
from piperack.core.arm_reference import ArmReference
from piperack.core.avoidance import AvoidanceParams
from piperack.core.model import load_robot_model
from piperack.core.params import load_description
from piperack.runtime import reference_cache as rc


def fake_reference(seed: int = 0) -> ArmReference:
    """An ArmReference of random values (every field, the numbers with all their bits)."""
    rng = np.random.default_rng(seed)
    values = {}
    for f in dataclasses.fields(ArmReference):
        if f.name == 'rover_pose':
            values[f.name] = pin.SE3.Random()
        elif f.type in ('float', float):
            values[f.name] = float(rng.normal())
        else:
            values[f.name] = rng.normal(size=(4, 3))
    return ArmReference(**values)


@dataclasses.dataclass
class Plan:
    frame: str = 'world'
    t: np.ndarray = dataclasses.field(default_factory=lambda: np.array([0.0, 0.01]))
    position: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((2, 3)))
    rotation: np.ndarray = dataclasses.field(default_factory=lambda: np.tile(np.eye(3), (2, 1, 1)))
    twist: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((2, 6)))
    acceleration: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((2, 6)))

    @property
    def duration(self) -> float:
        return float(self.t[-1])


def test_a_saved_reference_loads_bit_identical_under_its_key_only(tmp_path):
    ref, path = fake_reference(), tmp_path / 'arm_reference.npz'
    rc.save_reference(path, 'k1', ref)
    loaded = rc.load_reference(path, 'k1')
    assert loaded is not None
    for f in dataclasses.fields(ArmReference):
        a, b = getattr(ref, f.name), getattr(loaded, f.name)
        if f.name == 'rover_pose':
            a, b = a.homogeneous, b.homogeneous
        assert np.asarray(a).tobytes() == np.asarray(b).tobytes(), f.name
    assert rc.load_reference(path, 'k2') is None
    assert rc.load_reference(tmp_path / 'none.npz', 'k1') is None
    assert [p.name for p in tmp_path.iterdir()] == ['arm_reference.npz']


def test_the_key_changes_with_every_input():
    desc = load_description(resources.config_path('robot.yaml'))
    base = dict(robot_urdf='<robot/>', rover=desc.robot.rover, rack=desc.rack, plan=Plan(), initial_theta=-0.1745,
                q0=np.zeros(21), params=ArmReferenceParams(), avoidance=AvoidanceParams())
    rack = dataclasses.replace(desc.rack, inspected=dataclasses.replace(desc.rack.inspected, center=(-1.67, 2.0276)))
    changes = dict(robot_urdf='<robot />', rack=rack, initial_theta=0.0, q0=np.full(21, 1e-15),
                   plan=Plan(position=np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1e-12]])),
                   params=ArmReferenceParams(contact_s=1.0), avoidance=AvoidanceParams(d0=0.029),
                   rover=dataclasses.replace(desc.robot.rover, wheel_radius=0.036))
    key = rc.reference_key(**base)
    assert rc.reference_key(**base) == key
    for name, value in changes.items():
        assert rc.reference_key(**{**base, name: value}) != key, name


def test_arm_reference_computes_once_then_loads(tmp_path, monkeypatch):
    monkeypatch.delenv(rc.SHARED_CACHE_ENV, raising=False)
    calls = []

    def posture(*args):
        calls.append(args)
        return fake_reference(len(calls))
    monkeypatch.setattr(rc, 'plan_posture', posture)
    desc = load_description(resources.config_path('robot.yaml'))
    cache = tmp_path / 'arm_reference.npz'
    inputs = (load_robot_model(), desc.robot.rover, desc.rack, Plan(), -0.1745, np.zeros(21), ArmReferenceParams(),
              AvoidanceParams())
    first, cached = rc.arm_reference(cache, *inputs)
    assert not cached and len(calls) == 1
    again, cached = rc.arm_reference(cache, *inputs)
    assert cached and len(calls) == 1 and again.min_pipe_distance == first.min_pipe_distance
    other, cached = rc.arm_reference(cache, *inputs[:5], np.full(21, 0.1), *inputs[6:])
    assert not cached and len(calls) == 2 and other.min_pipe_distance != first.min_pipe_distance
    _, cached = rc.arm_reference(None, *inputs)
    assert not cached and len(calls) == 3



def test_runs_sharing_a_directory_compute_a_reference_once(tmp_path, monkeypatch):
    """A second run (its own cache file) with the same inputs takes the reference from the shared
    directory, bit-identical, and leaves it in its own cache file; other inputs are computed."""
    calls = []

    def posture(*args):
        calls.append(args)
        return fake_reference(len(calls))
    monkeypatch.setattr(rc, 'plan_posture', posture)
    monkeypatch.setenv(rc.SHARED_CACHE_ENV, str(tmp_path / 'shared'))
    desc = load_description(resources.config_path('robot.yaml'))
    inputs = (load_robot_model(), desc.robot.rover, desc.rack, Plan(), -0.1745, np.zeros(21), ArmReferenceParams(),
              AvoidanceParams())
    first, cached = rc.arm_reference(tmp_path / 'run1.npz', *inputs)
    assert not cached and len(calls) == 1
    again, cached = rc.arm_reference(tmp_path / 'run2.npz', *inputs)
    assert cached and len(calls) == 1
    for f in dataclasses.fields(ArmReference):
        a, b = getattr(first, f.name), getattr(again, f.name)
        if f.name == 'rover_pose':
            a, b = a.homogeneous, b.homogeneous
        assert np.asarray(a).tobytes() == np.asarray(b).tobytes(), f.name
    key = rc.reference_key(inputs[0].urdf_path.read_text(), *inputs[1:])
    assert rc.load_reference(tmp_path / 'run2.npz', key) is not None
    assert [p.name for p in (tmp_path / 'shared').iterdir()] == [f'{key}.npz']
    _, cached = rc.arm_reference(None, *inputs[:5], np.full(21, 0.1), *inputs[6:])
    assert not cached and len(calls) == 2
