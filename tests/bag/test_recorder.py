"""BagRecorder in-process: version-9 MCAP bags that rosbags and Foxglove's readers both decode, sim-time
stamps, recorded QoS and message definitions, no overwrite, and checkpoints readable without close()."""
import shutil
from collections import Counter

import pytest
import yaml
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import WriterError

from piperack.bag import synthetic
from piperack.bag.recorder import BagRecorder, qos_profile

RELIABLE = qos_profile(history=1, depth=10, reliability=1, durability=2)
LATCHED = qos_profile(history=1, depth=1, reliability=1, durability=1)


def record(path, messages, close=True, **kw):
    rec = BagRecorder(path, **kw)
    for _, topic, typ, data in messages:
        rec.add_topic(topic, typ, [LATCHED if topic.startswith('/planner') else RELIABLE])
        rec.write(topic, data)
    if close:
        rec.close()
    return rec


@pytest.fixture(scope='module')
def messages():
    return synthetic.serialized(synthetic.synthetic_run(duration_s=2.0))


def test_bag_reads_back_with_rosbags_and_mcap(tmp_path, messages, mcap_counts):
    bag = tmp_path / 'run'
    record(bag, messages)
    published = Counter(topic for _, topic, _, _ in messages)
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    with AnyReader([bag]) as reader:
        decoded = Counter()
        for conn, stamp, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            decoded[conn.topic] += 1
        conns = {c.topic: c for c in reader.connections}
    assert decoded == published
    assert mcap_counts(bag / 'run.mcap') == published
    # message definitions embedded (the MCAP schema carries them), offered QoS recorded
    assert 'float64[] data' in conns['/plant/truth'].msgdef.data
    assert conns['/planner/path'].ext.offered_qos_profiles == [LATCHED]
    assert conns['/clock'].ext.offered_qos_profiles == [RELIABLE]


def test_receive_stamps_are_the_latest_clock(tmp_path, messages):
    bag = tmp_path / 'run'
    record(bag, messages)
    with AnyReader([bag]) as reader:
        stamps = [(c.topic, s) for c, s, _ in reader.messages()]
    expected = {(topic, t) for t, topic, _, _ in messages}
    assert set(stamps) == expected  # the synthetic run publishes each message right after its /clock


def test_refuses_to_overwrite(tmp_path, messages):
    bag = tmp_path / 'run'
    bag.mkdir()
    with pytest.raises(WriterError):
        BagRecorder(bag)


def test_unclosed_bag_is_readable_up_to_its_last_checkpoint(tmp_path, messages, mcap_counts):
    """What a SIGKILL leaves behind: the files as they are between checkpoints."""
    bag = tmp_path / 'run'
    rec = record(bag, messages, close=False)   # 2 s of sim time, checkpoints every 0.5 s
    snapshot = tmp_path / 'snapshot'
    shutil.copytree(bag, snapshot)             # the on-disk state, without the writer's memory
    with AnyReader([snapshot]) as reader:
        last = max(s for _, s, _ in reader.messages())
        n = sum(c.msgcount for c in reader.connections)
    sent_last = max(t for t, _, _, _ in messages)
    assert rec.checkpoints >= 3
    assert sent_last - last <= 500_000_000     # at most one checkpoint period behind
    assert sum(mcap_counts(snapshot / 'run.mcap').values()) == n
    rec.close()
    with AnyReader([bag]) as reader:
        assert sum(c.msgcount for c in reader.connections) == len(messages)


def test_wall_clock_and_custom_data_recorded(tmp_path, messages):
    bag = tmp_path / 'run'
    rec = record(bag, messages[:50], close=False, custom_data={'scenario': 'x'})
    rec.set_custom_data('messages_lost', '0')
    rec.close()
    custom = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']['custom_data']
    assert custom['scenario'] == 'x' and custom['messages_lost'] == '0'
    assert int(custom['wall_end_ns']) >= int(custom['wall_start_ns'])


def test_sequence_gaps_count_skipped_publications():
    from piperack.bag.recorder import SequenceGaps
    gaps = SequenceGaps()
    assert [gaps.observe('/a', n) for n in (5, 6, 9, 10)] == [0, 0, 2, 0]  # first seen at 5: no gap
    assert gaps.observe('/a', 1) == 0 and gaps.observe('/a', 3) == 1       # restarted publisher
    assert gaps.observe('/b', None) == 0
    gaps.forget('/a')
    assert gaps.observe('/a', 20) == 0
    assert gaps.missing == {'/a': 3} and gaps.total == 3
