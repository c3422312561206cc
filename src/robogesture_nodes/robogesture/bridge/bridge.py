"""The G1 bridge stage: joint commands in, per-joint PD targets at the control rate out.

``G1Bridge.command(stamp, q)`` buffers a stamped target (config order); ``G1Bridge.tick(now,
q_measured)`` returns the :class:`MotorTargets` for control time ``now``:

1. the watchdog decides the mode (ACTIVE, HOLD, RAMP_TO_REST, REST, ESTOP);
2. ACTIVE samples the command buffer at ``now - delay`` (one frame of delay by default, so there is
   always a next frame to interpolate towards), blending in from the held pose when commands
   (re)start; HOLD keeps the pose where the motion comes to a stop within the caps; ESTOP (hold)
   freezes the commanded pose at once (the one exception to the acceleration cap: an e-stop stops
   the commanded motion, the PD brakes the joint); RAMP_TO_REST moves to the rest pose on a
   minimum-jerk profile; ESTOP damp damps;
3. the limiter clamps to the joint limits and the gesture caps of robot.yaml (velocity and
   acceleration per kind of joint, ``vel_scale`` x the velocity caps; :meth:`G1Bridge.set_scales`
   changes it, and ``gain_scale``, while running);
4. the velocity target is the limited motion per tick; the feed-forward torque is gravity
   compensation when a ``feedforward`` function is given (sim backend), else 0.

Every blend and ramp lasts long enough for its distance to stay within the caps
(:func:`move_duration`; ``resume_duration`` and ``ramp_duration`` are minimums). The bridge starts
from the measured pose (it returns ``None`` until it has one) and holds it until commands arrive;
it ramps to rest after a stream only with ``return_to_rest``. An e-stop stays latched until
:meth:`G1Bridge.rearm` (after the topic was cleared), which restarts from the measured pose. No ROS
here: the node is a thin adapter.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING

import numpy as np

from robogesture.bridge.interpolation import METHODS, CommandBuffer
from robogesture.bridge.limiter import Limiter
from robogesture.bridge.watchdog import State, Watchdog, min_jerk
from robogesture.robot import RobotConfig

if TYPE_CHECKING:  # pragma: no cover
    from robogesture.robot import MujocoRobot

ESTOP_MODES = ("hold", "damp")
REARM_RESYNC_RAD = 0.05  # re-arm from the measured pose when it is this far from the held one
MIN_JERK_PEAK_VEL = 1.875  # peak velocity of a minimum-jerk move of distance d in time T: 1.875 d / T
MIN_JERK_PEAK_ACC = 5.7735  # and its peak acceleration: 10 / sqrt(3) d / T^2


def move_duration(a: np.ndarray, b: np.ndarray, vel_cap: np.ndarray, acc_cap: np.ndarray, minimum: float) -> float:
    """Seconds a minimum-jerk move from ``a`` to ``b`` needs to stay within the caps (>= ``minimum``)."""
    d = np.abs(np.asarray(b, np.float64) - np.asarray(a, np.float64))
    t_vel = float(np.max(MIN_JERK_PEAK_VEL * d / vel_cap)) if d.size else 0.0
    t_acc = float(np.max(np.sqrt(MIN_JERK_PEAK_ACC * d / acc_cap))) if d.size else 0.0
    return max(float(minimum), t_vel, t_acc)


@dataclass(frozen=True)
class BridgeConfig:
    """Bridge settings (the ``g1_bridge`` node reads them from config/g1_bridge.yaml).

    Attributes
    ----------
    control_rate:
        Control ticks per second (Hz).
    interpolation:
        ``"linear"`` or ``"cubic"`` between command frames.
    delay:
        Commands are sampled at ``now - delay`` (s); one frame period (1/30 s) leaves a next frame
        to interpolate towards. 0 follows the newest frame (zero-order hold).
    command_timeout:
        Seconds without a command before ACTIVE turns into HOLD.
    hold_duration:
        Seconds to hold after a stream stops before ramping to rest (with ``return_to_rest``).
    ramp_duration:
        Shortest ramp to the rest pose (s); longer when the distance needs it (caps).
    return_to_rest:
        Ramp to the rest pose ``hold_duration`` after a stream stops. False (default): hold the
        pose until the next command. Never before the first command.
    estop_mode:
        ``"hold"`` (keep the pose at the e-stop with the normal gains) or ``"damp"`` (kp = 0,
        kd = ``damp_kd_scale`` x kd, position target = measured).
    resume_duration:
        When commands (re)start after HOLD, REST or a re-arm, the target blends from the held pose
        into the command stream over at least this many seconds (minimum jerk; longer when the
        distance needs it within the caps), so a far command is approached smoothly.
    vel_scale:
        Fraction of the velocity caps (robot.yaml ``caps``) the limiter allows.
    gain_scale:
        The PD gains sent are robot.yaml's ``kp`` x ``gain_scale`` and ``kd`` x its square root
        (the same damping ratio); the damp e-stop's kd is robot.yaml's x ``damp_kd_scale``.
    max_lead:
        Commands stamped more than this far in the future (s) are rejected.
    """

    control_rate: float = 200.0
    interpolation: str = "linear"
    delay: float = 1.0 / 30.0
    command_timeout: float = 0.2
    hold_duration: float = 1.0
    ramp_duration: float = 2.0
    resume_duration: float = 0.5
    estop_mode: str = "hold"
    damp_kd_scale: float = 1.0
    vel_scale: float = 1.0
    gain_scale: float = 1.0
    max_lead: float = 1.0
    return_to_rest: bool = False

    def __post_init__(self) -> None:
        numbers = {f.name: getattr(self, f.name) for f in fields(self) if f.type == "float"}
        bad = [k for k, v in numbers.items() if not isinstance(v, (int, float)) or not math.isfinite(v)]
        if bad:
            raise ValueError(f"bridge settings must be finite numbers: {bad}")
        if self.control_rate <= 0:
            raise ValueError(f"control_rate must be positive, got {self.control_rate}")
        if self.interpolation not in METHODS:
            raise ValueError(f"interpolation must be one of {METHODS}, got {self.interpolation!r}")
        if self.estop_mode not in ESTOP_MODES:
            raise ValueError(f"estop_mode must be one of {ESTOP_MODES}, got {self.estop_mode!r}")
        if min(self.delay, self.max_lead, self.damp_kd_scale, self.resume_duration) < 0:
            raise ValueError("delay, max_lead, damp_kd_scale and resume_duration must be non-negative")
        for name in ("vel_scale", "gain_scale"):
            if not 0 < getattr(self, name) <= 1:
                raise ValueError(f"{name} must be in (0, 1], got {getattr(self, name)}")
        if self.command_timeout <= 0 or self.hold_duration < 0 or self.ramp_duration <= 0:
            raise ValueError("need command_timeout > 0, hold_duration >= 0, ramp_duration > 0")
        if not isinstance(self.return_to_rest, bool):
            raise ValueError(f"return_to_rest must be true or false, got {self.return_to_rest!r}")

    @classmethod
    def from_mapping(cls, values: dict) -> BridgeConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown bridge setting(s) {unknown}; known: {sorted(known)}")
        return cls(**values)

    @property
    def dt(self) -> float:
        return 1.0 / self.control_rate


@dataclass(frozen=True)
class MotorTargets:
    """Per-joint PD targets in config order: ``tau_motor = kp (q - q_meas) + kd (dq - dq_meas) + tau``."""

    stamp: float
    q: np.ndarray
    dq: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    tau: np.ndarray
    hold: bool
    state: State


class GravityCompensation:
    """Joint torques that hold the robot still against gravity at a pose (MuJoCo ``qfrc_bias``, qvel = 0).

    Parameters
    ----------
    robot:
        A :class:`~robogesture.robot.MujocoRobot` (default: ``RobotConfig.load().mujoco_model()``).
    """

    def __init__(self, robot: MujocoRobot | None = None) -> None:
        import mujoco

        self._mj = mujoco
        self.robot = robot or RobotConfig.load().mujoco_model()
        self.model = self.robot.model
        self.data = mujoco.MjData(self.model)
        self._bias = np.zeros(self.model.nv)

    def __call__(self, q: np.ndarray) -> np.ndarray:
        mj, m, d = self._mj, self.model, self.data
        self.robot.set_q(d, q)
        d.qvel[:] = 0.0
        mj.mj_kinematics(m, d)
        mj.mj_comPos(m, d)
        mj.mj_comVel(m, d)
        mj.mj_rne(m, d, 0, self._bias)
        return self._bias[self.robot.dof_index].copy()


class G1Bridge:
    """Command buffer + watchdog + limiter + gains: the robot-side stage of the pipeline.

    Parameters
    ----------
    cfg:
        Robot config (joint order, limits, velocity limits, gains, rest pose).
    config:
        Bridge settings.
    feedforward:
        ``f(q) -> tau`` (config order), e.g. :class:`GravityCompensation`; ``None`` sends tau = 0.
    estopped:
        Start e-stopped (an e-stop latched before this bridge started): only :meth:`rearm` leaves it.
    """

    def __init__(
        self,
        cfg: RobotConfig | None = None,
        config: BridgeConfig | None = None,
        feedforward: Callable[[np.ndarray], np.ndarray] | None = None,
        estopped: bool = False,
    ) -> None:
        self.cfg = cfg or RobotConfig.load()
        self.config = config or BridgeConfig()
        c = self.config
        self.buffer = CommandBuffer(self.cfg.dim, c.interpolation)
        self.limiter = Limiter(self.cfg.lower, self.cfg.upper, self.cfg.cap_vel, c.dt, c.vel_scale, self.cfg.cap_acc)
        self.watchdog = Watchdog(c.command_timeout, c.hold_duration, c.ramp_duration, c.return_to_rest, estopped)
        self.feedforward = feedforward
        self.accepted = 0
        self.rejected: Counter[str] = Counter()
        self.out_of_limits = 0  # accepted commands with a value outside the joint limits
        self.ticks = 0
        self.clamped_ticks = 0  # ticks where the limiter changed the target
        self.timeouts = 0  # ACTIVE -> HOLD transitions (the command stream stopped or stalled)
        self.last: MotorTargets | None = None
        self._anchor: np.ndarray | None = None  # output when the current state began
        self._state: State | None = None
        self._entered = 0.0  # when the current state began
        self._blend = c.resume_duration  # this ACTIVE stretch's blend-in duration
        self._last_tick: float | None = None

    # ------------------------------------------------------------------ inputs
    @property
    def initialized(self) -> bool:
        return self.limiter.q is not None

    @property
    def state(self) -> State:
        return self.watchdog.state

    def command(self, stamp: float | None, q: np.ndarray, now: float | None = None) -> tuple[bool, str]:
        """Buffer the target ``q`` (config order) for time ``stamp``, received at ``now``.

        Returns ``(accepted, reason)``; rejected commands are counted in ``rejected[reason]`` and
        change nothing. An unset stamp (None, 0) means "now". Values outside the joint limits are
        accepted and clamped by the limiter.
        """
        if now is None:
            now = stamp
        if now is None or not math.isfinite(now):
            return self._reject("bad_time")
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (self.cfg.dim,):
            return self._reject("bad_shape")
        if not np.all(np.isfinite(q)):
            return self._reject("non_finite")
        if stamp is None or stamp <= 0 or not math.isfinite(stamp):
            stamp = now
        if stamp > now + self.config.max_lead:
            return self._reject("future_stamp")
        if stamp < now - self.config.delay - self.config.command_timeout:
            return self._reject("stale_stamp")
        if self.watchdog.state is State.ESTOP:
            return self._reject("estop")
        if np.any(q < self.cfg.lower) or np.any(q > self.cfg.upper):
            self.out_of_limits += 1
        self.buffer.push(stamp, q)
        self.watchdog.command(now)
        self.accepted += 1
        return True, "ok"

    def _reject(self, reason: str) -> tuple[bool, str]:
        self.rejected[reason] += 1
        return False, reason

    def set_estop(self, engaged: bool, now: float) -> bool:
        """The e-stop topic's value; returns True when it latched the e-stop (tick at once then).

        ``False`` never releases it: it only allows :meth:`rearm`.
        """
        changed = self.watchdog.estop(bool(engaged), now)
        if changed and engaged:
            self.buffer.clear()  # nothing queued before the e-stop may play after it
        return changed

    def set_scales(self, vel_scale: float | None = None, gain_scale: float | None = None) -> None:
        """Change ``vel_scale`` / ``gain_scale`` while running (validated; ValueError): from the next tick.

        A lower velocity cap is reached braking within the acceleration cap, never by a jump.
        """
        changes = {k: float(v) for k, v in (("vel_scale", vel_scale), ("gain_scale", gain_scale)) if v is not None}
        self.config = replace(self.config, **changes)
        self.limiter.set_vel_scale(self.config.vel_scale)

    def move_duration(self, a: np.ndarray, b: np.ndarray, minimum: float) -> float:
        """Seconds a minimum-jerk move from ``a`` to ``b`` needs within this bridge's caps."""
        return move_duration(a, b, self.limiter.vel_limit, self.limiter.acc_limit, minimum)

    def _start_blend(self, now: float) -> None:
        """Blend from the anchor into the stream from ``now`` on, as long as the distance needs."""
        c = self.config
        first = self.buffer.sample(now - c.delay)
        self._blend = c.resume_duration
        if first is not None and c.resume_duration > 0:
            self._blend = self.move_duration(self._anchor, first[0], c.resume_duration)

    def resync(self, now: float, q_measured: np.ndarray) -> None:
        """Start again from the measured pose (the joints were someone else's meanwhile, e.g. the
        arms handed back to Unitree's controller); a stream being followed blends in from there."""
        q = np.asarray(q_measured, dtype=np.float64)
        if not self.initialized or q.shape != (self.cfg.dim,) or not np.all(np.isfinite(q)):
            return
        self._anchor = self.limiter.reset(q)
        self._entered = now
        if self.state is State.ACTIVE:
            self._start_blend(now)

    def rearm(self, now: float, q_measured: np.ndarray | None = None) -> tuple[bool, str]:
        """Leave a latched e-stop (only once the topic was cleared); restarts from the measured pose.

        Returns ``(ok, reason)``. After it the bridge holds the pose it commands until the next
        command, which blends in from there: that pose is the measured one after a ``damp`` e-stop
        (damping commands the measured pose every tick), and after a ``hold`` e-stop the held pose,
        which the robot is at up to its tracking error; when the measured pose is further than
        ``REARM_RESYNC_RAD`` from it (the arm was pushed or fell), it restarts from the measured pose.
        """
        ok, reason = self.watchdog.rearm(now)
        if not ok:
            return ok, reason
        self.buffer.clear()
        if self.initialized:
            q = self.limiter.q
            if q_measured is not None and np.all(np.isfinite(q_measured)):
                if np.abs(np.asarray(q_measured, np.float64) - q).max() > REARM_RESYNC_RAD:
                    q = q_measured
            self._anchor = self.limiter.reset(q)
            self._state, self._entered = State.HOLD, now
        return ok, reason

    # ------------------------------------------------------------------ control
    def tick(self, now: float, q_measured: np.ndarray | None = None) -> MotorTargets | None:
        """Targets for control time ``now``; ``None`` until a measured pose has been seen."""
        cfg, c = self.cfg, self.config
        if q_measured is not None:
            q_measured = np.asarray(q_measured, dtype=np.float64)
            if q_measured.shape != (cfg.dim,) or not np.all(np.isfinite(q_measured)):
                q_measured = None
        if not self.initialized:
            if q_measured is None:
                return None
            self._anchor = self.limiter.reset(q_measured)
            self._last_tick = now
        dt = now - self._last_tick if self._last_tick is not None else 0.0
        dt = min(max(dt, 0.0), 2 * c.dt)
        self._last_tick = max(now, self._last_tick)
        state = self.watchdog.update(now)
        if state is not self._state:
            if self._state is State.ACTIVE and state is not State.ESTOP:
                self.timeouts += 1
            if state is State.ESTOP:  # stop the commanded motion at once (braking is the PD's)
                self._anchor = self.limiter.reset(self.limiter.q)
            else:  # from where the motion comes to a stop within the caps (no turning back)
                self._anchor = self.limiter.stopping_point()
            self._entered = now
            if state is State.ACTIVE:
                self._start_blend(now)
            elif state is State.RAMP_TO_REST:
                self.watchdog.set_ramp_duration(self.move_duration(self._anchor, cfg.rest, c.ramp_duration))
        self._state = state

        prev = self.limiter.q.copy()
        kp, kd = cfg.kp * c.gain_scale, cfg.kd * math.sqrt(c.gain_scale)
        if state is State.ESTOP and c.estop_mode == "damp":
            q_out = self.limiter.reset(q_measured if q_measured is not None else prev)
            kp = np.zeros(cfg.dim)
            kd = cfg.kd * c.damp_kd_scale
            dq = np.zeros(cfg.dim)
        else:
            if state is State.ACTIVE:
                t = now - c.delay
                sample = self.buffer.sample(t)
                self.buffer.prune(t)
                target = sample[0] if sample is not None else self._anchor
                if self._blend > 0:
                    s = min_jerk((now - self._entered) / self._blend)
                    target = self._anchor + s * (target - self._anchor)
            elif state in (State.RAMP_TO_REST, State.REST):
                s = self.watchdog.ramp_fraction(now)
                target = self._anchor + s * (cfg.rest - self._anchor)
            else:  # HOLD, ESTOP (hold)
                target = self._anchor
            q_out = self.limiter(target, dt)
            dq = (q_out - prev) / dt if dt > 0 else np.zeros(cfg.dim)
            if self.limiter.clamped.any():
                self.clamped_ticks += 1
        tau = np.zeros(cfg.dim)
        if self.feedforward is not None:
            tau = np.clip(np.asarray(self.feedforward(q_out), dtype=np.float64), -cfg.effort, cfg.effort)
        self.ticks += 1
        self.last = MotorTargets(now, q_out, dq, kp, kd, tau, state is not State.ACTIVE, state)
        return self.last

    def status(self) -> dict[str, object]:
        """Counters for diagnostics."""
        return {
            "state": self.state.value,
            "initialized": self.initialized,
            "commands_accepted": self.accepted,
            "commands_rejected": sum(self.rejected.values()),
            **{f"rejected.{k}": v for k, v in sorted(self.rejected.items())},
            "commands_out_of_limits": self.out_of_limits,
            "buffered_frames": len(self.buffer),
            "ticks": self.ticks,
            "clamped_ticks": self.clamped_ticks,
            "watchdog_timeouts": self.timeouts,
        }
