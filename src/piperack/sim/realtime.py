"""Real-time stepping: the plant paced by the wall clock, with deadline overruns counted.

Period k (k = 0, 1, ...) must finish (policy + one plant control period) by t0 + (k + 1) Ts / speed on
the wall clock.  A period that finishes late is an overrun; the schedule stays anchored at t0 (no
catch-up skipping: sim time never jumps), so a plant that is persistently too slow overruns every
period and its real-time factor drops below ``speed``.  Clock and sleep are injectable so the logic is
tested without wall-clock timing.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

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

    @property
    def real_time_factor(self) -> float:
        """Sim seconds per wall second."""
        return self.sim_time / self.wall_time if self.wall_time > 0.0 else float('inf')


def run_realtime(plant: Plant, policy: Policy, duration: float, speed: float = 1.0,
                 clock: Callable[[], float] = time.monotonic, sleep: Callable[[float], None] = time.sleep,
                 stop_on_done: bool = True) -> RealtimeReport:
    """Step ``plant`` with ``policy`` for ``duration`` sim seconds at ``speed`` x real time."""
    if speed <= 0.0:
        raise ValueError(f'speed must be > 0, got {speed}')
    period = plant.params.control_period / speed
    n = round(duration / plant.params.control_period)
    t0 = clock()
    t_sim0 = plant.t
    m = plant.measure()
    overruns, lateness, k = 0, 0.0, 0
    for k in range(1, n + 1):
        m = plant.step(policy(m))
        late = clock() - (t0 + k * period)
        if late > 0.0:
            overruns += 1
            lateness = max(lateness, late)
        else:
            sleep(-late)
        if stop_on_done and m.done:
            break
    return RealtimeReport(periods=k, overruns=overruns, max_lateness=lateness, wall_time=clock() - t0,
                          sim_time=plant.t - t_sim0, reason=m.reason)
