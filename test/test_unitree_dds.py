"""The g1_bridge's unitree backend over real Cyclone DDS on loopback, as the robot would see it.

The installed g1_bridge runs with ``backend:=unitree`` on a DDS domain of this test. The test plays
the robot: it publishes ``rt/lowstate`` and a BrainCo hand state, and subscribes to ``rt/arm_sdk``
and ``rt/brainco/{left,right}/cmd`` with IDL types declared HERE from Unitree's public IDL (so a
wrong layout in the backend cannot match itself). It checks the mode bytes, the motor index map,
q/kp/kd/tau, the blend-weight ramp in and out over successive messages, the BrainCo channels,
and every message's crc against an independent bit-by-bit reference of Unitree's crc32_core.
"""

# no `from __future__ import annotations`: cyclonedds resolves the IDL type hints at runtime
import os
import random
import signal
import struct
import subprocess
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
cyclonedds = pytest.importorskip("cyclonedds")
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.idl import IdlStruct, types
from cyclonedds.idl import annotations as annotate
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState

from robogesture.robot import RobotConfig

pytestmark = [pytest.mark.ros, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[1]
BRIDGE_EXE = REPO / "install/robogesture_nodes/lib/robogesture_nodes/g1_bridge"
LOOPBACK = (
    '<CycloneDDS><Domain Id="any"><General><Interfaces><NetworkInterface name="lo"/></Interfaces></General>'
    "</Domain></CycloneDDS>"
)
TAKEOVER, RELEASE = 1.0, 0.6


# ---------------------------------------------------------------------------------------------- the robot's IDL
# Unitree's public unitree_hg / unitree_go IDL (the facts give LowCmd_'s layout); declared here,
# independently of robogesture.bridge.unitree.
@dataclass
@annotate.final
@annotate.autoid("sequential")
class RobotMotorCmd(IdlStruct, typename="unitree_hg::msg::dds_::MotorCmd_"):
    mode: types.uint8
    q: types.float32
    dq: types.float32
    tau: types.float32
    kp: types.float32
    kd: types.float32
    reserve: types.uint32


@dataclass
@annotate.final
@annotate.autoid("sequential")
class RobotLowCmd(IdlStruct, typename="unitree_hg::msg::dds_::LowCmd_"):
    mode_pr: types.uint8
    mode_machine: types.uint8
    motor_cmd: types.array[RobotMotorCmd, 35]
    reserve: types.array[types.uint32, 4]
    crc: types.uint32


@dataclass
@annotate.final
@annotate.autoid("sequential")
class RobotIMU(IdlStruct, typename="unitree_hg::msg::dds_::IMUState_"):
    quaternion: types.array[types.float32, 4]
    gyroscope: types.array[types.float32, 3]
    accelerometer: types.array[types.float32, 3]
    rpy: types.array[types.float32, 3]
    temperature: types.int16


@dataclass
@annotate.final
@annotate.autoid("sequential")
class RobotMotorState(IdlStruct, typename="unitree_hg::msg::dds_::MotorState_"):
    mode: types.uint8
    q: types.float32
    dq: types.float32
    ddq: types.float32
    tau_est: types.float32
    temperature: types.array[types.int16, 2]
    vol: types.float32
    sensor: types.array[types.uint32, 2]
    motorstate: types.uint32
    reserve: types.array[types.uint32, 4]


@dataclass
@annotate.final
@annotate.autoid("sequential")
class RobotLowState(IdlStruct, typename="unitree_hg::msg::dds_::LowState_"):
    version: types.array[types.uint32, 2]
    mode_pr: types.uint8
    mode_machine: types.uint8
    tick: types.uint32
    imu_state: RobotIMU
    motor_state: types.array[RobotMotorState, 35]
    wireless_remote: types.array[types.uint8, 40]
    reserve: types.array[types.uint32, 4]
    crc: types.uint32


@dataclass
@annotate.final
@annotate.autoid("sequential")
class HandMotorCmd(IdlStruct, typename="unitree_go::msg::dds_::MotorCmd_"):
    mode: types.uint8
    q: types.float32
    dq: types.float32
    tau: types.float32
    kp: types.float32
    kd: types.float32
    reserve: types.array[types.uint32, 3]


@dataclass
@annotate.final
@annotate.autoid("sequential")
class HandCmds(IdlStruct, typename="unitree_go::msg::dds_::MotorCmds_"):
    cmds: types.sequence[HandMotorCmd] = field(default_factory=list)


@dataclass
@annotate.final
@annotate.autoid("sequential")
class HandMotorState(IdlStruct, typename="unitree_go::msg::dds_::MotorState_"):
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
class HandStates(IdlStruct, typename="unitree_go::msg::dds_::MotorStates_"):
    states: types.sequence[HandMotorState] = field(default_factory=list)


def lowstate(q_motor: dict[int, float], mode_machine: int, tick: int) -> RobotLowState:
    def motor(i: int) -> RobotMotorState:
        return RobotMotorState(
            mode=1,
            q=q_motor.get(i, 0.0),
            dq=0.0,
            ddq=0.0,
            tau_est=0.0,
            temperature=[30, 30],
            vol=48.0,
            sensor=[0, 0],
            motorstate=0,
            reserve=[0] * 4,
        )

    return RobotLowState(
        version=[1, 0],
        mode_pr=0,
        mode_machine=mode_machine,
        tick=tick,
        imu_state=RobotIMU([1.0, 0, 0, 0], [0.0] * 3, [0, 0, 9.81], [0.0] * 3, 30),
        motor_state=[motor(i) for i in range(35)],
        wireless_remote=[0] * 40,
        reserve=[0] * 4,
        crc=0,
    )


# ---------------------------------------------------------------------------------------------- reference CRC
def ref_crc32_core(words) -> int:
    """Unitree's crc32_core, bit by bit: each 32-bit word MSB first, poly 0x04C11DB7, init 0xFFFFFFFF."""
    crc = 0xFFFFFFFF
    for w in words:
        for bit in range(31, -1, -1):
            top = crc & 0x80000000
            crc = (crc << 1) & 0xFFFFFFFF
            if top:
                crc ^= 0x04C11DB7
            if (w >> bit) & 1:
                crc ^= 0x04C11DB7
    return crc


def ref_crc(msg: RobotLowCmd) -> int:
    fmt = "<2B2x" + "B3x5fI" * 35 + "4I"  # the C struct without its crc word
    vals = [msg.mode_pr, msg.mode_machine]
    for m in msg.motor_cmd:
        vals += [m.mode, m.q, m.dq, m.tau, m.kp, m.kd, m.reserve]
    raw = struct.pack(fmt, *vals, *msg.reserve)
    return ref_crc32_core(struct.unpack(f"<{len(raw) // 4}I", raw))


# ---------------------------------------------------------------------------------------------- the test
MOTORS = {"waist_yaw": 12, "waist_roll": 13, "waist_pitch": 14} | {
    f"{side}_{j}": base + k
    for side, base in (("left", 15), ("right", 22))
    for k, j in enumerate(
        ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_roll", "wrist_pitch", "wrist_yaw")
    )
}
CHANNEL_JOINTS = [
    ("thumb_proximal", 1.0472),
    ("thumb_metacarpal", 1.5184),
    ("index_proximal", 1.4661),
    ("middle_proximal", 1.4661),
    ("ring_proximal", 1.4661),
    ("pinky_proximal", 1.4661),
]


class Robot:
    """The test's side of DDS: publishes the robot's state, records what the bridge sends."""

    def __init__(self, domain: int, q_motor: dict[int, float], hand_left: list[float], mode_machine: int):
        self.domain = Domain(domain, LOOPBACK)
        dp = self.dp = DomainParticipant(domain)
        self.arm = DataReader(dp, Topic(dp, "rt/arm_sdk", RobotLowCmd))
        self.hands = {s: DataReader(dp, Topic(dp, f"rt/brainco/{s}/cmd", HandCmds)) for s in ("left", "right")}
        self.state_writer = DataWriter(dp, Topic(dp, "rt/lowstate", RobotLowState))
        self.hand_writer = DataWriter(dp, Topic(dp, "rt/brainco/left/state", HandStates))
        self.q_motor, self.hand_left, self.mode_machine = q_motor, hand_left, mode_machine
        self.lowcmds: list[RobotLowCmd] = []
        self.hand_cmds: dict[str, list[HandCmds]] = {"left": [], "right": []}
        self._stop = threading.Event()
        self.silent = threading.Event()  # set: the robot's state stops (a cable, a crashed service)
        self._thread: threading.Thread | None = None

    def start_state(self) -> None:
        def loop():
            tick = 0
            while not self._stop.is_set():
                if self.silent.is_set():
                    self._stop.wait(0.01)
                    continue
                self.state_writer.write(lowstate(self.q_motor, self.mode_machine, tick))
                self.hand_writer.write(HandStates(states=[HandMotorState(q=c) for c in self.hand_left]))
                tick += 1
                self._stop.wait(0.01)  # 100 Hz

        self._thread = threading.Thread(target=loop, daemon=True)
        self._thread.start()

    def poll(self) -> None:
        # a writer leaving shows up as an InvalidSample (no data): skip those
        self.lowcmds += [m for m in self.arm.take(N=256) if isinstance(m, RobotLowCmd)]
        for side, reader in self.hands.items():
            self.hand_cmds[side] += [m for m in reader.take(N=256) if isinstance(m, HandCmds)]

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)


def wait_for(cond, timeout: float, what: str, proc: subprocess.Popen, spin=None) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        assert proc.poll() is None or what.startswith("exit"), f"g1_bridge exited ({proc.returncode}) before {what}"
        assert time.monotonic() < deadline, f"timed out after {timeout} s waiting for {what}"
        if spin is not None:
            spin()
        time.sleep(0.005)


def commander(node, pub, msg: JointState, spin):
    """spin(), publishing ``msg`` freshly stamped at 30 Hz on the way."""
    last_pub = [0.0]

    def spin_and_command():
        if time.monotonic() - last_pub[0] > 1 / 30:
            msg.header.stamp = node.get_clock().now().to_msg()
            pub.publish(msg)
            last_pub[0] = time.monotonic()
        spin()

    return spin_and_command


def stop_and_collect(proc: subprocess.Popen, sig: int, robot: Robot, spin) -> list:
    """Send ``sig``, wait for the bridge to exit, and return the LowCmd_ messages sent from then on."""
    n_before = len(robot.lowcmds)
    proc.send_signal(sig)
    wait_for(lambda: proc.poll() is not None, 20, f"exit after signal {sig}", proc, spin)
    for _ in range(20):  # what is still in flight
        spin()
        time.sleep(0.01)
    return robot.lowcmds[n_before:]


def tear_down(proc: subprocess.Popen, robot: Robot, node) -> None:
    if proc.poll() is None:
        proc.kill()
        proc.wait()
    robot.close()
    node.destroy_node()
    rclpy.try_shutdown()


def check_lowcmd(m: RobotLowCmd, cfg: RobotConfig, mode_machine: int) -> None:
    assert m.mode_pr == 0 and m.mode_machine == mode_machine
    assert m.crc == ref_crc(m), "crc differs from the reference crc32_core"
    for name, motor in MOTORS.items():
        c, i = m.motor_cmd[motor], cfg.index(name)
        assert c.mode == 1 and c.tau == 0.0
        assert (c.kp, c.kd) == ((240.0, 6.0) if name.startswith("waist") else (60.0, 1.5)) == (cfg.kp[i], cfg.kd[i])
    for k in (*range(12), *range(30, 35)):
        c = m.motor_cmd[k]
        assert (c.mode, c.q, c.kp, c.kd, c.tau) == (0, 0.0, 0.0, 0.0, 0.0)
    assert m.motor_cmd[29].mode == 0 and 0.0 <= m.motor_cmd[29].q <= 1.0


def body_q(m: RobotLowCmd) -> dict[str, float]:
    return {name: m.motor_cmd[motor].q for name, motor in MOTORS.items()}


def test_unitree_backend_over_dds(tmp_path):
    cfg = RobotConfig.load()
    ros_domain = int(os.environ["ROS_DOMAIN_ID"])
    domain = random.SystemRandom().choice([d for d in range(1, 100) if d != ros_domain])
    rng = np.random.default_rng(4)
    q_meas = cfg.clip(cfg.rest + rng.uniform(-0.2, 0.2, cfg.dim))  # the robot's pose at takeover
    q_motor = {motor: float(q_meas[cfg.index(name)]) for name, motor in MOTORS.items()}
    hand_left = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    robot = Robot(domain, q_motor, hand_left, mode_machine=5)

    assert BRIDGE_EXE.is_file(), f"{BRIDGE_EXE} is missing: build the workspace with colcon first"
    with open(tmp_path / "g1_bridge.log", "w") as log:  # the child keeps its own descriptor
        proc = subprocess.Popen(
            [
                str(BRIDGE_EXE),
                "--ros-args",
                "--params-file",
                str(REPO / "config/g1_bridge.yaml"),
                "-p",
                "backend:=unitree",
                "-p",
                f"unitree.dds_domain:={domain}",
                "-p",
                "hold_duration:=30.0",
                "-p",
                f"unitree.takeover_duration:={TAKEOVER}",
                "-p",
                f"unitree.release_duration:={RELEASE}",
            ],
            stdout=log,
            stderr=subprocess.STDOUT,
            env=os.environ.copy(),
        )
    rclpy.init()
    node = Node("unitree_probe")
    diag_msgs: list[str] = []
    node.create_subscription(
        DiagnosticArray, "/diagnostics", lambda m: diag_msgs.extend(s.message for s in m.status), 10
    )
    pub = node.create_publisher(JointState, "/robot/joint_cmd", 10)
    joint_states: list[JointState] = []
    node.create_subscription(JointState, "/joint_states", joint_states.append, 10)

    def spin():
        rclpy.spin_once(node, timeout_sec=0)
        robot.poll()

    try:
        # ---- no rt/lowstate: the bridge waits and sends nothing
        wait_for(
            lambda: any("rt/lowstate" in m for m in diag_msgs), 30, "the bridge to wait for rt/lowstate", proc, spin
        )
        assert robot.lowcmds == [] and robot.hand_cmds["left"] == []

        # ---- the robot appears: the bridge takes over, blend weight 0 -> 1, holding the measured pose
        robot.start_state()
        wait_for(lambda: robot.lowcmds and robot.lowcmds[-1].motor_cmd[29].q == 1.0, 15, "the takeover", proc, spin)
        takeover = list(robot.lowcmds)
        weights = [m.motor_cmd[29].q for m in takeover]
        print(f"takeover: {len(takeover)} LowCmd_ messages, weights {weights[0]:.3f} .. {weights[-1]:.3f}")
        assert weights[0] < 0.1 and np.all(np.diff(weights) >= 0) and len(set(weights)) > 10
        for m in takeover:
            check_lowcmd(m, cfg, mode_machine=5)
            q = body_q(m)
            for name in MOTORS:
                assert q[name] == pytest.approx(q_meas[cfg.index(name)], abs=1e-6)  # holds what it measured
        wait_for(lambda: robot.hand_cmds["left"], 5, "left hand commands", proc, spin)
        left = robot.hand_cmds["left"][-1]
        assert len(left.cmds) == 6
        # the measured left hand held from the first command on: the bridge waits for the hand states
        for m in robot.hand_cmds["left"]:
            np.testing.assert_allclose([c.q for c in m.cmds], hand_left, atol=1e-6)
        assert robot.hand_cmds["right"] == []  # the right hand never reported its state: never commanded
        assert all(c.dq == 1.0 for c in left.cmds)  # full speed (unitree.hand_speed)

        # ---- a command: arms and hands move to it (after the resume blend), velocity-limited
        q_cmd = cfg.rest.copy()
        for name, v in (("left_shoulder_pitch", -0.5), ("right_elbow", 1.2), ("waist_yaw", 0.1)):
            q_cmd[cfg.index(name)] = v
        q_cmd[cfg.index("left_index_proximal")] = 1.0
        q_cmd[cfg.index("right_thumb_metacarpal")] = 1.2
        q_cmd = cfg.apply_coupling(q_cmd)
        msg = JointState(name=list(cfg.joint_names), position=q_cmd.tolist())
        n_before = len(robot.lowcmds)
        spin_and_command = commander(node, pub, msg, spin)

        def reached():
            if len(robot.lowcmds) <= n_before:
                return False
            q = body_q(robot.lowcmds[-1])
            return all(abs(q[n] - q_cmd[cfg.index(n)]) < 1e-5 for n in MOTORS)

        wait_for(reached, 15, "LowCmd_ q to reach the commanded pose", proc, spin_and_command)
        moving = robot.lowcmds[n_before:]
        for m in moving:
            check_lowcmd(m, cfg, mode_machine=5)
            assert m.motor_cmd[29].q == 1.0
        steps = np.abs(np.diff([[m.motor_cmd[k].q for k in MOTORS.values()] for m in moving], axis=0))
        assert steps.max() < 37 * 2 / 50 + 1e-6  # never faster than the velocity limits allow
        spin_and_command()
        wait_for(
            lambda: abs(robot.hand_cmds["left"][-1].cmds[2].q - 1.0 / 1.4661) < 1e-5,
            5,
            "the hand channels of the command",
            proc,
            spin_and_command,
        )
        want_left = [q_cmd[cfg.index(f"left_{j}")] / hi for j, hi in CHANNEL_JOINTS]
        np.testing.assert_allclose([c.q for c in robot.hand_cmds["left"][-1].cmds], want_left, atol=1e-5)
        assert robot.hand_cmds["right"] == [], "a hand without state was commanded"
        # the measured pose is republished as /joint_states for other stacks
        spin_and_command()
        wait_for(lambda: joint_states, 5, "/joint_states from the unitree backend", proc, spin_and_command)
        assert list(joint_states[-1].name) == list(cfg.ros_joint_names)
        js_q = np.array(joint_states[-1].position)
        for name in MOTORS:
            assert js_q[cfg.index(name)] == pytest.approx(q_meas[cfg.index(name)], abs=1e-6)

        # ---- rt/lowstate goes stale while commands keep coming: the arms are handed back, holding
        n_before = len(robot.lowcmds)
        robot.silent.set()
        wait_for(
            lambda: len(robot.lowcmds) > n_before and robot.lowcmds[-1].motor_cmd[29].q == 0.0,
            15,
            "the blend weight to ramp down after rt/lowstate stopped",
            proc,
            spin_and_command,
        )
        handing = robot.lowcmds[n_before:]
        w = [m.motor_cmd[29].q for m in handing]
        held = [body_q(m) for m in handing if m.motor_cmd[29].q < 1.0]
        assert np.all(np.diff(w) <= 1e-9) and len(held) > 5, w  # a ramp, not a jump
        assert all(all(h[n] == pytest.approx(held[0][n], abs=1e-6) for n in MOTORS) for h in held)  # holding
        print(f"rt/lowstate stale: weight {w[0]:.2f} -> 0 over {len(held)} LowCmd_ messages, holding")
        # ---- it comes back: taken over again from the measured pose, weight 0 -> 1
        n_before = len(robot.lowcmds)
        robot.silent.clear()
        wait_for(
            lambda: len(robot.lowcmds) > n_before and robot.lowcmds[-1].motor_cmd[29].q == 1.0,
            15,
            "the takeover after rt/lowstate came back",
            proc,
            spin_and_command,
        )
        again = [m for m in robot.lowcmds[n_before:] if 0.0 < m.motor_cmd[29].q < 0.2]
        assert again, "no gradual takeover"
        q0 = body_q(again[0])
        for name in MOTORS:  # the takeover starts where the robot measured itself, not at the old command
            assert q0[name] == pytest.approx(q_meas[cfg.index(name)], abs=0.05)

        # ---- shutdown: the bridge hands the arms back, blend weight 1 -> 0, then exits cleanly
        release = stop_and_collect(proc, signal.SIGINT, robot, spin)
        w = [m.motor_cmd[29].q for m in release]
        print(f"release: {len(release)} LowCmd_ messages, weights {w[0]:.3f} .. {w[-1]:.3f}")
        assert proc.returncode == 0
        assert len(release) > 5 and w[-1] == 0.0 and np.all(np.diff(w) <= 0) and w[0] > 0.5
        for m in release:
            check_lowcmd(m, cfg, mode_machine=5)
        print(f"all {len(robot.lowcmds)} LowCmd_ crc values match the reference crc32_core")
    finally:
        tear_down(proc, robot, node)


def test_unitree_backend_releases_the_arms_when_idle_and_on_sighup(tmp_path):
    """release_on_idle: the stream stops -> hold for hold_duration, then the blend weight ramps 1 -> 0
    while the pose holds; the next command takes the arms over again (0 -> 1). SIGHUP ends the bridge
    like Ctrl-C: weight 1 -> 0, exit 0."""
    cfg = RobotConfig.load()
    ros_domain = int(os.environ["ROS_DOMAIN_ID"])
    domain = random.SystemRandom().choice([d for d in range(1, 100) if d != ros_domain])
    q_meas = cfg.rest.copy()
    robot = Robot(domain, {motor: float(q_meas[cfg.index(n)]) for n, motor in MOTORS.items()}, [0.2] * 6, 5)
    hold = 1.0
    with open(tmp_path / "g1_bridge.log", "w") as log:
        proc = subprocess.Popen(
            [
                str(BRIDGE_EXE),
                "--ros-args",
                "--params-file",
                str(REPO / "config/g1_bridge.yaml"),
                "-p",
                "backend:=unitree",
                "-p",
                f"unitree.dds_domain:={domain}",
                "-p",
                f"hold_duration:={hold}",
                "-p",
                "unitree.release_on_idle:=true",
                "-p",
                f"unitree.takeover_duration:={TAKEOVER}",
                "-p",
                f"unitree.release_duration:={RELEASE}",
            ],
            stdout=log,
            stderr=subprocess.STDOUT,
            env=os.environ.copy(),
        )
    rclpy.init()
    node = Node("unitree_idle_probe")
    pub = node.create_publisher(JointState, "/robot/joint_cmd", 10)
    q_cmd = cfg.rest.copy()
    q_cmd[cfg.index("left_shoulder_pitch")] = -0.3
    msg = JointState(name=list(cfg.joint_names), position=q_cmd.tolist())

    def spin():
        rclpy.spin_once(node, timeout_sec=0)
        robot.poll()

    spin_and_command = commander(node, pub, msg, spin)

    def weight() -> float:
        return robot.lowcmds[-1].motor_cmd[29].q if robot.lowcmds else -1.0

    try:
        robot.start_state()
        wait_for(lambda: weight() == 1.0, 30, "the takeover", proc, spin)
        wait_for(
            lambda: pub.get_subscription_count() >= 1, 10, "the bridge's /robot/joint_cmd subscription", proc, spin
        )
        t_end = time.monotonic() + 2.0
        wait_for(lambda: time.monotonic() > t_end, 5, "commanding for 2 s", proc, spin_and_command)
        assert weight() == 1.0
        # ---- the stream stops: hold, then hand the arms back
        n_before, t_stop = len(robot.lowcmds), time.monotonic()
        wait_for(
            lambda: len(robot.lowcmds) > n_before and weight() == 0.0,
            15,
            "the release after the stream stopped",
            proc,
            spin,
        )
        t_released = time.monotonic()
        idle = robot.lowcmds[n_before:]
        w = np.array([m.motor_cmd[29].q for m in idle])
        ramp = [body_q(m) for m in idle if m.motor_cmd[29].q < 1.0]
        assert np.all(np.diff(w) <= 1e-9) and len(ramp) > 5, w  # a ramp down, never up, never a jump
        assert all(all(r[n] == pytest.approx(ramp[0][n], abs=1e-6) for n in MOTORS) for r in ramp)  # holding
        assert t_released - t_stop >= hold, t_released - t_stop  # not before hold_duration
        print(
            f"idle release: weight 1 -> 0 over {len(ramp)} LowCmd_ messages, {t_released - t_stop:.2f} s after "
            f"the last command"
        )
        # ---- a command again: taken over again, gradually
        n_before = len(robot.lowcmds)
        wait_for(
            lambda: len(robot.lowcmds) > n_before and weight() == 1.0,
            15,
            "the takeover on the next command",
            proc,
            spin_and_command,
        )
        again = [m.motor_cmd[29].q for m in robot.lowcmds[n_before:] if m.motor_cmd[29].q > 0.0]
        assert again[0] < 0.2 and np.all(np.diff(again) >= -1e-9), again[:5]
        # ---- SIGHUP: released like Ctrl-C, clean exit
        w = [m.motor_cmd[29].q for m in stop_and_collect(proc, signal.SIGHUP, robot, spin_and_command)]
        assert proc.returncode == 0 and len(w) > 5 and w[-1] == 0.0 and np.all(np.diff(w) <= 1e-9) and w[0] > 0.5, w
        for m in robot.lowcmds:
            check_lowcmd(m, cfg, mode_machine=5)
    finally:
        tear_down(proc, robot, node)
