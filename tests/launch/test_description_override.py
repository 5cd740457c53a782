"""``--set description.KEY=VALUE``: a run's rack (or robot) differs from robot.yaml's in its own world
(RUN_DIR/world), checked strictly before anything is written; the checkout's config/ and urdf/ untouched."""
from __future__ import annotations

import pytest

from piperack import resources
from piperack.cli import main as cli
from piperack.core.config import ConfigError
from piperack.core.params import load_description
from piperack.launch import scenario as scn
from piperack.launch.feasibility import write_run_world
from piperack.launch.prepare import RunOptions, prepare
from piperack.urdf import rack_urdf

CASE2 = resources.config_path('case2_inspection.yaml')


def committed() -> dict:
    paths = (resources.config_path('robot.yaml'), resources.robot_urdf_path(), resources.rack_urdf_path())
    return {path: path.read_text() for path in paths}


def world_of(tmp_path, *sets: str):
    scenario = prepare(RunOptions(CASE2, overrides=list(sets)))
    return scenario, write_run_world(scenario, tmp_path / 'run')


def test_the_overrides_are_the_run_s_world_and_nothing_else(tmp_path):
    before = committed()
    scenario, world = world_of(tmp_path, 'description.rack.inspected.spacing=0.56',
                               'description.rack.inspected.height_offset=-0.05',
                               'description.rack.inspected.radius=0.11', 'description.rack.support.radius=0.15')
    rack = load_description(world.description).rack
    assert rack.support.center == pytest.approx((-1.23, 2.0276)) and rack.support.radius == 0.15
    assert rack.inspected.center == pytest.approx((-1.23 - 0.56, 2.0276 - 0.05)) and rack.inspected.radius == 0.11
    assert world.rack_urdf.read_text() == rack_urdf(rack)
    assert scenario.overrides['description.rack.support.radius'] == 0.15
    assert committed() == before
    # The absolute centre, as robot.yaml writes it; the last value of a key wins.
    _, world = world_of(tmp_path / 'b', 'description.rack.inspected.center=[-1.8, 2.0]',
                        'description.rack.inspected.center=[-1.75, 2.0276]')
    assert list(load_description(world.description).rack.inspected.center) == [-1.75, 2.0276]


def test_an_unknown_description_key_is_one_line_with_a_suggestion():
    base = scn.load_scenario(CASE2)
    with pytest.raises(ConfigError) as caught:
        scn.apply_overrides(base, ['description.rack.inspectd.radius=0.1'])
    message = str(caught.value)
    assert message.startswith('--set description.rack.inspectd.radius: unknown key of the robot and rack description')
    assert 'did you mean description.rack.inspected.radius' in message and '\n' not in message
    assert 'description.rack.inspected.spacing' in scn.known_keys(base)


@pytest.mark.parametrize('sets, words', [
    (['description.rack.inspected.radius=-0.1'], 'rack.inspected: pipe radius and length must be > 0'),
    (['description.rack.support.radius=wide'], 'rack.support.radius: expected a number'),
    (['description.rack.inspected.spacing=0.25'], 'the pipes overlap'),
    (['description.rack.inspected.center=[-1.7, 2.0]', 'description.rack.inspected.spacing=0.5'], 'set one'),
    (['description.robot.arm.n_modules=0'], 'robot.arm'),
])
def test_a_bad_value_is_refused_before_anything_is_written(tmp_path, sets, words):
    with pytest.raises(ConfigError, match=words) as caught:
        prepare(RunOptions(CASE2, overrides=sets, run_dir=tmp_path / 'run'))
    assert '\n' not in str(caught.value) and not (tmp_path / 'run').exists()


def test_piperack_run_refuses_a_bad_description_key_in_one_line(tmp_path, capsys):
    code = cli.main(['run', str(CASE2), '--run-dir', str(tmp_path / 'run'), '--quiet',
                     '--set', 'description.rack.suport.radius=0.1'])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    assert 'description.rack.suport.radius: unknown key' in err and 'description.rack.support.radius' in err
    assert not (tmp_path / 'run').exists()
