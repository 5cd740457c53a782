"""`piperack analyze BAG --video`: one frame per 1/fps of the run, at real speed; bad input writes nothing."""
from pathlib import Path

import av
import numpy as np
import pytest
from bag_helpers import copy_without

from piperack.bag.analyze import read_bag
from piperack.bag.video import write_video
from piperack.cli.analyze_cmd import main as analyze_main
from piperack.viz.sagittal import frame_times, sample_index

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / 'bags' / 'samples' / 'case2_excerpt'


def test_the_sample_video_lasts_as_long_as_the_run(tmp_path):
    fps = 10.0   # the frame count follows the duration at any rate; fewer frames keep the test short
    data = read_bag(SAMPLE)
    path = write_video(SAMPLE, tmp_path, fps, data)
    assert path == tmp_path / 'run.mp4' and [p.name for p in tmp_path.iterdir()] == ['run.mp4']
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        frames = [f.to_ndarray(format='rgb24') for f in container.decode(video=0)]
        seconds = container.duration / av.time_base
        assert float(stream.average_rate) == fps
    duration = data.joint_t[-1] - data.joint_t[0]
    assert len(frames) == len(frame_times(data.joint_t[0], data.joint_t[-1], fps)) == int(duration * fps) + 1
    assert abs(seconds - len(frames) / fps) < 1e-6          # played at real speed:
    assert abs(len(frames) / fps - duration) <= 1.0 / fps   # as long as the run, to one frame
    assert frames[0].shape == (540, 960, 3)
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 1.0   # the robot moved


def test_frames_show_the_newest_sample_at_their_time():
    assert list(frame_times(1.0, 1.3, 10.0)) == pytest.approx([1.0, 1.1, 1.2, 1.3])
    assert list(sample_index(np.array([0.0, 0.1, 0.2]), np.array([0.0, 0.05, 0.1, 0.25, -1.0]))) == [0, 0, 1, 2, 0]
    with pytest.raises(ValueError, match='fps must be > 0'):
        frame_times(0.0, 1.0, 0.0)


def test_a_bag_without_joint_states_gives_a_clear_error_and_no_video(tmp_path, capsys):
    bag = copy_without(SAMPLE, tmp_path / 'no_joints', '/joint_states')
    with pytest.raises(ValueError, match='no /joint_states messages: the arm cannot be drawn'):
        write_video(bag, tmp_path / 'out')
    assert not (tmp_path / 'out').exists()
    assert analyze_main([str(bag), '--out', str(tmp_path / 'cli'), '--video']) == 2
    assert 'no /joint_states messages' in capsys.readouterr().err
    assert not list((tmp_path / 'cli').glob('run.*'))
