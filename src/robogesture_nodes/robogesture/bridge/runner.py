"""The g1_bridge node's logic around the G1Bridge stage (ROS-free): set-up, measured pose, e-stop, arms, diagnostics.

robogesture_nodes/g1_bridge_node.py wires :class:`BridgeRunner` to its topics, service and timer;
what it decides is here, so it is tested on a simulated clock (test/test_bridge_runner.py):

- **Set-up** from :class:`~robogesture.node_params.G1BridgeParams`: the control rate
  (``control_rate``; 0 = the backend's default, :data:`DEFAULT_RATE`), gravity feed-forward (sim
  backend only) and the e-stop latch file: a bridge started while it is on disk starts stopped.
  :func:`unitree_backend` builds the real robot's backend, for ``backend: unitree`` only.
- **Measured pose**: the latest /joint_states while it is at most ``measured_timeout`` old; with
  the unitree backend the robot's own rt/lowstate only (no takeover without it).
- **E-stop**: a true latches at once (:meth:`BridgeRunner.estop`; the node then ticks right away,
  stamped with the e-stop's own time) and is written to disk (:meth:`BridgeRunner.latch_estop`;
  ERROR on /diagnostics when that fails); a false only allows a re-arm. **Re-arm**
  (:meth:`BridgeRunner.rearm`): refused for :data:`REARM_SETTLE_S` after the start while stopped
  (a latched true may still be on its way), else the stage decides; a re-arm removes the latch file.
- **The arms** (unitree): wanted while rt/lowstate is fresh; handed back to Unitree's controller
  (blend weight -> 0, holding the last targets meanwhile) when it goes stale or, with
  ``unitree.release_on_idle``, once the stream stopped and the bridge held for ``hold_duration``
  (:func:`handover_reason`); taken over again from the measured pose. On shutdown
  :meth:`BridgeRunner.release_arms` ramps the weight to 0 before the process ends.
- **Diagnostics** (:meth:`BridgeRunner.status`): the values, level and message of docs/BRIDGE.md
  "Diagnostics", with the tick time and the measured control rate (:meth:`BridgeRunner.tick_done`).

Control times (``now``) are the node's ROS clock, passed in everywhere; ``clock`` (monotonic
seconds) times the re-arm settle and the control-rate window. Log lines come back as notes
(``notes.drain()``, :mod:`robogesture.node_status`).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from robogesture.bridge.bridge import G1Bridge, GravityCompensation, MotorTargets
from robogesture.bridge.estop_latch import EStopLatch
from robogesture.bridge.watchdog import State
from robogesture.node_params import G1BridgeParams
from robogesture.node_status import ERROR, OK, WARN, Notes
from robogesture.realtime import set_realtime
from robogesture.robot import RobotConfig
from robogesture.timing import RollingStats

DEFAULT_RATE = {"sim": 200.0, "unitree": 50.0}  # Hz; unitree: arm_sdk runs at about 50 Hz (facts)
REARM_SETTLE_S = 2.0  # s after the start before /robot/rearm is allowed (a latched true may still be on its way)
RELEASE_GRACE_S = 2.0  # s beyond unitree.release_duration the shutdown waits for the weight to reach 0


def unitree_backend(p: G1BridgeParams, cfg: RobotConfig):
    """The real robot's backend (robogesture.bridge.unitree.UnitreeBackend) for ``backend: unitree``, else None.

    Imported only then: it needs Cyclone DDS, which the sim backend does not.
    """
    if p.backend != "unitree":
        return None
    from robogesture.bridge.unitree import UnitreeBackend, UnitreeSettings

    return UnitreeBackend(cfg, UnitreeSettings(**p.unitree.settings()))


def handover_reason(bridge: G1Bridge, now: float, lowstate_fresh: bool, release_on_idle: bool) -> str:
    """Why the arms should be Unitree's controller's at ``now``; '' when the bridge wants them.

    rt/lowstate stale (no measured pose to command from), or with ``release_on_idle`` the stream
    stopped: the bridge is holding after a command and has held for ``hold_duration``.
    """
    if not lowstate_fresh:
        return "rt/lowstate is stale"
    w = bridge.watchdog
    idle = (
        release_on_idle
        and bridge.state is State.HOLD
        and w.last_command is not None
        and now - (w.since or now) >= bridge.config.hold_duration
    )
    return "the stream stopped" if idle else ""


class BridgeRunner:
    """The g1_bridge's stage, latch, measured pose and backend state; see the module doc.

    ``unitree``: the backend from :func:`unitree_backend` (None: the sim backend, whose targets the
    node publishes as MotorCommand). ``now``: the ROS time at the start (an e-stop latched on disk
    is reported as latched since then).
    """

    def __init__(
        self,
        p: G1BridgeParams,
        cfg: RobotConfig,
        now: float,
        unitree=None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.backend = p.backend
        self.config = p.bridge_config(p.control_rate or DEFAULT_RATE[p.backend])  # as started
        self.latch = EStopLatch(p.estop_latch_file or None)
        self.latch_error = ""
        self.measured_timeout = p.measured_timeout
        self.gravity_ff = p.gravity_ff and p.backend == "sim"
        feedforward = GravityCompensation(cfg.mujoco_model()) if self.gravity_ff else None
        latched = self.latch.engaged
        self.bridge = G1Bridge(cfg, self.config, feedforward=feedforward, estopped=latched)
        self.notes = Notes()
        if latched:
            self.notes.add(
                "warn",
                f"an e-stop is latched on disk ({self.latch.path}: {self.latch.read()}): starting stopped; "
                "publish /robot/estop false, then call /robot/rearm",
            )
        self.unitree = unitree
        self.release_on_idle = p.unitree.release_on_idle
        self._release_hold: MotorTargets | None = None  # what is held while the weight ramps down
        if unitree is not None:
            s = unitree.settings
            self.notes.add(
                "warn",
                f"backend unitree: publishing LowCmd_ on rt/arm_sdk (DDS domain {s.dds_domain}, "
                f"interface {s.interface}); blend weight ramps in over {s.takeover_duration} s",
            )
        self.rt_priority = p.rt_priority
        self.rt_error = ""
        self.q_meas: np.ndarray | None = None
        self.meas_at: float | None = None
        self.estop_latched_at: float | None = now if latched else None
        self._clock = clock
        self.started = clock()
        self.rearms = 0
        self.rearm_refused = ""
        self.tick_ms = RollingStats(400)
        self._rate_window: tuple[float, int] = (clock(), 0)
        self.measured_rate = 0.0

    def describe(self) -> str:
        """The start-up line of the log."""
        c = self.config
        return (
            f"g1_bridge: backend {self.backend}, {c.control_rate:g} Hz, {c.interpolation} interpolation, "
            f"delay {c.delay * 1e3:.1f} ms, timeout {c.command_timeout} s, "
            f"gravity feed-forward {'on' if self.gravity_ff else 'off'}"
        )

    def set_realtime(self) -> str:
        """SCHED_FIFO ``rt_priority`` for this process's threads (robogesture.realtime); '' or why not."""
        self.rt_error = set_realtime(self.rt_priority)
        return self.rt_error

    # ------------------------------------------------------------------ inputs
    def command(self, stamp: float | None, q: np.ndarray, now: float) -> None:
        """A /robot/joint_cmd (config order) received at ``now``."""
        self.bridge.command(stamp, q, now=now)

    def bad_message(self) -> None:
        """A /robot/joint_cmd whose names or sizes did not parse: counted as rejected ``bad_message``."""
        self.bridge.rejected["bad_message"] += 1

    def on_measured(self, q: np.ndarray, now: float) -> None:
        """A /joint_states pose (config order) received at ``now``."""
        self.q_meas, self.meas_at = q, now

    def measured(self, now: float) -> np.ndarray | None:
        """The measured pose the stage may use at ``now``, or None (none, or too old)."""
        if self.unitree is not None:  # the robot's own state only: no takeover without rt/lowstate
            self.unitree.poll(now)
            return self.unitree.measured_q(now)
        if self.meas_at is not None and now - self.meas_at <= self.measured_timeout:
            return self.q_meas
        return None

    def estop(self, engaged: bool, now: float) -> bool:
        """A /robot/estop value; True when it latched the e-stop: tick at once, then :meth:`latch_estop`."""
        was_clear = self.bridge.watchdog.estop_topic_clear
        if self.bridge.set_estop(engaged, now):
            return True
        if not engaged and not was_clear and self.bridge.state is State.ESTOP:
            self.notes.add("info", "/robot/estop cleared: still stopped until /robot/rearm is called")
        return False

    def latch_estop(self, now: float) -> None:
        """Remember the e-stop latched at ``now`` on disk (a failure is reported, loudly, not raised)."""
        self.estop_latched_at = now
        try:
            self.latch.latch("/robot/estop", now)
            self.latch_error = ""
        except OSError as exc:  # stopped anyway; a restart would not remember it: say so loudly
            self.latch_error = f"cannot write the e-stop latch {self.latch.path}: {exc}"
            self.notes.add("error", self.latch_error)
        self.notes.add("warn", "e-stop latched: holding, commands ignored until /robot/estop false and /robot/rearm")

    def rearm(self, now: float) -> tuple[bool, str]:
        """/robot/rearm: ``(ok, reason)``; after an ok the node ticks at once."""
        if self._clock() - self.started < REARM_SETTLE_S and self.bridge.state is State.ESTOP:
            ok, reason = False, f"started {REARM_SETTLE_S:g} s ago at most: wait for latched /robot/estop samples"
        else:
            ok, reason = self.bridge.rearm(now, self.measured(now))
        if not ok:
            self.rearm_refused = reason
            return ok, reason
        try:
            self.latch.release()
        except OSError as exc:
            reason += f" (the latch file {self.latch.path} could not be removed: {exc})"
        self.rearms += 1
        self.estop_latched_at = None
        self.rearm_refused = ""
        return ok, reason

    # ------------------------------------------------------------------ control
    def _own_arms(self, now: float, measured: np.ndarray | None) -> str:
        """Take the arms (weight -> 1) or hand them back (-> 0); returns why they are not wanted."""
        u, b = self.unitree, self.bridge
        if u.releasing or not b.initialized:
            return ""
        why = handover_reason(b, now, u.lowstate_fresh(now), self.release_on_idle)
        if not why and not u.owned and measured is not None:
            b.resync(now, measured)  # the arms moved while they were Unitree's: start from where they are
            u.set_owned(True)
            self.notes.add("info", "taking the arms over again from the measured pose")
        elif why and u.owned:
            self._release_hold = b.last
            u.set_owned(False)
            self.notes.add(
                "warn", f"{why}: handing the arms back (blend weight -> 0 over {u.settings.release_duration} s)"
            )
        return why

    def tick(self, now: float) -> MotorTargets | None:
        """One control tick: the targets (unitree: sent on rt/arm_sdk already), None before a measured pose."""
        measured = self.measured(now)
        if self.unitree is not None:
            self._own_arms(now, measured)
        targets = self.bridge.tick(now, measured)
        if targets is None or self.unitree is None:
            return targets
        if not self.unitree.owned and self._release_hold is not None:
            targets = self._release_hold  # handing back: hold, never follow
        self.unitree.send(targets, now)
        return targets

    def robot_pose(self, now: float) -> np.ndarray | None:
        """Unitree: the robot's own measured pose while rt/lowstate is fresh (for /joint_states), else None."""
        u = self.unitree
        if u is None or not u.lowstate_fresh(now):
            return None
        return u.measured_q_any()

    def tick_done(self, tick_ms: float) -> None:
        """A tick that produced targets took ``tick_ms``: its time, and the control rate over >= 1 s windows."""
        self.tick_ms.add(tick_ms)
        start, count = self._rate_window
        count += 1
        elapsed = self._clock() - start
        if elapsed >= 1.0:
            self.measured_rate = count / elapsed
            start, count = self._clock(), 0
        self._rate_window = (start, count)

    def release_arms(self) -> None:
        """Unitree, on shutdown: ramp the blend weight to 0 while holding, so Unitree's controller takes
        the arms back (on wall time, a tick apart), then close the backend."""
        u = self.unitree
        if u is None:
            return
        held = self.bridge.last
        if held is not None and u.last_lowcmd is not None:  # otherwise it never took over
            u.begin_release()
            deadline = time.monotonic() + u.settings.release_duration + RELEASE_GRACE_S
            while not u.released and time.monotonic() < deadline:
                u.send(held, time.time())
                time.sleep(self.config.dt)
        u.close()
        self.unitree = None

    # ------------------------------------------------------------------ diagnostics
    def status(self, now: float, node_values: dict[str, object]) -> tuple[int, str, dict[str, object]]:
        """(level, message, values) for /diagnostics; ``node_values``: the node's own counters
        (parameter changes, joint_cmd parse errors), listed after the scales."""
        b, u = self.bridge, self.unitree
        ticks = self.tick_ms.summary()
        values: dict[str, object] = {
            "backend": self.backend,
            "control_rate_hz": self.measured_rate,
            "control_rate_setting_hz": self.config.control_rate,
            **b.status(),
            "tick_ms_median": ticks["median"],
            "tick_ms_p99": ticks["p99"],
            "measured_age_s": (now - self.meas_at) if self.meas_at is not None else float("nan"),
            "estop_latched_at": self.estop_latched_at if self.estop_latched_at is not None else "",
            "estop_latch_file": str(self.latch.path),
            "rt_priority": 0 if self.rt_error else self.rt_priority,
            "rt_error": self.rt_error,
            "estop_topic_clear": b.watchdog.estop_topic_clear,
            "rearms": self.rearms,
            "rearm_refused": self.rearm_refused,
            "return_to_rest": self.config.return_to_rest,
            "vel_scale": b.config.vel_scale,
            "gain_scale": b.config.gain_scale,
            **node_values,
            "gravity_ff": self.gravity_ff,
        }
        if u is not None:
            values.update(u.status(now))
        if self.latch_error:
            return ERROR, self.latch_error, values
        if not b.initialized:
            source = "rt/lowstate" if u is not None else "/joint_states"
            if u is not None and u.lowstate_fresh(now) and u.waiting_for_hands(now):
                source = "rt/brainco/{left,right}/state"
            return WARN, f"waiting for the measured pose ({source})", values
        if u is not None and not u.lowstate_fresh(now):
            return WARN, "rt/lowstate is stale: commanding without a fresh measured pose", values
        if b.state is State.ESTOP:
            step = (
                "call /robot/rearm"
                if b.watchdog.estop_topic_clear
                else "publish /robot/estop false, then call /robot/rearm"
            )
            return WARN, f"e-stop latched: {step}", values
        if b.state is not State.ACTIVE:
            return OK, f"no commands: {b.state.value}", values
        return OK, "following /robot/joint_cmd", values
