"""Real-time runner logic with an injected clock (no wall-clock assertions)."""
from __future__ import annotations

import pytest

from piperack.sim.params import NoiseParams, PlantParams
from piperack.sim.plant import Plant, PlantCommand
from piperack.sim.realtime import run_realtime


class FakeClock:
    """Wall clock advanced only by the policy's 'work' and by sleeps."""

    def __init__(self):
        self.now = 0.0
        self.slept = 0.0

    def __call__(self) -> float:
        return self.now

    def sleep(self, dt: float) -> None:
        self.slept += dt
        self.now += dt


@pytest.fixture(scope='module')
def plant(robot_model):
    with Plant(PlantParams(noise=NoiseParams(theta=0.0), hold_rover=True), model=robot_model) as pl:
        yield pl


def test_fast_policy_keeps_pace(plant):
    plant.reset()
    clock = FakeClock()

    def policy(m):
        clock.now += 0.002            # 2 ms of work per 10 ms period
        return PlantCommand.zero(21)
    rep = run_realtime(plant, policy, 0.1, clock=clock, sleep=clock.sleep)
    assert rep.periods == 10 and rep.overruns == 0
    assert rep.sim_time == pytest.approx(0.1) and rep.real_time_factor == pytest.approx(1.0)
    assert clock.slept == pytest.approx(0.08)


def _one_slow_period(plant, manage_overruns: bool):
    plant.reset()
    clock = FakeClock()
    work = iter([0.002, 0.025, 0.002, 0.002, 0.002, 0.002])

    def policy(m):
        clock.now += next(work)       # the 25 ms period ends 15 ms late
        return PlantCommand.zero(21)
    return run_realtime(plant, policy, 0.06, clock=clock, sleep=clock.sleep, manage_overruns=manage_overruns)


def test_a_slow_period_moves_the_schedule_on(plant):
    rep = _one_slow_period(plant, manage_overruns=True)
    assert rep.periods == 6 and rep.overruns == 1          # the next period is a whole one
    assert rep.max_lateness == pytest.approx(0.015) and rep.slip == pytest.approx(0.015)
    assert rep.wall_time == pytest.approx(0.075)


def test_unmanaged_the_period_after_a_slow_one_starts_late(plant):
    rep = _one_slow_period(plant, manage_overruns=False)
    assert rep.periods == 6 and rep.overruns == 2          # the next one ends 7 ms late
    assert rep.max_lateness == pytest.approx(0.015) and rep.slip == 0.0
    assert rep.wall_time == pytest.approx(0.06)
