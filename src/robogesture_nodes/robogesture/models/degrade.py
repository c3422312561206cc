"""Graceful degradation of the generator before a chunk would be late (ROS-free).

A chunk must be generated before its deadline (its first frame's playout time less what the
filter downstream needs). When the time left does not cover the expected cost of the full-quality
chunk, :class:`Degrader` picks the first cheaper level of a ladder that fits: by default fewer ODE
steps, then also a single guidance pass (``order``: ``steps,passes`` or ``passes,steps``). It
counts every degraded chunk per level and steps back up one level at a time once ``recover_after``
consecutive chunks would have fitted the better level. Nothing is ever shifted in time: a chunk
that is late anyway is still reported late downstream.

Cost model: a chunk at a level costs about ``c x (steps x passes + 1)`` (network evaluations plus
one for the per-chunk encode). ``c`` is learnt from every measured chunk, whatever its level, so
the estimates of the better levels stay fresh while degraded: it follows a slower chunk at once
and a faster one with an exponential moving average (``ewma``), erring on the side of time.
"""

from __future__ import annotations

from dataclasses import dataclass

ORDERS = ("steps,passes", "passes,steps")


@dataclass(frozen=True)
class Level:
    steps: int
    guidance: str  # none | history | history_audio
    passes: int

    @property
    def evaluations(self) -> int:
        return self.steps * self.passes


def ladder(steps: int, guidance: str, passes: int, fewer_steps: int = 2, order: str = "steps,passes") -> list[Level]:
    """Levels from full quality down: ``order`` says which cut comes first."""
    if order not in ORDERS:
        raise ValueError(f"degradation order must be one of {ORDERS}, got {order!r}")
    if fewer_steps < 1:
        raise ValueError("fewer_steps must be >= 1")
    full = Level(steps, guidance, passes)
    levels = [full]

    def cut_steps(lv):
        return Level(min(fewer_steps, lv.steps), lv.guidance, lv.passes)

    def cut_passes(lv):
        return Level(lv.steps, "none", 1)

    for cut in (cut_steps, cut_passes) if order == "steps,passes" else (cut_passes, cut_steps):
        nxt = cut(levels[-1])
        if nxt != levels[-1]:
            levels.append(nxt)
    return levels


class Degrader:
    """Chooses the level of each chunk from the time left before its deadline."""

    def __init__(self, levels: list[Level], safety: float = 1.25, recover_after: int = 3, ewma: float = 0.3) -> None:
        if not levels:
            raise ValueError("Degrader needs at least one level")
        if safety < 1.0 or recover_after < 1 or not 0.0 < ewma <= 1.0:
            raise ValueError("Degrader: safety >= 1, recover_after >= 1, 0 < ewma <= 1")
        self.levels = list(levels)
        self.safety, self.recover_after, self.ewma = float(safety), int(recover_after), float(ewma)
        self.ms_per_unit: float | None = None  # c of the cost model
        self.level = 0
        self.counts = [0] * len(levels)  # chunks generated at each level
        self.changes = 0  # level changes (down or up)
        self._fits = 0  # consecutive chunks for which the next better level would have fitted

    def set_levels(self, levels: list[Level]) -> None:
        """A new ladder (the guidance changed while running): back to its full level, the cost model kept."""
        if not levels:
            raise ValueError("Degrader needs at least one level")
        if list(levels) == self.levels:
            return
        self.changes += int(self.level != 0)
        self.levels, self.level, self._fits = list(levels), 0, 0
        self.counts = (self.counts + [0] * len(levels))[: len(levels)]

    @staticmethod
    def _units(level: Level) -> int:
        return level.evaluations + 1

    def estimate(self, i: int) -> float | None:
        """Expected ms of a chunk at level ``i`` (None before the first measurement)."""
        return None if self.ms_per_unit is None else self.ms_per_unit * self._units(self.levels[i])

    def _fits_in(self, i: int, time_left_ms: float) -> bool:
        est = self.estimate(i)
        return est is None or est * self.safety <= time_left_ms

    def choose(self, time_left_ms: float | None) -> int:
        """The level for the next chunk (``None``: no deadline known, as if there were time)."""
        if time_left_ms is None:
            want = 0
        else:
            want = next((i for i in range(len(self.levels)) if self._fits_in(i, time_left_ms)), len(self.levels) - 1)
        if want > self.level:  # danger: degrade at once, as far as needed
            new = want
            self._fits = 0
        elif want < self.level:  # margin back: one level up after recover_after chunks in a row
            self._fits += 1
            new = self.level - 1 if self._fits >= self.recover_after else self.level
            if new != self.level:
                self._fits = 0
        else:
            new, self._fits = self.level, 0
        self.changes += int(new != self.level)
        self.level = new
        self.counts[new] += 1
        return new

    def record(self, level: int, ms: float) -> None:
        """The measured time of a chunk generated at ``level``."""
        c = float(ms) / self._units(self.levels[level])
        old = self.ms_per_unit
        self.ms_per_unit = c if old is None or c > old else (1.0 - self.ewma) * old + self.ewma * c

    @property
    def degraded(self) -> int:
        return sum(self.counts[1:])
