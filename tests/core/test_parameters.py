"""piperack.core.parameters: which parameters are live, the checks of a value, scheduled changes."""
from __future__ import annotations

import math

import pytest

from piperack.core import parameters as live
from piperack.core.config import ConfigError

WHEEL = live.live_parameter('mpc.wheel_torque_limit')
LEVELS = live.live_parameter('scenario.force_reference.levels_N')


def test_every_live_parameter_has_one_owner_and_a_range():
    names = [p.name for p in live.LIVE]
    assert len(names) == len(set(names))
    for p in live.LIVE:
        assert p.owner in (live.MPC, live.ARM, live.PLANT) and p.owner not in p.followers
        assert p.low < p.high and p.description and p.unit


@pytest.mark.parametrize('spec', live.LIVE, ids=lambda p: p.name)
def test_each_live_parameter_refuses_bad_values(spec):
    current = [1.0, 2.0, 3.0] if spec.array else 0.5 * (spec.low + spec.high)
    bad = [math.nan, math.inf, -math.inf, spec.high * 1.01 + 1e-9, spec.low - 1.0, 'text', True]
    if spec.low_open:
        bad.append(spec.low)
    for value in bad:
        given = [value, 1.0, 1.0] if spec.array else value
        assert live.check_value(spec, given, current)[1] is not None, (spec.name, value)
    good = [spec.high, spec.low + 1e-3, spec.high] if spec.array else spec.high
    value, reason = live.check_value(spec, good, current)
    assert reason is None and value == (tuple(good) if spec.array else spec.high)


def test_an_int_is_taken_as_a_float_and_an_array_keeps_its_length():
    assert live.check_value(LEVELS, [3, 7, 9], [3.0, 6.0, 9.0]) == ((3.0, 7.0, 9.0), None)
    _, reason = live.check_value(LEVELS, [3.0, 7.0], [3.0, 6.0, 9.0])
    assert reason == 'scenario.force_reference.levels_N: expected 3 values (one per plateau), got 2'


def test_the_bound_of_another_node_caps_the_range():
    assert live.check_value(WHEEL, 0.8, 1.0, high=1.0) == (0.8, None)
    _, reason = live.check_value(WHEEL, 1.5, 1.0, high=1.0)
    assert reason == ('mpc.wheel_torque_limit: 1.5 is outside (0, min(10, plant_node:plant.wheel_torque_limit)] '
                      '(plant_node:plant.wheel_torque_limit = 1)')
    _, reason = live.check_value(WHEEL, 0.0, 1.0, high=1.0)
    assert reason is not None and 'outside (0,' in reason


def test_refusal_reasons_say_what_to_do():
    assert live.fixed_reason(live.MPC, 'mpc.horizon') == \
        'mpc.horizon is fixed at start: restart the run with --set mpc.horizon=VALUE'
    assert live.fixed_reason(live.ARM, 'mpc.wheel_torque_limit') == \
        'mpc.wheel_torque_limit is live on mpc_node only: set it there (this node follows its changes)'
    assert live.fixed_reason(live.PLANT, 'scenario.force_reference.levels_N') == \
        'scenario.force_reference.levels_N is live on arm_controller_node only: set it there (not used by this node)'
    assert live.is_live(live.MPC, 'mpc.wheel_torque_limit') and live.follows(live.ARM, 'mpc.wheel_torque_limit')
    assert not live.is_live(live.ARM, 'mpc.wheel_torque_limit')


def test_descriptions_give_unit_and_range_or_the_doc():
    assert live.description(live.ARM, 'arm_controller.k_p') == \
        'eq. (13): E-E position/orientation stiffness K_P = k_p I6 [1/s^2], live in (0, 1000]'
    assert live.description(live.MPC, 'mpc.horizon').endswith('(docs/MPC.md)')
    assert live.description(live.PLANT, 'run.duration').endswith('(docs/SYSTEM.md)')


def test_scheduled_changes_parse_and_check():
    change = live.parse_change('30:scenario.force_reference.levels_N=[3.0, 7.0, 9.0]')
    assert change == live.ScheduledChange(30.0, 'scenario.force_reference.levels_N', [3.0, 7.0, 9.0])
    assert change.owner == live.ARM
    changes = live.check_changes(['2.0:arm_controller.k_p=300', '1.0:plant.noise.theta=0.02'],
                                 {'arm_controller.k_p': 270.0, 'plant.noise.theta': 0.01}, {})
    assert [c.t for c in changes] == [1.0, 2.0]


@pytest.mark.parametrize('text, message', [
    ('arm_controller.k_p=300', 'expected T:KEY=VALUE'),
    ('-1:arm_controller.k_p=300', 'expected T:KEY=VALUE'),
    ('nan:arm_controller.k_p=300', 'expected T:KEY=VALUE'),
    ('5:arm_controller.k_p', 'expected T:KEY=VALUE'),
    ('5:mpc.horizon=3', 'mpc.horizon is not a live parameter'),
    ('5:arm_controller.k_p=[1', 'the value is not valid YAML'),
])
def test_bad_scheduled_changes_name_what_is_wrong(text, message):
    with pytest.raises(ConfigError, match=message.replace('(', r'\(').replace('[', r'\[')):
        live.parse_change(text)


def test_a_scheduled_value_out_of_range_is_refused_before_the_run():
    with pytest.raises(ConfigError, match=r"run.changes '5:mpc.wheel_torque_limit=2.0': mpc.wheel_torque_limit: 2 "
                                          r"is outside"):
        live.check_changes(['5:mpc.wheel_torque_limit=2.0'], {'mpc.wheel_torque_limit': 1.0},
                           {'plant_node:plant.wheel_torque_limit': 1.0})


def test_interfaces_md_carries_the_generated_parameter_table():
    from pathlib import Path
    doc = Path(__file__).resolve().parents[2] / 'docs' / 'INTERFACES.md'
    assert live.parameter_table() in doc.read_text()
