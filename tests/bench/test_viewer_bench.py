"""viewer_bench's in-process child runs through the API the trees share (no figure asserted: timings)."""
from piperack import resources
from piperack.bench import viewer_bench


def test_recorder_child_feeds_every_step():
    got = viewer_bench.recorder_cost(resources.share_dir(), 0.5, 1)
    assert got['steps'] == 50
    assert len(got['recorder_ms_per_step']) == len(got['stream_ms_per_step']) == 1
