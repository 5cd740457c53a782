"""`piperack bag augment`: an old bag gains the viewer's topics in a new bag; bad input writes nothing."""
import hashlib
from collections import Counter
from pathlib import Path

import pytest
from bag_helpers import copy_without, decode_all_mcap

from piperack.bag.viewer import augment
from piperack.cli.bag_cmd import main as bag_main
from piperack.cli.main import main as piperack
from piperack.resources import robot_urdf_path

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / 'bags' / 'samples' / 'case2_excerpt'
VIEWER = {'/robot_description', '/tf_static', '/tf', '/rack/markers', '/rack/probe_force'}


def digest(bag: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(bag.iterdir())}


def test_augment_adds_the_viewer_topics_and_leaves_the_input(tmp_path):
    before = digest(SAMPLE)
    out = tmp_path / 'viz'
    assert bag_main(['augment', str(SAMPLE), '--out', str(out)]) == 0
    assert digest(SAMPLE) == before
    original, augmented = decode_all_mcap(SAMPLE / 'case2_excerpt.mcap'), decode_all_mcap(out / 'viz.mcap')
    assert augmented - Counter({t: augmented[t] for t in VIEWER}) == original
    assert augmented['/tf'] == original['/joint_states'] > 0
    assert augmented['/rack/probe_force'] == original['/probe/wrench'] > 0
    # The pipes at the start, the pipes and the path again when the path comes (latched, as the two above).
    assert augmented['/rack/markers'] == 1 + original['/planner/path']
    assert augmented['/robot_description'] == augmented['/tf_static'] == 1
    assert [p.name for p in tmp_path.iterdir()] == ['viz']  # no staging left behind


def test_augment_refuses_bad_input_and_writes_nothing(tmp_path, capsys):
    no_joints = copy_without(SAMPLE, tmp_path / 'no_joints', '/joint_states')
    with pytest.raises(ValueError, match='no /joint_states messages'):
        augment(no_joints, tmp_path / 'out1')
    renamed = tmp_path / 'renamed.urdf'
    renamed.write_text(robot_urdf_path().read_text().replace('"arm_joint_21"', '"probe_wrist"'))
    with pytest.raises(ValueError, match=r"do not match the URDF renamed.urdf: names joints the URDF does not "
                                         r"have: \['arm_joint_21'\]; lacks URDF joints \['probe_wrist'\]"):
        augment(SAMPLE, tmp_path / 'out2', renamed)
    assert bag_main(['augment', str(SAMPLE), '--out', str(tmp_path / 'no_joints')]) == 2
    assert 'exists' in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ['no_joints', 'renamed.urdf']
    done = tmp_path / 'done'
    augment(SAMPLE, done)
    with pytest.raises(ValueError, match=r"already has \['/rack/markers', '/rack/probe_force', '/robot_description', "):
        augment(done, tmp_path / 'again')
    assert piperack(['bag', 'augment', str(tmp_path / 'nothing')]) == 2   # refused by the command line
    assert f'piperack bag: {tmp_path / "nothing"}: no such directory' in capsys.readouterr().err


def test_a_viewer_opening_the_bag_at_any_time_gets_the_pipes_and_the_path(tmp_path):
    """The scene is latched: transient-local in the bag, and its newest message before any instant holds
    the pipes (and the path once planned); the force arrow comes with every wrench."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    out = tmp_path / 'viz'
    augment(SAMPLE, out)
    scenes, arrows, path_at = [], [], None
    with (out / 'viz.mcap').open('rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        qos = {c.topic: c.metadata['offered_qos_profiles'] for c in reader.get_summary().channels.values()}
        for _, channel, message, decoded in reader.iter_decoded_messages(
                topics=['/rack/markers', '/rack/probe_force', '/planner/path']):
            if channel.topic == '/rack/markers':
                scenes.append((message.log_time, {m.ns for m in decoded.markers}))
            elif channel.topic == '/rack/probe_force':
                arrows.append((message.log_time, decoded.ns))
            else:
                path_at = message.log_time
    assert 'durability: transient_local' in qos['/rack/markers']
    assert 'durability: volatile' in qos['/rack/probe_force']
    assert scenes[0] == (0, {'pipes'}) and scenes[-1][1] == {'pipes', 'planned_path'}
    assert path_at is not None and scenes[-1][0] == path_at
    assert len(arrows) > 50 and {ns for _, ns in arrows} == {'probe_force'}
    for t, _ in arrows:
        newest = [ns for at, ns in scenes if at <= t][-1]
        assert newest == ({'pipes', 'planned_path'} if t >= path_at else {'pipes'})
