"""Force reference f_des(t) of Case 2 (Sec. 8.2, Fig. 9): plateaus of 3, 6 and 9 N reached by ramps.

The paper asks for a smooth "ramp force profile"; the authors' code steps the reference.  piperack
ramps from one plateau to the next with the same quintic as the time law (Sec. 5): ramp k starts at
``ramp_start_s[k]`` and lasts ``ramp_duration_s``, from the previous level (0 N before the first
ramp) to ``levels_N[k]``.  So f_des and its first two derivatives are continuous.  The force is the
magnitude along the probe's z axis (the force-controlled direction of eq. 11), in N.

A running arm controller may be given new levels (a live parameter, piperack.core.parameters):
:meth:`ForceSchedule.retarget` ramps from the reference's value at that moment to the new level of
the plateau it is on, with the same quintic and duration, and the later ramps start from the new
levels; the reference never steps (docs/INTERFACES.md "Parameters").
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

from piperack.core.time_law import quintic


@dataclass(frozen=True)
class ForceProfile:
    """Plateau levels [N], ramp start times [s] (one per level, increasing) and ramp duration [s]."""

    levels_N: tuple[float, ...] = (3.0, 6.0, 9.0)
    ramp_start_s: tuple[float, ...] = (11.0, 23.0, 37.0)
    ramp_duration_s: float = 2.0

    def validate(self) -> None:
        """Raise ValueError naming the first parameter out of its range."""
        if len(self.levels_N) != len(self.ramp_start_s) or not self.levels_N:
            raise ValueError(f'levels_N and ramp_start_s need the same (non-zero) length, got '
                             f'{len(self.levels_N)} and {len(self.ramp_start_s)}')
        if self.ramp_duration_s <= 0.0:
            raise ValueError(f'ramp_duration_s: must be > 0, got {self.ramp_duration_s}')
        for k in range(1, len(self.ramp_start_s)):
            if self.ramp_start_s[k] < self.ramp_start_s[k - 1] + self.ramp_duration_s:
                raise ValueError(f'ramp_start_s[{k}]={self.ramp_start_s[k]} starts before ramp {k - 1} '
                                 f'ends ({self.ramp_start_s[k - 1] + self.ramp_duration_s})')

    def _ramps(self) -> Iterator[Ramp]:
        previous = 0.0
        for k, (start, level) in enumerate(zip(self.ramp_start_s, self.levels_N)):
            yield Ramp(start, previous, level, level_index=k)
            previous = level

    def schedule(self) -> 'ForceSchedule':
        """The profile as its ramps, the form a running controller retargets."""
        return ForceSchedule(tuple(self._ramps()), self.ramp_duration_s, self.levels_N)

    def value(self, t: float) -> float:
        """f_des(t) [N]."""
        return self.schedule().value(t)

    def rate(self, t: float) -> float:
        """Rate of the force reference, d f_des / dt [N/s]."""
        return self.schedule().rate(t)

    @property
    def contact_time(self) -> float:
        """When the reference first leaves 0 N [s]."""
        return self.ramp_start_s[0]


@dataclass(frozen=True)
class Ramp:
    """A quintic ramp from ``lo`` to ``hi`` [N] starting at ``start`` [s], toward plateau ``level_index``."""

    start: float
    lo: float
    hi: float
    level_index: int


@dataclass(frozen=True)
class ForceSchedule:
    """f_des(t) as a sequence of ramps of one duration [s], with the plateau levels they lead to [N]."""

    ramps: tuple[Ramp, ...]
    ramp_duration_s: float
    levels_N: tuple[float, ...]

    def value(self, t: float) -> float:
        """f_des(t) [N]: the last ramp started before t, evaluated at t (0 N before the first)."""
        f = 0.0
        for r in self.ramps:
            if t <= r.start:
                break
            f = r.lo + (r.hi - r.lo) * quintic((t - r.start) / self.ramp_duration_s)[0]
        return f

    def rate(self, t: float) -> float:
        """The rate of f_des [N/s]."""
        current = [r for r in self.ramps if r.start < t]
        if not current or t >= current[-1].start + self.ramp_duration_s:
            return 0.0
        r = current[-1]
        return (r.hi - r.lo) * quintic((t - r.start) / self.ramp_duration_s)[1] / self.ramp_duration_s

    def retarget(self, t: float, levels_N: tuple[float, ...]) -> 'ForceSchedule':
        """The schedule with new plateau levels from sim time ``t`` [s] on.

        The ramps started by ``t`` stay as they were up to ``t``.  If the plateau the reference is on
        (or ramping to) gets a new level, a ramp from f_des(t) to it starts at ``t``; each later ramp
        goes from the new level before it to its own new level, starting when it was due or when the
        ramp before it ends, whichever is later.  ``levels_N``: one per plateau, as many as before.
        """
        if len(levels_N) != len(self.levels_N):
            raise ValueError(f'levels_N: expected {len(self.levels_N)} levels, got {len(levels_N)}')
        past = [r for r in self.ramps if r.start <= t]
        ramps = list(past)
        end = past[-1].start + self.ramp_duration_s if past else -float('inf')
        current = past[-1].level_index if past else -1
        if past and levels_N[current] != past[-1].hi:
            ramps.append(Ramp(t, self.value(t), levels_N[current], current))
            end = t + self.ramp_duration_s
        for r in self.ramps[len(past):]:
            start = max(r.start, end)
            ramps.append(Ramp(start, levels_N[r.level_index - 1] if r.level_index else 0.0,
                              levels_N[r.level_index], r.level_index))
            end = start + self.ramp_duration_s
        return ForceSchedule(tuple(ramps), self.ramp_duration_s, tuple(levels_N))
