"""Which commands a plant step applies (piperack.runtime.schedule)."""
from __future__ import annotations

import pytest

from piperack.runtime.schedule import command_stamp_ns, command_step

PERIOD = 10_000_000


def test_no_delay_applies_the_answer_to_the_same_step():
    assert [command_step(k, 0) for k in range(4)] == [0, 1, 2, 3]


def test_one_period_delay_applies_the_previous_answer_and_the_first_twice():
    assert [command_step(k, 1) for k in range(4)] == [0, 0, 1, 2]
    assert command_stamp_ns(5, 1, PERIOD) == 4 * PERIOD


def test_other_delays_are_refused():
    with pytest.raises(ValueError, match='command_delay_periods'):
        command_step(3, 2)
