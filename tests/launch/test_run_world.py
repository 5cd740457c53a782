"""One world per run: a copy of config/ with a changed rack runs that rack in the plant, from the
run's own URDFs (RUN_DIR/world), and the checkout's urdf/ is left alone."""
from __future__ import annotations

import shutil

import pybullet as p
import pytest
import yaml

from piperack import interface, resources
from piperack.bag.viewer import viewer_stream
from piperack.core.params import load_description
from piperack.launch.feasibility import write_run_world
from piperack.launch.prepare import RunOptions, prepare
from piperack.sim.params import NoiseParams, PlantParams
from piperack.sim.plant import Plant
from piperack.sim.world import INSPECTED_PIPE
from piperack.urdf import rack_urdf, robot_urdf

MOVED = [-1.75, 2.0276]   # the inspected pipe 0.52 m from the support pipe (the paper's: 0.48 m)


@pytest.fixture
def copied_config(tmp_path):
    """config/ copied, its robot.yaml with the inspected pipe moved (no `piperack urdf` run)."""
    copy = tmp_path / 'config'
    shutil.copytree(resources.share_dir() / 'config', copy)
    robot = copy / 'robot.yaml'
    data = yaml.safe_load(robot.read_text())
    data['/**']['ros__parameters']['rack']['inspected']['center'] = MOVED
    robot.write_text(yaml.safe_dump(data))
    return copy


def test_a_copied_config_with_a_changed_rack_runs_that_rack_in_the_plant(copied_config, tmp_path):
    committed = {path: path.read_text() for path in (resources.robot_urdf_path(), resources.rack_urdf_path())}
    scenario = prepare(RunOptions(copied_config / 'case2_inspection.yaml'))
    world = write_run_world(scenario, tmp_path / 'run')
    run = scenario.parameters(interface.PLANT)['run']
    assert run['world_dir'] == str(tmp_path / 'run' / 'world')
    assert scenario.parameters(interface.ARM)['scenario']['description_file'] == str(world.description)
    assert resources.world_files(run['world_dir']) == world
    assert list(load_description(world.description).rack.inspected.center) == MOVED
    with Plant(PlantParams(noise=NoiseParams(theta=0.0)), world=world) as plant:
        w = plant.world
        pipe = p.getLinkState(w.rack, w.rack_link[INSPECTED_PIPE], physicsClientId=w.client)[4]
        assert list(pipe[1:]) == pytest.approx(MOVED, abs=1e-6)   # PyBullet: float32
        assert list(plant.description.rack.inspected.center) == MOVED
        assert plant.model.urdf_path == world.robot_urdf
    # The viewers (recorder, Foxglove) draw the run's rack and robot too, not the package's.
    stream = viewer_stream(world_dir=run['world_dir'])
    assert list(stream.rack.inspected.center) == MOVED and stream.frames.urdf_path == world.robot_urdf
    assert {path: path.read_text() for path in committed} == committed


def test_the_paper_s_world_is_the_committed_urdf_text(tmp_path):
    """The run's URDFs of the committed config are the committed files, byte for byte: a run of the
    paper's rack loads the same models as before (the lockstep summaries do not change)."""
    world = write_run_world(prepare(RunOptions(resources.config_path('case2_inspection.yaml'))), tmp_path)
    assert world.robot_urdf.read_text() == resources.robot_urdf_path().read_text()
    assert world.rack_urdf.read_text() == resources.rack_urdf_path().read_text()
    desc = load_description(world.description)
    assert robot_urdf(desc) == world.robot_urdf.read_text() and rack_urdf(desc.rack) == world.rack_urdf.read_text()
