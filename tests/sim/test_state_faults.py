"""The plant's state-fault hook (the fault suite's injector): which steps' measurements go out."""
import pytest

from piperack.sim.state_faults import StateFaults, first_step, outgoing

TS = 0.01


def test_inactive_or_before_the_start_sends_the_current_step():
    assert all(outgoing(StateFaults(), TS, k) == (k,) for k in range(50))
    f = StateFaults(start=0.3, drop_probability=1.0)
    assert first_step(f, TS) == 30
    assert outgoing(f, TS, 29) == (29,) and outgoing(f, TS, 30) == ()
    assert first_step(StateFaults(drop_probability=1.0), TS) == 1     # never step 0 (the handshake)


def test_from_the_end_on_the_current_step_goes_out_again():
    f = StateFaults(start=0.3, end=0.45, drop_probability=1.0)
    assert [outgoing(f, TS, k) for k in (29, 30, 44, 45, 46)] == [(29,), (), (), (45,), (46,)]


def test_drop_rate_matches_the_probability_and_depends_only_on_seed_and_step():
    f = StateFaults(drop_probability=0.2, seed=4)
    sent = [outgoing(f, TS, k) for k in range(1, 5001)]
    assert sum(s == () for s in sent) / len(sent) == pytest.approx(0.2, abs=0.02)
    assert [outgoing(f, TS, k) for k in range(1, 5001)] == sent                 # no hidden state
    assert [outgoing(StateFaults(drop_probability=0.2, seed=5), TS, k) for k in range(1, 5001)] != sent


def test_delay_and_reorder():
    assert outgoing(StateFaults(delay_steps=8), TS, 20) == (12,)
    assert outgoing(StateFaults(delay_steps=8), TS, 5) == ()                     # nothing that old yet
    assert outgoing(StateFaults(reorder_probability=1.0), TS, 20) == (20, 19)   # an older one after it


@pytest.mark.parametrize('bad', [dict(drop_probability=1.5), dict(reorder_probability=-0.1),
                                 dict(delay_steps=-1), dict(start=-1.0), dict(start=0.5, end=0.5)])
def test_invalid_values_are_refused(bad):
    with pytest.raises(ValueError, match=list(bad)[-1]):
        StateFaults(**bad).validate()
