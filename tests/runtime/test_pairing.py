"""Samples of one control period matched by stamp (piperack.runtime.pairing)."""
from __future__ import annotations

from piperack.runtime.pairing import KEEP_STAMPS, StampedInputs


def test_a_period_is_due_only_when_every_input_has_its_stamp():
    s = StampedInputs(('joints', 'odom'))
    s.put('joints', 10, 'j10')
    assert s.due(-1, oldest_first=True) is None
    s.put('odom', 10, 'o10')
    assert s.due(-1, oldest_first=True) == 10
    assert s.take(10) == {'joints': 'j10', 'odom': 'o10'}
    assert s.due(10, oldest_first=True) is None


def test_interleaved_periods_are_never_mixed_and_none_is_skipped_in_lockstep():
    s = StampedInputs(('joints', 'odom'))
    for name, stamp in (('joints', 10), ('joints', 20), ('odom', 20), ('odom', 10)):
        s.put(name, stamp, f'{name}{stamp}')
    answered = []
    while (t := s.due(answered[-1] if answered else -1, oldest_first=True)) is not None:
        got = s.take(t)
        assert got == {'joints': f'joints{t}', 'odom': f'odom{t}'}
        answered.append(t)
    assert answered == [10, 20]


def test_realtime_skips_to_the_newest_complete_period():
    s = StampedInputs(('joints', 'odom'))
    for stamp in (10, 20, 30):
        s.put('joints', stamp, stamp)
        s.put('odom', stamp, stamp)
    assert s.due(-1, oldest_first=False) == 30
    s.take(30)
    assert s.due(-1, oldest_first=False) is None     # the older periods went with it


def test_the_store_is_bounded_and_already_answered_stamps_are_not_due():
    s = StampedInputs(('joints',))
    for stamp in range(3 * KEEP_STAMPS):
        s.put('joints', stamp, stamp)
    assert len(s.samples['joints']) == KEEP_STAMPS
    assert s.due(3 * KEEP_STAMPS, oldest_first=True) is None
    assert s.latest('joints') == (3 * KEEP_STAMPS - 1, 3 * KEEP_STAMPS - 1)
