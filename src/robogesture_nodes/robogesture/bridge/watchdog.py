"""The bridge's command watchdog and e-stop latch.

States and transitions (times in seconds of the caller's clock)::

    ACTIVE --(no command for `timeout`)--> HOLD --(`hold_duration`, only with return_to_rest)--> RAMP_TO_REST
           <--------------------- any accepted command -----------------------------------  |
                                                                         (ramp duration)   v
    any state --estop(True)--> ESTOP --rearm() once estop(False) was seen--> HOLD          REST

A bridge starts in HOLD and holds until commands arrive: it never ramps to rest before a stream
has played (``return_to_rest`` after a stream is an explicit setting). The e-stop is latched:
clearing the topic (``estop(False)``) only allows an explicit :meth:`rearm`; re-arming goes to HOLD
and the next command resumes motion (so neither a cleared topic nor a stale stream can restart the
robot by themselves).
"""

from __future__ import annotations

import enum


def min_jerk(s: float) -> float:
    """Minimum-jerk blend 10 s^3 - 15 s^4 + 6 s^5 of ``s`` clipped to [0, 1] (zero velocity at both ends)."""
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10 - 15 * s + 6 * s * s)


class State(str, enum.Enum):  # noqa: UP042 - StrEnum would change str(State.X) from "State.X" to "X"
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
        Seconds to hold the last pose before ramping to the rest pose (with ``return_to_rest``).
    ramp_duration:
        Seconds the ramp to the rest pose takes (the bridge sets it per ramp from the distance and
        the caps: :meth:`set_ramp_duration`).
    return_to_rest:
        Ramp to rest after ``hold_duration`` without commands, once a stream has played since the
        start or the last re-arm. False: hold until the next command.
    estopped:
        Start in ESTOP (an e-stop latched before this process started).
    """

    def __init__(
        self,
        timeout: float,
        hold_duration: float,
        ramp_duration: float,
        return_to_rest: bool = False,
        estopped: bool = False,
    ) -> None:
        if not (timeout > 0 and hold_duration >= 0 and ramp_duration > 0):
            raise ValueError("need timeout > 0, hold_duration >= 0, ramp_duration > 0")
        self.timeout = float(timeout)
        self.hold_duration = float(hold_duration)
        self.ramp_duration = float(ramp_duration)
        self.return_to_rest = bool(return_to_rest)
        self.state = State.ESTOP if estopped else State.HOLD
        self.since: float | None = None  # when the current state began (None until the first call)
        self.last_command: float | None = None  # the last accepted command since start / re-arm
        self.estop_since: float | None = None
        self.estop_topic_clear = True  # the last /robot/estop value seen was False (or none seen)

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
        """The e-stop topic's value: ``True`` latches ESTOP; returns True if the state changed.

        ``False`` does not leave ESTOP: it only allows :meth:`rearm`.
        """
        self.estop_topic_clear = not engaged
        if engaged and self.state is not State.ESTOP:
            self._enter(State.ESTOP, now)
            self.estop_since = now
            return True
        return False

    def rearm(self, now: float) -> tuple[bool, str]:
        """Leave ESTOP for HOLD; refused (with the reason) unless e-stopped with the topic cleared."""
        if self.state is not State.ESTOP:
            return False, "not e-stopped"
        if not self.estop_topic_clear:
            return False, "/robot/estop is still true: publish false first"
        self._enter(State.HOLD, now)
        self.estop_since = None
        self.last_command = None  # a new stream must start before anything ramps anywhere
        return True, "re-armed: holding until the next command"

    def set_ramp_duration(self, seconds: float) -> None:
        if not seconds > 0:
            raise ValueError(f"ramp duration must be positive, got {seconds}")
        self.ramp_duration = float(seconds)

    def update(self, now: float) -> State:
        """Advance the timers to ``now`` and return the state."""
        if self.since is None:
            self.since = now
        if self.state is State.ACTIVE and self.last_command is not None and now - self.last_command > self.timeout:
            self._enter(State.HOLD, now)
        if (
            self.state is State.HOLD
            and self.return_to_rest
            and self.last_command is not None
            and now - self.since >= self.hold_duration
        ):
            self._enter(State.RAMP_TO_REST, now)
        if self.state is State.RAMP_TO_REST and now - self.since >= self.ramp_duration:
            self._enter(State.REST, now)
        return self.state

    def ramp_fraction(self, now: float) -> float:
        """Progress of the ramp to rest in [0, 1] along a minimum-jerk profile (1 outside a ramp)."""
        if self.state is not State.RAMP_TO_REST or self.since is None:
            return 1.0
        return min_jerk((now - self.since) / self.ramp_duration)
