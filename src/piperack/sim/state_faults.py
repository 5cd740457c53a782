"""Faults on the state the controllers receive: the fault suite's hook in the plant node (tests/faults).

The plant node publishes, each control period k, the measurement of step k (/joint_states,
/rover/odom, /probe/wrench stamped t_k).  From sim time ``start`` on, :func:`outgoing` says which
steps' measurements go out at step k instead, in order, until sim time ``end`` (0: to the end of the run):

- dropped with probability ``drop_probability``: nothing goes out at step k (the controllers miss it);
- delayed by ``delay_steps`` = d: the measurement of step k - d, stamped t_(k-d) (stale data);
- reordered with probability ``reorder_probability``: after it, the one before it again (an older
  sample arriving after a newer one).

The draws of step k depend only on (seed, k), so a run's faults do not depend on how often or when
the node asks (the plant re-sends step 0 during its start handshake).  /clock and /plant/truth are
never affected: time and the record stay exact.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class StateFaults:
    """The ``state_faults`` section of plant_node (all off by default)."""

    start: float = 0.0                  # sim time from which the faults apply [s]
    end: float = 0.0                    # sim time from which they no longer apply; 0 = never [s]
    drop_probability: float = 0.0       # of each step's state
    delay_steps: int = 0                # d: control periods of staleness of every state sent
    reorder_probability: float = 0.0    # of re-sending the previous state after each step's
    seed: int = 0

    def validate(self) -> None:
        for name in ('drop_probability', 'reorder_probability'):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f'{name}: must be in [0, 1], got {getattr(self, name)}')
        if self.delay_steps < 0:
            raise ValueError(f'delay_steps: must be >= 0, got {self.delay_steps}')
        if self.start < 0.0:
            raise ValueError(f'start: must be >= 0, got {self.start}')
        if self.end != 0.0 and self.end <= self.start:
            raise ValueError(f'end: must be 0 (never) or after start ({self.start}), got {self.end}')
        if self.seed < 0:
            raise ValueError(f'seed: must be >= 0, got {self.seed}')

    @property
    def active(self) -> bool:
        return self.drop_probability > 0.0 or self.delay_steps > 0 or self.reorder_probability > 0.0


def first_step(faults: StateFaults, period: float) -> int:
    """The first control step the faults apply to (never step 0: the start handshake stays clean)."""
    return max(1, int(round(faults.start / period)))


def outgoing(faults: StateFaults, period: float, k: int) -> tuple[int, ...]:
    """The steps whose measurements the plant sends at step k, in sending order (empty: dropped)."""
    if not faults.active or k < first_step(faults, period) or (faults.end > 0.0 and k >= round(faults.end / period)):
        return (k,)
    drop, reorder = np.random.default_rng((faults.seed, k)).random(2)
    source = k - faults.delay_steps
    if drop < faults.drop_probability or source < 0:
        return ()
    if reorder < faults.reorder_probability and source >= 1:
        return (source, source - 1)
    return (source,)
