"""Real-time stepping: the plant paced by the wall clock, with deadline overruns counted.

Period k (k = 0, 1, ...) must finish (policy + one plant control period) by t0 + (k + 1) Ts / speed on
the wall clock (piperack.runtime.schedule.WallClockSchedule).  A period that finishes late is an
overrun; managed (the default) the schedule goes on from its late end, unmanaged it stays anchored at
t0 and later periods start late.  Sim time never jumps either way, so a plant that is persistently too
slow overruns every period and its real-time factor drops below ``speed``.  Clock and sleep are
injectable so the logic is tested without wall-clock timing.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

from piperack.runtime.schedule import WallClockSchedule
from piperack.sim.plant import Measurement, Plant, PlantCommand

Policy = Callable[[Measurement], PlantCommand]


@dataclass(frozen=True)
class RealtimeReport:
    periods: int
    overruns: int            # periods that finished after their deadline
    max_lateness: float      # worst lateness [s of wall time]
    wall_time: float         # [s]
    sim_time: float          # [s]
    reason: str              # episode-end reason, '' if the duration elapsed
    slip: float = 0.0        # wall time the schedule moved on by after overruns [s]

    @property
    def real_time_factor(self) -> float:
        """Sim seconds per wall second."""
        return self.sim_time / self.wall_time if self.wall_time > 0.0 else float('inf')


def run_realtime(plant: Plant, policy: Policy, duration: float, speed: float = 1.0,
                 clock: Callable[[], float] = time.monotonic, sleep: Callable[[float], None] = time.sleep,
                 stop_on_done: bool = True, manage_overruns: bool = True) -> RealtimeReport:
    """Step ``plant`` with ``policy`` for ``duration`` sim seconds at ``speed`` x real time."""
    if speed <= 0.0:
        raise ValueError(f'speed must be > 0, got {speed}')
    n = round(duration / plant.params.control_period)
    t0 = clock()
    schedule = WallClockSchedule(t0, plant.params.control_period / speed, manage_overruns)
    t_sim0 = plant.t
    m = plant.measure()
    overruns, lateness, periods = 0, 0.0, 0
    for k in range(n):
        m = plant.step(policy(m))
        periods = k + 1
        now = clock()
        late = schedule.overrun(k, now)
        if late > 0.0:
            overruns += 1
            lateness = max(lateness, late)
        else:
            sleep(schedule.due(k) - now)
        if stop_on_done and m.done:
            break
    return RealtimeReport(periods=periods, overruns=overruns, max_lateness=lateness, wall_time=clock() - t0,
                          sim_time=plant.t - t_sim0, reason=m.reason, slip=schedule.slip)
