"""The bridge's command watchdog and e-stop latch.

States and transitions (times in seconds of the caller's clock)::

    ACTIVE --(no command for `timeout`)--> HOLD --(`hold_duration`)--> RAMP_TO_REST
           <--------------------- any accepted command --------------------  |
                                                       (`ramp_duration`)     v
    any state --estop(True)--> ESTOP --estop(False)--> HOLD               REST

A bridge that never received a command starts in HOLD (then ramps to rest). ESTOP ignores
commands until it is cleared; clearing it does not resume motion by itself: the next command
does (so a stale stream cannot restart the robot the moment the e-stop is released).
"""

from __future__ import annotations

import enum


def min_jerk(s: float) -> float:
    """Minimum-jerk blend 10 s^3 - 15 s^4 + 6 s^5 of ``s`` clipped to [0, 1] (zero velocity at both ends)."""
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10 - 15 * s + 6 * s * s)


class State(str, enum.Enum):
    ACTIVE = "ACTIVE"
    HOLD = "HOLD"
    RAMP_TO_REST = "RAMP_TO_REST"
    REST = "REST"
    ESTOP = "ESTOP"


class Watchdog:
    """Tracks command freshness and the e-stop; :meth:`update` returns the current state.

    Parameters
    ----------
    timeout:
        Seconds without an accepted command before ACTIVE turns into HOLD.
    hold_duration:
        Seconds to hold the last pose before ramping to the rest pose.
    ramp_duration:
        Seconds the ramp to the rest pose takes.
    """

    def __init__(self, timeout: float, hold_duration: float, ramp_duration: float) -> None:
        if not (timeout > 0 and hold_duration >= 0 and ramp_duration > 0):
            raise ValueError("need timeout > 0, hold_duration >= 0, ramp_duration > 0")
        self.timeout = float(timeout)
        self.hold_duration = float(hold_duration)
        self.ramp_duration = float(ramp_duration)
        self.state = State.HOLD
        self.since: float | None = None  # when the current state began (None until the first call)
        self.last_command: float | None = None
        self.estop_since: float | None = None

    def _enter(self, state: State, now: float) -> None:
        self.state = state
        self.since = now

    def command(self, now: float) -> bool:
        """Register an accepted command at ``now``; returns False (ignored) while in ESTOP."""
        if self.state is State.ESTOP:
            return False
        self.last_command = now
        if self.state is not State.ACTIVE:
            self._enter(State.ACTIVE, now)
        return True

    def estop(self, engaged: bool, now: float) -> bool:
        """Latch (``True``) or clear (``False``) the e-stop; returns True if the state changed."""
        if engaged and self.state is not State.ESTOP:
            self._enter(State.ESTOP, now)
            self.estop_since = now
            return True
        if not engaged and self.state is State.ESTOP:
            self._enter(State.HOLD, now)
            self.estop_since = None
            return True
        return False

    def update(self, now: float) -> State:
        """Advance the timers to ``now`` and return the state."""
        if self.since is None:
            self.since = now
        if self.state is State.ACTIVE and self.last_command is not None and now - self.last_command > self.timeout:
            self._enter(State.HOLD, now)
        if self.state is State.HOLD and now - self.since >= self.hold_duration:
            self._enter(State.RAMP_TO_REST, now)
        if self.state is State.RAMP_TO_REST and now - self.since >= self.ramp_duration:
            self._enter(State.REST, now)
        return self.state

    def ramp_fraction(self, now: float) -> float:
        """Progress of the ramp to rest in [0, 1] along a minimum-jerk profile (1 outside a ramp)."""
        if self.state is not State.RAMP_TO_REST or self.since is None:
            return 1.0
        return min_jerk((now - self.since) / self.ramp_duration)
