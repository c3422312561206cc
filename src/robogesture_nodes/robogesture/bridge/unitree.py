"""The real robot's backend: Unitree G1 arm_sdk (``rt/arm_sdk``) and BrainCo hands over Cyclone DDS.

While Unitree's own controller keeps the G1 balanced, the upper body is taken over by publishing
``unitree_hg::msg::dds_::LowCmd_`` on ``rt/arm_sdk`` at about 50 Hz (facts:
shared/robot/G1_BRAINCO_FACTS.md):

- motors 12-14 waist (yaw, roll, pitch), 15-21 left arm, 22-28 right arm; ``mode`` 1 enables;
- ``motor_cmd[29].q`` is the arm_sdk blend weight: ramped 0 -> 1 to take over, 1 -> 0 to release;
- ``mode_machine`` is copied from ``rt/lowstate``; the feed-forward torque stays 0 (the robot's
  controller compensates gravity itself);
- ``crc``: Unitree's ``crc32_core`` over the message packed as little-endian 32-bit words,
  ``'<2B2x' + 'B3x5fI' * 35 + '5I'``, without the crc word: CRC-32 with polynomial 0x04C11DB7,
  init 0xFFFFFFFF, no reflection, no final xor, each word fed most significant bit first.

The BrainCo Revo2 hands take ``unitree_go::msg::dds_::MotorCmds_`` with 6 entries on
``rt/brainco/{left,right}/cmd``: q normalised 0 = open .. 1 = closed, dq 1.0 = full speed, channel
order thumb, thumb_aux (rotation), index, middle, ring, pinky. Our 12 hand joints per side map onto
the 6 channels through the coupling data of config/robot.yaml (:class:`HandMapping`).

Cyclone DDS is configured explicitly (the XML that ``CYCLONEDDS_URI`` would carry, passed to the
Domain so an inherited ``CYCLONEDDS_URI`` cannot widen it): loopback only unless the caller sets
``allow_network`` for a real robot's interface. Nothing here starts by itself; the g1_bridge node
creates a :class:`UnitreeBackend` only for ``backend: unitree``.
"""

import struct  # no `from __future__ import annotations`: cyclonedds resolves the IDL hints at runtime
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from cyclonedds.idl import IdlStruct, types
from cyclonedds.idl import annotations as annotate

from robogesture.robot import RobotConfig

NUM_MOTORS = 35  # LowCmd_.motor_cmd entries (29 joints + spares)
BLEND_INDEX = 29  # motor_cmd[29].q: arm_sdk blend weight
ENABLE = 1  # MotorCmd_.mode: 1 = enable

# config joint name -> G1 motor index (facts: waist 12-14, left arm 15-21, right arm 22-28)
G1_MOTOR_INDEX: dict[str, int] = {
    "waist_yaw": 12,
    "waist_roll": 13,
    "waist_pitch": 14,
    **{
        f"left_{j}": 15 + k
        for k, j in enumerate(
            ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_roll", "wrist_pitch", "wrist_yaw")
        )
    },
    **{
        f"right_{j}": 22 + k
        for k, j in enumerate(
            ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_roll", "wrist_pitch", "wrist_yaw")
        )
    },
}

BRAINCO_CHANNELS = ("thumb", "thumb_aux", "index", "middle", "ring", "pinky")
# BrainCo channel -> the hand joint (per side) that drives it; the coupled joints follow it
BRAINCO_CHANNEL_JOINT = {
    "thumb": "thumb_proximal",
    "thumb_aux": "thumb_metacarpal",
    "index": "index_proximal",
    "middle": "middle_proximal",
    "ring": "ring_proximal",
    "pinky": "pinky_proximal",
}
SIDES = ("left", "right")

TOPIC_ARM_SDK = "rt/arm_sdk"
TOPIC_LOWSTATE = "rt/lowstate"
TOPIC_HAND_CMD = "rt/brainco/{side}/cmd"
TOPIC_HAND_STATE = "rt/brainco/{side}/state"

LOWCMD_FORMAT = "<2B2x" + "B3x5fI" * NUM_MOTORS + "5I"
LOWCMD_SIZE = struct.calcsize(LOWCMD_FORMAT)  # 1004 bytes = 251 words, the last one is the crc
CRC32_POLY = 0x04C11DB7
CRC32_INIT = 0xFFFFFFFF


# ---------------------------------------------------------------------------------------------- IDL
# Field layouts of Unitree's public IDL (unitree_hg / unitree_go, @final structs).
@dataclass
@annotate.final
@annotate.autoid("sequential")
class HgMotorCmd_(IdlStruct, typename="unitree_hg::msg::dds_::MotorCmd_"):
    mode: types.uint8 = 0
    q: types.float32 = 0.0
    dq: types.float32 = 0.0
    tau: types.float32 = 0.0
    kp: types.float32 = 0.0
    kd: types.float32 = 0.0
    reserve: types.uint32 = 0


@dataclass
@annotate.final
@annotate.autoid("sequential")
class LowCmd_(IdlStruct, typename="unitree_hg::msg::dds_::LowCmd_"):
    mode_pr: types.uint8 = 0
    mode_machine: types.uint8 = 0
    motor_cmd: types.array[HgMotorCmd_, NUM_MOTORS] = field(
        default_factory=lambda: [HgMotorCmd_() for _ in range(NUM_MOTORS)]
    )
    reserve: types.array[types.uint32, 4] = field(default_factory=lambda: [0, 0, 0, 0])
    crc: types.uint32 = 0


@dataclass
@annotate.final
@annotate.autoid("sequential")
class HgIMUState_(IdlStruct, typename="unitree_hg::msg::dds_::IMUState_"):
    quaternion: types.array[types.float32, 4] = field(default_factory=lambda: [1.0, 0.0, 0.0, 0.0])
    gyroscope: types.array[types.float32, 3] = field(default_factory=lambda: [0.0] * 3)
    accelerometer: types.array[types.float32, 3] = field(default_factory=lambda: [0.0] * 3)
    rpy: types.array[types.float32, 3] = field(default_factory=lambda: [0.0] * 3)
    temperature: types.int16 = 0


@dataclass
@annotate.final
@annotate.autoid("sequential")
class HgMotorState_(IdlStruct, typename="unitree_hg::msg::dds_::MotorState_"):
    mode: types.uint8 = 0
    q: types.float32 = 0.0
    dq: types.float32 = 0.0
    ddq: types.float32 = 0.0
    tau_est: types.float32 = 0.0
    temperature: types.array[types.int16, 2] = field(default_factory=lambda: [0, 0])
    vol: types.float32 = 0.0
    sensor: types.array[types.uint32, 2] = field(default_factory=lambda: [0, 0])
    motorstate: types.uint32 = 0
    reserve: types.array[types.uint32, 4] = field(default_factory=lambda: [0] * 4)


@dataclass
@annotate.final
@annotate.autoid("sequential")
class LowState_(IdlStruct, typename="unitree_hg::msg::dds_::LowState_"):
    version: types.array[types.uint32, 2] = field(default_factory=lambda: [0, 0])
    mode_pr: types.uint8 = 0
    mode_machine: types.uint8 = 0
    tick: types.uint32 = 0
    imu_state: HgIMUState_ = field(default_factory=HgIMUState_)
    motor_state: types.array[HgMotorState_, NUM_MOTORS] = field(
        default_factory=lambda: [HgMotorState_() for _ in range(NUM_MOTORS)]
    )
    wireless_remote: types.array[types.uint8, 40] = field(default_factory=lambda: [0] * 40)
    reserve: types.array[types.uint32, 4] = field(default_factory=lambda: [0] * 4)
    crc: types.uint32 = 0


@dataclass
@annotate.final
@annotate.autoid("sequential")
class GoMotorCmd_(IdlStruct, typename="unitree_go::msg::dds_::MotorCmd_"):
    mode: types.uint8 = 0
    q: types.float32 = 0.0
    dq: types.float32 = 0.0
    tau: types.float32 = 0.0
    kp: types.float32 = 0.0
    kd: types.float32 = 0.0
    reserve: types.array[types.uint32, 3] = field(default_factory=lambda: [0, 0, 0])


@dataclass
@annotate.final
@annotate.autoid("sequential")
class MotorCmds_(IdlStruct, typename="unitree_go::msg::dds_::MotorCmds_"):
    cmds: types.sequence[GoMotorCmd_] = field(default_factory=list)


@dataclass
@annotate.final
@annotate.autoid("sequential")
class GoMotorState_(IdlStruct, typename="unitree_go::msg::dds_::MotorState_"):
    mode: types.uint8 = 0
    q: types.float32 = 0.0
    dq: types.float32 = 0.0
    ddq: types.float32 = 0.0
    tau_est: types.float32 = 0.0
    q_raw: types.float32 = 0.0
    dq_raw: types.float32 = 0.0
    ddq_raw: types.float32 = 0.0
    temperature: types.uint8 = 0
    lost: types.uint32 = 0
    reserve: types.array[types.uint32, 2] = field(default_factory=lambda: [0, 0])


@dataclass
@annotate.final
@annotate.autoid("sequential")
class MotorStates_(IdlStruct, typename="unitree_go::msg::dds_::MotorStates_"):
    states: types.sequence[GoMotorState_] = field(default_factory=list)


# ---------------------------------------------------------------------------------------------- CRC
def _crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        c = byte << 24
        for _ in range(8):
            c = ((c << 1) ^ CRC32_POLY) if c & 0x80000000 else (c << 1)
            c &= 0xFFFFFFFF
        table.append(c)
    return tuple(table)


_CRC_TABLE = _crc_table()


def crc32_bytes(data: bytes, crc: int = CRC32_INIT) -> int:
    """MSB-first CRC-32 (poly 0x04C11DB7, no reflection, no final xor) of a byte string."""
    table = _CRC_TABLE
    for b in data:
        crc = ((crc << 8) & 0xFFFFFFFF) ^ table[(crc >> 24) ^ b]
    return crc


def crc32_core(words: Iterable[int]) -> int:
    """Unitree's ``crc32_core``: the CRC above over 32-bit words, each fed most significant bit first.

    Feeding a word MSB first is feeding its big-endian bytes in order, so the byte table applies.
    """
    w = np.asarray(list(words) if not isinstance(words, np.ndarray) else words, dtype=np.uint32)
    return crc32_bytes(w.astype(">u4").tobytes())


def pack_lowcmd(msg: LowCmd_) -> bytes:
    """``msg`` as the robot's C struct: ``'<2B2x' + 'B3x5fI' * 35 + '5I'`` (1004 bytes)."""
    if len(msg.motor_cmd) != NUM_MOTORS or len(msg.reserve) != 4:
        raise ValueError(f"LowCmd_ needs {NUM_MOTORS} motor_cmd entries and 4 reserve words")
    values: list[float | int] = [msg.mode_pr, msg.mode_machine]
    for m in msg.motor_cmd:
        values += [m.mode, m.q, m.dq, m.tau, m.kp, m.kd, m.reserve]
    values += [*msg.reserve, msg.crc]
    return struct.pack(LOWCMD_FORMAT, *values)


def lowcmd_crc(msg: LowCmd_) -> int:
    """The crc word the robot expects for ``msg`` (its own crc field is ignored)."""
    words = np.frombuffer(pack_lowcmd(msg), dtype="<u4")
    return crc32_core(words[:-1])


# ---------------------------------------------------------------------------------------------- hands
class HandMapping:
    """12 hand joints per side <-> the 6 BrainCo channels, from robot.yaml's coupling data.

    A channel's value is its driver joint normalised by the driver's range, ``(q - lower) /
    (upper - lower)`` clipped to [0, 1] (0 open, 1 closed on both hands). The driver angle is the
    least-squares fit of the driver and its coupled followers (``q_f = ratio q_d``):
    ``q_d = (q_d + sum r q_f) / (1 + sum r^2)``, exact for coupled poses (a follower that sits where
    the coupling puts it, clipped at its limit or not, counts as ``r q_d``) and the best single
    closure for a pose the real hand cannot form.
    """

    def __init__(self, cfg: RobotConfig) -> None:
        self.cfg = cfg
        self.driver: dict[str, np.ndarray] = {}
        self.followers: dict[str, list[list[tuple[int, float]]]] = {}
        for side in SIDES:
            idx = [cfg.index(f"{side}_{BRAINCO_CHANNEL_JOINT[ch]}") for ch in BRAINCO_CHANNELS]
            self.driver[side] = np.array(idx, dtype=np.intp)
            self.followers[side] = [
                [(cfg.index(c.joint), c.ratio) for c in cfg.couplings if c.of == cfg.joint_names[d]] for d in idx
            ]
        hand = set(cfg.hand_indices.tolist())
        covered = {i for s in SIDES for i in self.driver[s]} | {
            i for s in SIDES for fl in self.followers[s] for i, _ in fl
        }
        if covered != hand:
            missing = sorted(cfg.joint_names[i] for i in hand - covered)
            raise ValueError(f"hand joints not reached by any BrainCo channel: {missing}")

    def to_channels(self, q: np.ndarray, side: str) -> np.ndarray:
        """The 6 channel values in [0, 1] of ``side`` for config-order pose ``q``."""
        q = np.asarray(q, dtype=np.float64)
        lower, upper = self.cfg.lower, self.cfg.upper
        out = np.empty(len(BRAINCO_CHANNELS))
        for k, (d, fl) in enumerate(zip(self.driver[side], self.followers[side], strict=True)):
            num, den = q[d], 1.0
            for i, r in fl:
                coupled = r * q[d]
                # a follower where the coupling puts it (also when clipped at its limit) agrees with
                # the driver; only a disagreeing one moves the fit
                qi = coupled if abs(np.clip(coupled, lower[i], upper[i]) - q[i]) <= 1e-9 else q[i]
                num += r * qi
                den += r * r
            out[k] = (num / den - lower[d]) / (upper[d] - lower[d])
        return np.clip(np.nan_to_num(out, nan=0.0), 0.0, 1.0)

    def from_channels(self, channels: Sequence[float], side: str, q: np.ndarray) -> np.ndarray:
        """Copy of ``q`` with ``side``'s hand joints set from 6 channel values (followers coupled)."""
        q = np.array(q, dtype=np.float64, copy=True)
        c = np.clip(np.nan_to_num(np.asarray(channels, dtype=np.float64), nan=0.0), 0.0, 1.0)
        for k, (d, fl) in enumerate(zip(self.driver[side], self.followers[side], strict=True)):
            q[d] = self.cfg.lower[d] + c[k] * (self.cfg.upper[d] - self.cfg.lower[d])
            for i, r in fl:
                q[i] = np.clip(r * q[d], self.cfg.lower[i], self.cfg.upper[i])
        return q


# ---------------------------------------------------------------------------------------------- messages
def build_lowcmd(
    cfg: RobotConfig,
    q: np.ndarray,
    dq: np.ndarray,
    kp: np.ndarray,
    kd: np.ndarray,
    weight: float,
    mode_machine: int = 0,
) -> LowCmd_:
    """The arm_sdk LowCmd_ for config-order targets; tau = 0, crc filled in."""
    msg = LowCmd_(mode_pr=0, mode_machine=int(mode_machine) & 0xFF)
    for name, motor in G1_MOTOR_INDEX.items():
        i = cfg.index(name)
        msg.motor_cmd[motor] = HgMotorCmd_(
            mode=ENABLE, q=float(q[i]), dq=float(dq[i]), tau=0.0, kp=float(kp[i]), kd=float(kd[i])
        )
    msg.motor_cmd[BLEND_INDEX] = HgMotorCmd_(q=float(min(max(weight, 0.0), 1.0)))
    msg.crc = lowcmd_crc(msg)
    return msg


def build_hand_cmd(channels: np.ndarray, speed: float = 1.0) -> MotorCmds_:
    """BrainCo command: 6 entries, q = channel value (0 open .. 1 closed), dq = speed (1 = max)."""
    speed = float(min(max(speed, 0.0), 1.0))
    return MotorCmds_(cmds=[GoMotorCmd_(q=float(c), dq=speed) for c in channels])


def cyclonedds_config(interface: str = "lo", allow_network: bool = False) -> str:
    """Cyclone DDS XML pinning every participant to one network interface (loopback by default)."""
    loopback = interface in ("lo", "127.0.0.1", "localhost")
    if not loopback and not allow_network:
        raise ValueError(
            f"refusing DDS interface {interface!r}: the unitree backend talks over loopback unless "
            "allow_network is set explicitly (only on the robot's own network)"
        )
    if not interface.replace(".", "").replace("-", "").replace("_", "").isalnum():
        raise ValueError(f"bad network interface name {interface!r}")
    attr = "address" if interface.replace(".", "").isdigit() else "name"
    if interface == "localhost":
        attr, interface = "address", "127.0.0.1"
    return (
        '<CycloneDDS><Domain Id="any"><General><Interfaces>'
        f'<NetworkInterface {attr}="{interface}"/>'
        "</Interfaces></General></Domain></CycloneDDS>"
    )


# ---------------------------------------------------------------------------------------------- backend
@dataclass
class UnitreeSettings:
    """``unitree.*`` parameters of the g1_bridge node."""

    dds_domain: int = 0
    interface: str = "lo"
    allow_network: bool = False
    takeover_duration: float = 3.0  # s, blend weight 0 -> 1
    release_duration: float = 2.0  # s, blend weight 1 -> 0
    hand_speed: float = 1.0  # BrainCo dq (1 = max speed)
    lowstate_timeout: float = 0.5  # s: older rt/lowstate counts as absent
    hand_state_wait: float = 1.0  # s after the first rt/lowstate to wait for both BrainCo states

    def __post_init__(self) -> None:
        if not 0 <= int(self.dds_domain) <= 232:
            raise ValueError(f"dds_domain must be 0..232, got {self.dds_domain}")
        if self.takeover_duration <= 0 or self.release_duration <= 0 or self.lowstate_timeout <= 0:
            raise ValueError("takeover_duration, release_duration and lowstate_timeout must be positive")
        if self.hand_state_wait < 0:
            raise ValueError(f"hand_state_wait must be >= 0, got {self.hand_state_wait}")
        if not 0 < self.hand_speed <= 1:
            raise ValueError(f"hand_speed must be in (0, 1], got {self.hand_speed}")


class UnitreeBackend:
    """Publishes bridge targets to a G1 (``rt/arm_sdk``) and its BrainCo hands; reads their state.

    Call :meth:`poll` each tick, :meth:`measured_q` for the bridge's measured pose, :meth:`send`
    with the bridge's targets, :meth:`begin_release` on shutdown and keep calling :meth:`send`
    until :attr:`released`.
    """

    def __init__(
        self, cfg: RobotConfig, settings: UnitreeSettings | None = None, clock: Callable[[], float] = time.monotonic
    ) -> None:
        from cyclonedds.domain import Domain, DomainParticipant
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        self.cfg = cfg
        self.settings = s = settings or UnitreeSettings()
        self.hands = HandMapping(cfg)
        self._domain = Domain(int(s.dds_domain), cyclonedds_config(s.interface, s.allow_network))
        self._dp = DomainParticipant(int(s.dds_domain))
        self._arm_writer = DataWriter(self._dp, Topic(self._dp, TOPIC_ARM_SDK, LowCmd_))
        self._hand_writers = {
            side: DataWriter(self._dp, Topic(self._dp, TOPIC_HAND_CMD.format(side=side), MotorCmds_)) for side in SIDES
        }
        self._lowstate_reader = DataReader(self._dp, Topic(self._dp, TOPIC_LOWSTATE, LowState_))
        self._hand_readers = {
            side: DataReader(self._dp, Topic(self._dp, TOPIC_HAND_STATE.format(side=side), MotorStates_))
            for side in SIDES
        }
        self._body = np.array([cfg.index(n) for n in G1_MOTOR_INDEX], dtype=np.intp)
        self._motor = np.array(list(G1_MOTOR_INDEX.values()), dtype=np.intp)
        self.mode_machine = 0
        self.lowstate_at: float | None = None
        self.first_lowstate_at: float | None = None
        self._body_q: np.ndarray | None = None
        self._hand_c: dict[str, np.ndarray | None] = {side: None for side in SIDES}
        self._clock = clock  # the blend ramps run on wall time, also when ROS runs on sim time
        self.weight = 0.0
        self.releasing = False  # shutting down: hand the arms back for good
        self.owned = True  # the arms are wanted (weight ramps to 1); False: ramp to 0, e.g. rt/lowstate stale
        self._last_send: float | None = None
        self.sent = 0
        self.last_lowcmd: LowCmd_ | None = None

    # ------------------------------------------------------------------ state
    def poll(self, now: float) -> None:
        """Read the newest ``rt/lowstate`` and BrainCo states (non-blocking)."""
        # a writer leaving arrives as an InvalidSample (no data): only real samples count
        states = [m for m in self._lowstate_reader.take(N=64) if isinstance(m, LowState_)]
        if states:
            ls = states[-1]
            self.mode_machine = int(ls.mode_machine)
            self._body_q = np.array([ls.motor_state[m].q for m in self._motor], dtype=np.float64)
            self.lowstate_at = now
            if self.first_lowstate_at is None:
                self.first_lowstate_at = now
        for side, reader in self._hand_readers.items():
            hs = [m for m in reader.take(N=64) if isinstance(m, MotorStates_)]
            if hs and len(hs[-1].states) >= len(BRAINCO_CHANNELS):
                self._hand_c[side] = np.array([st.q for st in hs[-1].states[: len(BRAINCO_CHANNELS)]])

    def lowstate_fresh(self, now: float) -> bool:
        return self.lowstate_at is not None and now - self.lowstate_at <= self.settings.lowstate_timeout

    def waiting_for_hands(self, now: float) -> bool:
        """True while a BrainCo state is missing and ``hand_state_wait`` since the first rt/lowstate has not passed.

        The bridge starts by holding the measured pose: commanding a hand before its state arrived
        would send it to the rest pose it may not be in. After the wait the arms are taken over; a
        hand that never reported is never commanded (:meth:`send`; ``unitree.hand_state`` and
        ``unitree.hands_commanded`` on /diagnostics name the hands).
        """
        missing = any(c is None for c in self._hand_c.values())
        return missing and (
            self.first_lowstate_at is None or now - self.first_lowstate_at < self.settings.hand_state_wait
        )

    def measured_q_any(self) -> np.ndarray | None:
        """The last measured pose, however old (None before the first rt/lowstate)."""
        if self._body_q is None or not np.all(np.isfinite(self._body_q)):
            return None
        q = self.cfg.rest.copy()
        q[self._body] = self._body_q
        for side in SIDES:
            if self._hand_c[side] is not None:
                q = self.hands.from_channels(self._hand_c[side], side, q)
        return q

    def measured_q(self, now: float) -> np.ndarray | None:
        """Config-order measured pose from ``rt/lowstate`` (hands from BrainCo state, else rest)."""
        if not self.lowstate_fresh(now) or self.waiting_for_hands(now):
            return None
        return self.measured_q_any()

    # ------------------------------------------------------------------ commands
    @property
    def released(self) -> bool:
        return self.releasing and self.weight <= 0.0

    @property
    def handed_back(self) -> bool:
        """The arms are Unitree's controller's: weight 0, not wanted."""
        return not self.owned and self.weight <= 0.0

    def begin_release(self) -> None:
        """Start ramping the blend weight back to 0 for good (shutdown: hand the arms back)."""
        self.releasing = True
        self.owned = False

    def set_owned(self, owned: bool) -> bool:
        """Want the arms (weight ramps to 1) or not (ramps to 0, holding); True when it changed.

        Never takes the arms again once :meth:`begin_release` was called.
        """
        owned = bool(owned) and not self.releasing
        changed = owned != self.owned
        self.owned = owned
        return changed

    def send(self, targets, now: float) -> LowCmd_:
        """Publish one LowCmd_ (and both hand commands) for bridge targets (``now``: their stamp)."""
        s = self.settings
        wall = self._clock()
        dt = 0.0 if self._last_send is None else max(0.0, wall - self._last_send)
        self._last_send = wall
        if not self.owned:
            self.weight = max(0.0, self.weight - dt / s.release_duration)
        else:
            self.weight = min(1.0, self.weight + dt / s.takeover_duration)
        msg = build_lowcmd(self.cfg, targets.q, targets.dq, targets.kp, targets.kd, self.weight, self.mode_machine)
        self._arm_writer.write(msg)
        if self.owned:
            for side, writer in self._hand_writers.items():
                if self._hand_c[side] is not None:  # a hand that never reported its state is left alone
                    writer.write(build_hand_cmd(self.hands.to_channels(targets.q, side), s.hand_speed))
        self.sent += 1
        self.last_lowcmd = msg
        return msg

    def status(self, now: float) -> dict[str, object]:
        return {
            "unitree.blend_weight": self.weight,
            "unitree.releasing": self.releasing,
            "unitree.owned": self.owned,
            "unitree.lowstate_fresh": self.lowstate_fresh(now),
            "unitree.mode_machine": self.mode_machine,
            "unitree.sent": self.sent,
            "unitree.hand_state": ",".join(side for side in SIDES if self._hand_c[side] is not None) or "none",
            "unitree.hands_commanded": ",".join(side for side in SIDES if self._hand_c[side] is not None and self.owned)
            or "none",
        }

    def close(self) -> None:
        """Drop the DDS entities (the participant deletes its readers and writers)."""
        for name in ("_arm_writer", "_hand_writers", "_lowstate_reader", "_hand_readers", "_dp", "_domain"):
            if hasattr(self, name):
                delattr(self, name)
