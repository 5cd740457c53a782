"""`piperack analyze BAG --png DIR`, what `make figures` runs on a full Case-2 run to draw the README's
pictures (docs/img): here on the committed sample bag, which has the same topics in 8 s."""
from pathlib import Path

import numpy as np
import pytest
from bag_helpers import copy_without
from PIL import Image

from piperack.bag.analyze import ARM, read_bag
from piperack.bag.video import pressing_time
from piperack.cli.analyze_cmd import FORCE, PNGS, PRESSING
from piperack.cli.analyze_cmd import main as analyze_main

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / 'bags' / 'samples' / 'case2_excerpt'


def test_png_writes_the_pressing_frame_and_fig9(tmp_path, capsys):
    png = tmp_path / 'img'
    assert analyze_main([str(SAMPLE), '--out', str(tmp_path / 'analysis'), '--png', str(png)]) == 0
    assert sorted(p.name for p in png.iterdir()) == sorted(PNGS)
    with Image.open(png / PRESSING) as frame, Image.open(png / FORCE) as force:
        assert frame.format == force.format == 'PNG'
        assert frame.size == (960, 540) and force.size == (720, 360)   # a video frame; Fig. 9 at 90 dpi
        pixels = np.asarray(frame.convert('RGB')).astype(int)
    assert pixels.std() > 10.0   # drawn, not blank
    assert sum((png / name).stat().st_size for name in PNGS) < 300_000
    out = capsys.readouterr().out
    assert f'png: {png / PRESSING}' in out and f'png: {png / FORCE}' in out
    assert (tmp_path / 'analysis' / 'report.md').is_file()   # the analysis as without --png


def test_the_frame_is_in_the_middle_of_the_last_stretch_at_the_highest_desired_force():
    data = read_bag(SAMPLE)
    arm = data.series[ARM]
    t = pressing_time(data, SAMPLE)
    top = arm['t'][arm['f_des_N'] >= arm['f_des_N'].max() - 1e-6]
    assert top[0] < t < top[-1]
    assert t == pytest.approx(0.5 * (top[0] + top[-1]))   # the sample's 9 N plateau is one stretch


def test_a_bag_that_cannot_be_drawn_writes_nothing(tmp_path, capsys):
    bag = copy_without(SAMPLE, tmp_path / 'no_joints', '/joint_states')
    out, png = tmp_path / 'analysis', tmp_path / 'img'
    assert analyze_main([str(bag), '--out', str(out), '--png', str(png)]) == 2
    assert 'no /joint_states messages' in capsys.readouterr().err
    assert not out.exists() and not png.exists()


def test_a_run_without_a_force_reference_has_no_pressing_frame(tmp_path):
    bag = copy_without(SAMPLE, tmp_path / 'no_arm', '/arm/status')
    with pytest.raises(ValueError, match='the probe never presses'):
        pressing_time(read_bag(bag), bag)
