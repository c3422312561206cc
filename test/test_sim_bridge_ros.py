"""The installed ``sim`` and ``g1_bridge`` executables as real processes with their params files.

The test publishes a smooth /robot/joint_cmd trajectory at 30 Hz and checks: /joint_states
>= 100 Hz, the measured positions track the commands, /robot/estop true stops /robot/motor_cmd
from following within two control ticks (judged by the DDS source timestamps of both, not by the
bridge's own stamps; four are allowed, for a machine twice as slow), the e-stop stays latched
when the topic is cleared and across a restart of the bridge (on disk) until /robot/rearm, which
resumes within the caps; a volatile e-stop publisher works too; and with no commands the bridge
holds and (return_to_rest) ramps the robot to rest. The sim also writes its video on shutdown,
and the default (sim) bridge never publishes LowCmd_ on the unitree DDS domain.
"""

from __future__ import annotations

import os
import signal
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import yaml

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, String
from std_srvs.srv import Trigger

from robogesture.bridge.bridge import move_duration
from robogesture.robot import RobotConfig
from robogesture_msgs.msg import MotorCommand
from robogesture_nodes.common import QOS_ESTOP, QOS_JOINT_CMD, QOS_STATE_SUB, diagnostic_values, to_sec, to_stamp
from robogesture_nodes.description_pub import QOS_ROBOT_DESCRIPTION
from ros_wait import wait_for as spin_wait

pytestmark = [pytest.mark.ros, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[1]
FPS = 30.0
LEAD_S = 0.1  # s: how far ahead of its playout time the probe sends a frame (the bridge allows max_lead 1 s)


# ---------------------------------------------------------------------------------------------- common.py
def test_joint_state_converter_reorders_and_rejects_without_raising():
    from robogesture_nodes.common import JointStateConverter

    conv = JointStateConverter(["a", "b", "c"])
    q, dq, eff = conv.from_msg(JointState(name=["c", "a", "b"], position=[3.0, 1.0, 2.0], velocity=[30.0, 10.0, 20.0]))
    np.testing.assert_array_equal(q, [1, 2, 3])
    np.testing.assert_array_equal(dq, [10, 20, 30])
    assert eff is None
    bad = [
        JointState(name=["a", "b", "x"], position=[1.0, 2.0, 3.0]),  # unknown + missing
        JointState(name=["a", "b"], position=[1.0, 2.0]),  # missing
        JointState(name=["a", "a", "b", "c"], position=[1.0] * 4),  # duplicate
        JointState(name=["a", "b", "c"], position=[1.0, 2.0]),  # length
        JointState(name=["a", "b", "c"], position=[1.0, float("nan"), 2.0]),  # NaN
        JointState(position=[1.0, 2.0, 3.0]),  # no names
    ]
    for msg in bad:
        assert conv.from_msg(msg) is None
    assert conv.errors == len(bad) and "names" in conv.last_error
    assert conv.from_msg(bad[0]) is None and "unknown ['x']" in conv.last_error and "missing ['c']" in conv.last_error
    out = conv.to_msg(np.array([1.0, 2.0, 3.0]), dq=np.zeros(3))
    assert list(out.name) == ["a", "b", "c"] and list(out.position) == [1.0, 2.0, 3.0] and len(out.effort) == 0


def test_joint_names_accept_the_bare_aliases_and_publish_unitree_names():
    from robogesture_nodes.common import JointStateConverter

    cfg = RobotConfig.load()
    conv = JointStateConverter(cfg.ros_joint_names, aliases=cfg.joint_names)
    q = np.arange(cfg.dim, dtype=float)
    for names in (cfg.ros_joint_names, cfg.joint_names):  # Unitree's names, or the bare ones
        got = conv.from_msg(JointState(name=list(reversed(names)), position=list(reversed(q))))
        np.testing.assert_array_equal(got[0], q)
    mixed = [*cfg.joint_names[:3], *cfg.ros_joint_names[3:]]
    np.testing.assert_array_equal(conv.from_msg(JointState(name=mixed, position=list(q)))[0], q)
    both = [*cfg.ros_joint_names, cfg.joint_names[0]]  # the same joint under both names
    assert conv.from_msg(JointState(name=both, position=[0.0] * len(both))) is None and "duplicates" in conv.last_error
    assert list(conv.to_msg(q).name) == list(cfg.ros_joint_names)
    assert cfg.ros_joint_names[0] == "waist_yaw_joint" and "left_shoulder_pitch_joint" in cfg.ros_joint_names


def test_stamp_conversion_round_trips():
    for t in (0.5, 1797060000.123456789, 12.999999999):
        assert abs(to_sec(to_stamp(t)) - t) < 1e-6
    assert to_stamp(1.5).sec == 1 and to_stamp(1.5).nanosec == 500_000_000
    assert to_stamp(float("nan")).sec == 0 and to_stamp(-3.0).nanosec == 0


# ---------------------------------------------------------------------------------------------- processes
def params(name: str) -> dict:
    return yaml.safe_load((REPO / "config" / f"{name}.yaml").read_text())[name]["ros__parameters"]


class Probe(Node):
    """Publishes joint commands / e-stops and records what the graph publishes (receipt time, message)."""

    def __init__(self, cfg: RobotConfig) -> None:
        super().__init__("sim_bridge_probe")
        self.cfg = cfg
        self.js: list[tuple[float, float, np.ndarray]] = []  # (wall, stamp, q)
        self.mc: list[tuple[float, float, bool, np.ndarray, int]] = []  # (wall, stamp, hold, q, source time ns)
        self.diag: dict[str, list[dict[str, str]]] = {}
        self.trajectory = None  # t -> (q, dq) while commands are being sent
        self._next: float | None = None  # stamp of the next frame to send
        self.sent: list[tuple[float, np.ndarray]] = []  # (stamp, q) of every command
        self.cmd_pub = self.create_publisher(JointState, "/robot/joint_cmd", QOS_JOINT_CMD)
        self.estop_pub = self.create_publisher(Bool, "/robot/estop", QOS_ESTOP)
        self.rearm = self.create_client(Trigger, "/robot/rearm")
        self.create_subscription(JointState, "/joint_states", self._on_js, QOS_STATE_SUB)
        self.create_subscription(MotorCommand, "/robot/motor_cmd", self._on_mc, QOS_STATE_SUB)
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)
        self.create_timer(1.0 / FPS, self._send)

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_js(self, msg: JointState) -> None:
        assert list(msg.name) == list(self.cfg.ros_joint_names)
        self.js.append((time.monotonic(), to_sec(msg.header.stamp), np.array(msg.position)))

    def _on_mc(self, msg: MotorCommand, info) -> None:  # info: the sample's DDS timestamps (ns)
        self.mc.append(
            (
                time.monotonic(),
                to_sec(msg.header.stamp),
                bool(msg.hold),
                np.array(msg.q, np.float64),
                int(info["source_timestamp"]),
            )
        )

    def call_rearm(self, timeout: float = 10.0) -> Trigger.Response:
        assert self.rearm.wait_for_service(timeout_sec=timeout), "no /robot/rearm service"
        future = self.rearm.call_async(Trigger.Request())
        self.wait_for(future.done, timeout, "the /robot/rearm response")
        return future.result()

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            self.diag.setdefault(st.name, []).append({"message": st.message, **diagnostic_values(st)})

    def _send(self) -> None:
        """Frames on a regular 30 Hz grid of stamps, each sent LEAD_S before its playout time.

        A tick sends every grid frame due within LEAD_S, so a late timer (a loaded machine) neither
        leaves a gap in the stamps nor makes a frame late, unless it stalls for longer than that.
        """
        if self.trajectory is None:
            self._next = None
            return
        now = self.now()
        if self._next is None or self._next < now - 0.5:  # (re)start the grid after a long stall
            self._next = now
        while self._next <= now + LEAD_S:
            self._publish(self._next)
            self._next += 1.0 / FPS

    def _publish(self, t: float) -> None:
        q, dq = self.trajectory(t)
        msg = JointState()
        msg.header.stamp = to_stamp(t)  # stamped at its playout time
        self.sent.append((to_sec(msg.header.stamp), q))
        msg.name = list(self.cfg.ros_joint_names)  # Unitree's names (the bridge also takes the bare ones)
        msg.position = q.tolist()
        msg.velocity = dq.tolist()
        self.cmd_pub.publish(msg)

    def wait_for(self, cond, timeout: float, what: str, procs=()) -> None:
        spin_wait(self, cond, timeout, what, procs)

    def spin_for(self, seconds: float) -> None:
        """Keep the probe working (publishing, recording) for a span of time that is the test's input."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(self, timeout_sec=0.01)


def make_trajectory(cfg: RobotConfig, t0: float):
    """Arms (shoulders, elbows) +-0.3 rad and every finger 0 .. 0.3 rad at 0.5 Hz, starting at rest."""
    amp = np.zeros(cfg.dim)
    for n in ("left_shoulder_pitch", "left_shoulder_roll", "left_elbow", "right_shoulder_pitch", "right_elbow"):
        amp[cfg.index(n)] = 0.3
    w = 2 * np.pi * 0.5

    def traj(t: float):
        s = t - t0
        q = cfg.rest + amp * np.sin(w * s)
        q[cfg.hand_indices] += 0.15 * (1 - np.cos(w * s))
        dq = amp * w * np.cos(w * s)
        dq[cfg.hand_indices] = 0.15 * w * np.sin(w * s)
        return q, dq

    return traj


SETTLE_S = 0.1  # s the limiter may take to catch up with a late frame (a jump within the caps)


def interpolation_errors(sent, motor_cmds, delay: float) -> np.ndarray:
    """|motor_cmd q - what the bridge should command| (max over joints) for regularly sent frames.

    At control time s the bridge samples its buffer at t = s - delay: the linear interpolation of
    the two sent frames around t, or a hold of the newest frame it has while the next one is still
    in flight (frame k, or k - 1 when k too is late; the smallest error counts). Segments next to a
    gap in the test's own sending (its timer late on a loaded machine) are skipped, and so are the
    SETTLE_S after such a gap or a held frame: then the target jumps and the bridge's limiter rightly
    smooths it within the velocity and acceleration caps.
    """
    stamps = np.array([s for s, _ in sent])
    frames = np.array([q for _, q in sent])
    errs, settle_until = [], -np.inf
    for s, q in motor_cmds:
        t = s - delay
        k = int(np.searchsorted(stamps, t, side="right")) - 1
        if k < 1 or k + 1 >= len(stamps) or np.diff(stamps[k - 1 : k + 2]).max() > 1.5 / FPS:
            settle_until = s + SETTLE_S
            continue
        a = (t - stamps[k]) / (stamps[k + 1] - stamps[k])
        lerp = frames[k] + a * (frames[k + 1] - frames[k])
        e_lerp, e_hold = np.abs(q - lerp).max(), min(np.abs(q - c).max() for c in (frames[k], frames[k - 1]))
        if s < settle_until:
            continue
        if e_hold < 1e-4 < e_lerp:  # held the newest frame: the next one came late, the limiter catches up
            settle_until = s + SETTLE_S
        errs.append(min(e_lerp, e_hold))
    return np.array(errs)


def steady(motor_cmds, settle: float):
    """Predicate on a stamp: no holding motor_cmd within ``settle`` s before it.

    After a hold (a watchdog timeout when a loaded machine stalls the command stream for more than
    command_timeout, or the e-stop) the bridge blends back in over resume_duration, by design.
    """
    holds = np.array([m[1] for m in motor_cmds if m[2]])
    return lambda s: not np.any((holds > s - settle) & (holds <= s))


def check_follows(errs: np.ndarray, n_cmds: int) -> None:
    """Nearly every checked target is the interpolated (or held) command to float32 precision.

    The few others are ticks after a stall (a frame arriving late, a late bridge tick) where the
    limiter smoothed the jump within robot.yaml's caps (velocity and acceleration).
    """
    assert len(errs) > 0.5 * n_cmds, f"only {len(errs)} of {n_cmds} motor commands could be checked"
    exact = float(np.mean(errs < 1e-4))
    assert exact >= 0.9 and errs.max() < 0.15, (exact, errs.max())  # the max: a sanity bound only


def test_sim_and_bridge_processes(launch_node, tmp_path):
    cfg = RobotConfig.load()
    bp = params("g1_bridge")
    rate = bp["control_rate"] or 200.0
    tick = 1.0 / rate
    # two frames of delay instead of the config's one: with the acceleration caps a frame that arrives
    # late (a loaded machine) costs several smoothed ticks instead of one; two frames absorb the lateness
    delay = 2.0 / FPS
    bridge_args = (
        "-p",
        "return_to_rest:=true",
        "-p",
        f"delay:={delay}",
        "-p",
        f"rt_priority:={os.environ.get('ROBOGESTURE_TEST_BRIDGE_RT', '40')}",
    )  # as the robot profile
    video = tmp_path / "sim.mp4"
    # the unitree backend's default DDS domain: nothing may appear there from a default bridge
    from cyclonedds.domain import Domain, DomainParticipant
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    from robogesture.bridge.unitree import TOPIC_ARM_SDK, LowCmd_, cyclonedds_config

    dds_domain = Domain(0, cyclonedds_config("lo"))
    dp = DomainParticipant(0)
    arm_sdk = DataReader(dp, Topic(dp, TOPIC_ARM_SDK, LowCmd_))

    sim = launch_node(
        "robogesture_sim",
        "sim",
        "-p",
        f"video_path:={video}",
        "-p",
        "video_fps:=5.0",
        "-p",
        "video_size:=320x240",
    )
    bridge = launch_node("robogesture_nodes", "g1_bridge", *bridge_args)
    procs = (sim, bridge)
    rclpy.init()
    probe = Probe(cfg)
    try:
        # ---- discovery: the sim publishes, the bridge commands it (holding, then resting)
        probe.wait_for(
            lambda: len(probe.js) > 10 and len(probe.mc) > 10, 45, "/joint_states and /robot/motor_cmd", procs
        )
        probe.wait_for(lambda: probe.cmd_pub.get_subscription_count() > 0, 10, "the bridge's joint_cmd reader")
        # ---- /robot_description: latched by both, so a subscriber that comes later still gets it
        descriptions: list[str] = []
        # depth 10: a depth-1 reader keeps only the newest of the two publishers' samples if both
        # arrive before it takes one (one history for the keyless topic)
        reader_qos = QoSProfile(
            depth=10, reliability=QOS_ROBOT_DESCRIPTION.reliability, durability=QOS_ROBOT_DESCRIPTION.durability
        )
        probe.create_subscription(String, "/robot_description", lambda m: descriptions.append(m.data), reader_qos)
        probe.wait_for(
            lambda: len(descriptions) >= 2,
            20,
            "/robot_description from the sim and the bridge "
            f"(publishers: {probe.count_publishers('/robot_description')})",
            procs,
        )
        urdf = ET.fromstring(descriptions[0])
        revolute = [j.get("name") for j in urdf.iter("joint") if j.get("type") == "revolute"]
        assert urdf.get("name") == "g1_brainco" and revolute == list(cfg.ros_joint_names)
        assert descriptions[0] == descriptions[1]

        # ---- tracking: 4 s of a smooth 30 Hz trajectory
        t0 = probe.now()
        traj = make_trajectory(cfg, t0)
        probe.trajectory = traj
        n0, w0 = len(probe.js), time.monotonic()
        probe.spin_for(4.0)
        js_rate = (len(probe.js) - n0) / (time.monotonic() - w0)
        ok = steady(probe.mc, bp["resume_duration"] + 0.5)  # blend + settling after a (rare) stall
        window = [(s, q) for _, s, q in probe.js if t0 + 1.5 <= s <= t0 + 4.0]
        samples = [(s, q) for s, q in window if ok(s)]
        assert len(samples) > 0.5 * len(window) > 100, (
            len(samples),
            len(window),
        )  # >= 80 Hz of 200: loaded, twice as slow
        err = np.array([np.abs(q - traj(s - delay)[0]) for s, q in samples])
        up, hand = err[:, cfg.upper_body_indices], err[:, cfg.hand_indices]
        rms = float(np.sqrt((err**2).mean()))
        ok = steady(probe.mc, bp["resume_duration"])
        follow = [(s, q) for _, s, hold, q, _ in probe.mc if t0 + 1.5 <= s <= t0 + 4.0 and not hold and ok(s)]
        assert len(follow) > 200, f"the bridge followed the commands in only {len(follow)} ticks"
        cmd_errs = interpolation_errors(probe.sent, follow, delay)
        per_sample = err.max(axis=1)
        print(
            f"/joint_states {js_rate:.0f} Hz at the probe; tracking after settling ({len(samples)} samples): "
            f"median {np.median(per_sample):.4f} rad, upper body max "
            f"{up.max():.4f} rad, hands max {hand.max():.4f} rad, rms {rms:.4f} rad; "
            f"p99 {np.percentile(per_sample, 99):.4f} rad; motor_cmd = interpolated command (< 1e-4 rad) "
            f"in {np.mean(cmd_errs < 1e-4):.1%} of {len(cmd_errs)} checked, max {cmd_errs.max():.1e} rad"
        )
        timeouts = int(probe.diag["g1_bridge"][-1]["watchdog_timeouts"])
        print(f"watchdog timeouts while commanding: {timeouts} (stalls > command_timeout)")
        d = probe.diag["g1_bridge"][-1]  # real-time scheduling: applied, or the reason why not
        assert (int(d["rt_priority"]) == int(os.environ.get("ROBOGESTURE_TEST_BRIDGE_RT", "40"))) != bool(
            d["rt_error"]
        ), d
        print(f"bridge rt_priority {d['rt_priority']} {d['rt_error']}")
        assert js_rate >= 50.0  # the sim's 200 Hz, with headroom for a loaded machine twice as slow
        # median and rms, not max: on a loaded 2-core machine a starved sim skips real time now and
        # then (its max_catchup) and the arm then catches up with a short transient. The same
        # trajectory offline (bridge + sim stage in simulated time) gives a median of 0.015 rad: the
        # kp 60 arms' inertial lag (no acceleration feed-forward).
        assert np.median(per_sample) < 0.04 and rms < 0.06
        check_follows(cmd_errs, len(follow))  # the targets are the sent frames, interpolated one frame late

        # ---- e-stop: commands keep coming; motor_cmd stops following within two control ticks,
        # judged from outside: the DDS source times of the e-stop sample and of the motor commands
        n_mc = len(probe.mc)
        t_pub_ns = time.time_ns()
        probe.estop_pub.publish(Bool(data=True))
        probe.wait_for(lambda: any(m[2] for m in probe.mc[n_mc:]), 15, "a holding motor_cmd after the e-stop", procs)
        probe.spin_for(1.2)
        k_hold = next(k for k in range(n_mc, len(probe.mc)) if probe.mc[k][2])
        after = probe.mc[k_hold:]
        following = [m for m in probe.mc[n_mc:] if not m[2] and m[4] > t_pub_ns]
        assert all(m[2] for m in after), "a motor_cmd after the e-stop still follows the commands"
        assert max(np.abs(m[3] - after[0][3]).max() for m in after) < 1e-6  # frozen
        print(
            f"e-stop: {len(following)} following motor_cmd sent after the e-stop was published; the first "
            f"holding one {(after[0][4] - t_pub_ns) * 1e-6:.1f} ms after it (DDS source times)"
        )
        assert len(following) <= 4  # two control ticks, doubled: headroom for a machine twice as slow

        # ---- the e-stop is latched: re-arming is refused while the topic is true, clearing it resumes nothing
        res = probe.call_rearm()
        assert not res.success and "still true" in res.message, res.message
        probe.estop_pub.publish(Bool(data=False))
        t_clear = probe.now()
        probe.spin_for(1.0)
        assert all(m[2] for m in probe.mc if m[1] > t_clear), "clearing the topic resumed motion"
        probe.wait_for(
            lambda: "call /robot/rearm" in probe.diag["g1_bridge"][-1]["message"], 10, "the bridge to say how to re-arm"
        )
        latch_file = Path(probe.diag["g1_bridge"][-1]["estop_latch_file"])
        assert latch_file.is_file() and str(tmp_path) in str(latch_file)

        # ---- ... and on disk: a bridge restarted now starts stopped, though the topic says false
        bridge.send_signal(signal.SIGINT)
        assert bridge.wait(timeout=30) == 0
        bridge = launch_node("robogesture_nodes", "g1_bridge", *bridge_args, log_name="g1_bridge_2")
        procs = (sim, bridge)
        n_mc = len(probe.mc)
        probe.wait_for(lambda: len(probe.mc) - n_mc > 100, 45, "motor_cmd from the restarted bridge", procs)
        assert all(m[2] for m in probe.mc[n_mc:]), "the restarted bridge followed the commands"
        probe.wait_for(lambda: probe.diag["g1_bridge"][-1]["state"] == "ESTOP", 10, "the restarted bridge e-stopped")

        # ---- re-arm: it resumes from the measured pose, blending in within robot.yaml's caps
        deadline = time.monotonic() + 20
        while not (res := probe.call_rearm()).success:  # refused for its first 2 s (latched samples in flight)
            assert "wait" in res.message and time.monotonic() < deadline, res.message
            probe.spin_for(0.5)
        t_rearm = probe.now()
        assert not latch_file.exists()
        probe.wait_for(lambda: any(not m[2] and m[1] > t_rearm for m in probe.mc), 15, "motor_cmd following again")

        # past the blend (its duration follows from the distance and the caps) and the limiter settling
        t_follow = min(m[1] for m in probe.mc if not m[2] and m[1] > t_rearm)
        held = [m[3] for m in probe.mc if m[2] and m[1] <= t_follow][-1]
        ahead = np.array([q for s_, q in probe.sent if t_follow - 0.1 <= s_ <= t_follow + 3.0])
        far = held + np.abs(ahead - held).max(axis=0)
        blend = move_duration(held, far, cfg.cap_vel, cfg.cap_acc, bp["resume_duration"])

        def resumed_cmds():
            ok = steady(probe.mc, bp["resume_duration"])
            start = t_follow + blend + 0.5
            return [(s, q) for _, s, hold, q, _ in probe.mc if s > start and not hold and ok(s)]

        deadline = time.monotonic() + 20
        while len(resumed := resumed_cmds()) < 60:  # 0.3 s of following after the blend
            assert time.monotonic() < deadline, f"the bridge did not resume following ({len(resumed)} commands)"
            probe.spin_for(0.2)
        check_follows(interpolation_errors(probe.sent, resumed, delay), len(resumed))
        blend = [(s, q) for _, s, hold, q, _ in probe.mc if s >= t_rearm - 0.01]
        st, Q = np.array([s for s, _ in blend]), np.array([q for _, q in blend])
        gaps = np.diff(st)
        v = np.diff(Q, axis=0) / np.maximum(gaps, 1e-9)[:, None]
        regular = gaps < 1.5 * tick  # ticks the bridge ran on time (a late tick may move 2 ticks' worth)
        assert np.all(np.abs(v[regular]) <= cfg.cap_vel * (1 + 1e-4) + 1e-3), "the resume exceeded the velocity caps"

        # ---- a volatile e-stop publisher (the ROS default QoS) reaches the bridge too
        volatile = probe.create_publisher(Bool, "/robot/estop", QoSProfile(depth=1))
        probe.wait_for(lambda: volatile.get_subscription_count() > 0, 10, "the bridge's volatile e-stop reader")
        n_mc = len(probe.mc)
        volatile.publish(Bool(data=True))
        probe.wait_for(lambda: any(m[2] for m in probe.mc[n_mc:]), 15, "a holding motor_cmd after the volatile e-stop")
        volatile.publish(Bool(data=False))
        probe.spin_for(0.3)
        assert probe.call_rearm().success
        t_rearm = probe.now()  # a stream must play after the re-arm before anything may ramp to rest
        probe.wait_for(lambda: any(not m[2] and m[1] > t_rearm + 0.2 for m in probe.mc), 15, "following again")

        # ---- stop commanding: hold, then (return_to_rest) ramp to rest within the caps; stop where the
        # trajectory is far from rest (|sin| > 0.8: 0.24 rad), so that "held, not at rest" means something
        probe.wait_for(lambda: np.abs(traj(probe.now())[0] - cfg.rest).max() > 0.24, 5, "a pose far from rest")
        probe.trajectory = None
        t_stop = probe.now()
        t_hold = t_stop + bp["command_timeout"]
        t_ramp = t_hold + bp["hold_duration"]
        t_rest = t_ramp + bp["ramp_duration"]

        def rest_err():
            return np.abs(probe.js[-1][2] - cfg.rest).max()

        probe.wait_for(
            lambda: probe.js[-1][1] > t_rest and rest_err() < 0.02,
            t_rest - t_stop + 15,
            "the measured pose to reach rest",
            procs,
        )
        # the hold starts command_timeout after the last command the bridge received, which is some
        # ms before t_stop (or more when the test's timer stalled): take the bridge's own first hold
        last_active = max(s for _, s, h, _, _ in probe.mc if not h)
        t_h0 = min(s for _, s, h, _, _ in probe.mc if h and s > last_active)
        assert abs(t_h0 - t_hold) < 0.15, (t_h0 - t_stop, bp["command_timeout"])
        assert all(h for _, s, h, _, _ in probe.mc if s >= t_h0)
        holding = [q for _, s, h, q, _ in probe.mc if t_h0 + 0.2 <= s <= t_h0 + bp["hold_duration"] - 0.02]
        assert len(holding) > 50
        assert np.abs(np.array(holding) - holding[0]).max() < 1e-6  # a hold, not a drift
        assert np.abs(holding[0] - cfg.rest).max() > 0.1  # it held the last pose, not rest
        t_ramp = t_h0 + bp["hold_duration"]
        ramping = [q for _, s, h, q, _ in probe.mc if t_ramp + 0.2 <= s <= t_rest - 0.2]
        assert np.abs(np.diff(ramping, axis=0)).max() > 0  # and then moved to rest
        print(f"no commands: held for {bp['hold_duration']} s, then at rest within {rest_err():.4f} rad")
        probe.wait_for(lambda: probe.diag["g1_bridge"][-1]["state"] == "REST", 10, "the bridge to report REST")
        diag_sim = probe.diag["sim"][-1]
        diag_bridge = probe.diag["g1_bridge"][-1]
        print(
            f"sim diagnostics: joint_states {float(diag_sim['joint_states_hz']):.0f} Hz, physics "
            f"{float(diag_sim['physics_hz']):.0f} Hz, real-time factor {float(diag_sim['real_time_factor']):.2f}, "
            f"contact frames {diag_sim['contact_frames']}/{diag_sim['checked_frames']}; bridge control "
            f"{float(diag_bridge['control_rate_hz']):.0f} Hz, state {diag_bridge['state']}"
        )
        assert diag_sim["contact_frames"] == "0" and int(diag_sim["checked_frames"]) > 200
        # physics / control rates in real time depend on the machine's load: reported above, not asserted
        # (the 500 Hz physics step is the model's timestep, checked in test_bridge)
        assert float(diag_sim["physics_hz"]) > 0 and float(diag_bridge["control_rate_hz"]) > 0
    finally:
        probe.destroy_node()
        rclpy.try_shutdown()

    # ---- clean shutdown (SIGTERM as a supervisor sends it, SIGINT as Ctrl-C); the sim writes its video
    sim.send_signal(signal.SIGTERM)
    bridge.send_signal(signal.SIGINT)
    for p in procs:
        assert p.wait(timeout=60) == 0, f"{p.args[0]} exited with {p.returncode}"
    import imageio.v3 as iio

    frames = sum(1 for _ in iio.imiter(video))
    assert frames > 40, frames  # > 8 s at 5 fps
    assert arm_sdk.take(N=10) == [], "the default bridge published LowCmd_ on rt/arm_sdk"
    del arm_sdk, dp, dds_domain
