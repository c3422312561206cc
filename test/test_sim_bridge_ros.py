"""The installed ``sim`` and ``g1_bridge`` executables as real processes with their params files.

The test publishes a smooth /robot/joint_cmd trajectory at 30 Hz and checks: /joint_states
>= 100 Hz, the measured positions track the commands, /robot/estop true stops /robot/motor_cmd
from following within one control tick and false resumes it, and with no commands the bridge
holds and then ramps the robot to the rest pose. The sim also writes its video on shutdown, and
the default (sim) bridge never publishes LowCmd_ on the unitree DDS domain.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Bool  # noqa: E402

from robogesture.robot import RobotConfig  # noqa: E402
from robogesture_msgs.msg import MotorCommand  # noqa: E402
from robogesture_nodes.common import QOS_ESTOP, QOS_JOINT_CMD, QOS_STATE_SUB, diagnostic_values, to_sec  # noqa: E402
from ros_wait import wait_for as spin_wait  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[1]
FPS = 30.0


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


def test_stamp_conversion_round_trips():
    from robogesture_nodes.common import to_sec, to_stamp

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
        self.mc: list[tuple[float, float, bool, np.ndarray]] = []  # (wall, stamp, hold, q)
        self.diag: dict[str, list[dict[str, str]]] = {}
        self.trajectory = None  # t -> (q, dq) while commands are being sent
        self.sent: list[tuple[float, np.ndarray]] = []  # (stamp, q) of every command
        self.cmd_pub = self.create_publisher(JointState, "/robot/joint_cmd", QOS_JOINT_CMD)
        self.estop_pub = self.create_publisher(Bool, "/robot/estop", QOS_ESTOP)
        self.create_subscription(JointState, "/joint_states", self._on_js, QOS_STATE_SUB)
        self.create_subscription(MotorCommand, "/robot/motor_cmd", self._on_mc, QOS_STATE_SUB)
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)
        self.create_timer(1.0 / FPS, self._send)

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_js(self, msg: JointState) -> None:
        assert list(msg.name) == list(self.cfg.joint_names)
        self.js.append((time.monotonic(), to_sec(msg.header.stamp), np.array(msg.position)))

    def _on_mc(self, msg: MotorCommand) -> None:
        self.mc.append((time.monotonic(), to_sec(msg.header.stamp), bool(msg.hold), np.array(msg.q, np.float64)))

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            self.diag.setdefault(st.name, []).append({"message": st.message, **diagnostic_values(st)})

    def _send(self) -> None:
        if self.trajectory is None:
            return
        t = self.now()
        q, dq = self.trajectory(t)
        msg = JointState()
        msg.header.stamp = self.get_clock().now().to_msg()  # stamped at its playout time: now
        self.sent.append((to_sec(msg.header.stamp), q))
        msg.name = list(self.cfg.joint_names)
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


def interpolation_errors(sent, motor_cmds, delay: float) -> np.ndarray:
    """|motor_cmd q - what the bridge should command| (max over joints) for regularly sent frames.

    At control time s the bridge samples its buffer at t = s - delay: the linear interpolation of
    the two sent frames around t, or a hold of the newest frame it has while the next one is still
    in flight (frame k, or k - 1 when k too is late; the smallest error counts). Segments next to a
    gap in the test's own sending (its timer late on a loaded machine) are skipped: after such a gap
    the target jumps and the bridge's velocity limiter rightly smooths it.
    """
    stamps = np.array([s for s, _ in sent])
    frames = np.array([q for _, q in sent])
    errs = []
    for s, q in motor_cmds:
        t = s - delay
        k = int(np.searchsorted(stamps, t, side="right")) - 1
        if k < 1 or k + 1 >= len(stamps) or np.diff(stamps[k - 1 : k + 2]).max() > 1.5 / FPS:
            continue
        a = (t - stamps[k]) / (stamps[k + 1] - stamps[k])
        lerp = frames[k] + a * (frames[k + 1] - frames[k])
        errs.append(min(np.abs(q - c).max() for c in (lerp, frames[k], frames[k - 1])))
    return np.array(errs)


def steady(motor_cmds, settle: float):
    """Predicate on a stamp: no holding motor_cmd within ``settle`` s before it.

    After a hold (a watchdog timeout when a loaded machine stalls the command stream for more than
    command_timeout, or the e-stop) the bridge blends back in over resume_duration, by design.
    """
    holds = np.array([s for _, s, h, _ in motor_cmds if h])
    return lambda s: not np.any((holds > s - settle) & (holds <= s))


def check_follows(errs: np.ndarray, n_cmds: int) -> None:
    """Nearly every checked target is the interpolated (or held) command to float32 precision.

    The few others are ticks after a stall (a frame arriving late, a late bridge tick) where the
    limiter smoothed the jump, e.g. the thumb tip's 3 rad/s allows 0.015 rad per 5 ms tick.
    """
    assert len(errs) > 0.5 * n_cmds, f"only {len(errs)} of {n_cmds} motor commands could be checked"
    exact = float(np.mean(errs < 1e-4))
    assert exact >= 0.9 and errs.max() < 0.15, (exact, errs.max())  # the max: a sanity bound only


def test_sim_and_bridge_processes(launch_node, tmp_path):
    cfg = RobotConfig.load()
    bp = params("g1_bridge")
    rate = bp["control_rate"] or 200.0
    tick, delay = 1.0 / rate, bp["delay"]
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
    bridge = launch_node("robogesture_nodes", "g1_bridge")
    procs = (sim, bridge)
    rclpy.init()
    probe = Probe(cfg)
    try:
        # ---- discovery: the sim publishes, the bridge commands it (holding, then resting)
        probe.wait_for(lambda: len(probe.js) > 10 and len(probe.mc) > 10, 45, "/joint_states and /robot/motor_cmd",
                       procs)  # fmt: skip
        probe.wait_for(lambda: probe.cmd_pub.get_subscription_count() > 0, 10, "the bridge's joint_cmd reader")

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
        assert len(samples) > 0.5 * len(window) > 200, (len(samples), len(window))
        err = np.array([np.abs(q - traj(s - delay)[0]) for s, q in samples])
        up, hand = err[:, cfg.upper_body_indices], err[:, cfg.hand_indices]
        rms = float(np.sqrt((err**2).mean()))
        ok = steady(probe.mc, bp["resume_duration"])
        follow = [(s, q) for _, s, hold, q in probe.mc if t0 + 1.5 <= s <= t0 + 4.0 and not hold and ok(s)]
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
        assert js_rate >= 100.0
        # median and rms, not max: on a loaded 2-core machine a starved sim skips real time now and
        # then (its max_catchup) and the arm then catches up with a short transient. The same
        # trajectory offline (bridge + sim stage in simulated time) gives a median of 0.015 rad: the
        # kp 60 arms' inertial lag (no acceleration feed-forward).
        assert np.median(per_sample) < 0.04 and rms < 0.06
        check_follows(cmd_errs, len(follow))  # the targets are the sent frames, interpolated one frame late

        # ---- e-stop: commands keep coming, motor_cmd stops following within one tick
        n_mc = len(probe.mc)
        t_pub = probe.now()
        probe.estop_pub.publish(Bool(data=True))
        probe.wait_for(lambda: any(m[2] for m in probe.mc[n_mc:]), 15, "a holding motor_cmd after the e-stop", procs)
        probe.spin_for(1.2)
        probe.wait_for(lambda: any(d.get("estop_latched_at") for d in probe.diag.get("g1_bridge", [])), 10,
                       "the bridge's diagnostics with the e-stop time")  # fmt: skip
        latched = [d for d in probe.diag["g1_bridge"] if d.get("estop_latched_at")]
        t_latch = float(latched[-1]["estop_latched_at"])
        after = [m for m in probe.mc if m[1] > t_latch + 1e-5]  # the diagnostics carry microseconds
        first_hold = next(m for m in probe.mc[n_mc:] if m[1] >= t_latch - 1e-5)
        held_q = first_hold[3]
        assert first_hold[2]
        assert all(m[2] for m in after), "a motor_cmd after the e-stop still follows the commands"
        assert max(np.abs(m[3] - held_q).max() for m in after) < 1e-6
        latency_ticks = (first_hold[1] - t_latch) / tick
        e2e_ticks = (first_hold[1] - t_pub) / tick
        print(
            f"e-stop: first holding motor_cmd {latency_ticks:.2f} ticks after the bridge latched it, "
            f"{e2e_ticks:.2f} ticks ({(first_hold[1] - t_pub) * 1e3:.1f} ms) after the probe published it"
        )
        assert -1e-5 / tick <= latency_ticks <= 1.0  # the bridge ticks at once, stamped with the e-stop time

        # ---- clear: the bridge resumes following (after its resume blend)
        probe.estop_pub.publish(Bool(data=False))
        t_clear = probe.now()
        probe.wait_for(lambda: any(not m[2] and m[1] > t_clear for m in probe.mc), 15, "motor_cmd following again")

        def resumed_cmds():
            ok = steady(probe.mc, bp["resume_duration"])
            start = t_clear + bp["resume_duration"] + 0.2
            return [(s, q) for _, s, hold, q in probe.mc if s > start and not hold and ok(s)]

        deadline = time.monotonic() + 20
        while len(resumed := resumed_cmds()) < 60:  # 0.3 s of following after the blend
            assert time.monotonic() < deadline, f"the bridge did not resume following ({len(resumed)} commands)"
            probe.spin_for(0.2)
        check_follows(interpolation_errors(probe.sent, resumed, delay), len(resumed))

        # ---- stop commanding: hold, then ramp to rest
        probe.trajectory = None
        t_stop = probe.now()
        t_hold = t_stop + bp["command_timeout"]
        t_ramp = t_hold + bp["hold_duration"]
        t_rest = t_ramp + bp["ramp_duration"]
        rest_err = lambda: np.abs(probe.js[-1][2] - cfg.rest).max()  # noqa: E731
        probe.wait_for(lambda: probe.js[-1][1] > t_rest and rest_err() < 0.02, t_rest - t_stop + 15,
                       "the measured pose to reach rest", procs)  # fmt: skip
        # the hold starts command_timeout after the last command the bridge received, which is some
        # ms before t_stop (or more when the test's timer stalled): take the bridge's own first hold
        last_active = max(s for _, s, h, _ in probe.mc if not h)
        t_h0 = min(s for _, s, h, _ in probe.mc if h and s > last_active)
        assert abs(t_h0 - t_hold) < 0.15, (t_h0 - t_stop, bp["command_timeout"])
        assert all(h for _, s, h, _ in probe.mc if s >= t_h0)
        holding = [q for _, s, h, q in probe.mc if t_h0 <= s <= t_h0 + bp["hold_duration"] - 0.02]
        assert len(holding) > 50
        assert np.abs(np.array(holding) - holding[0]).max() < 1e-6  # a hold, not a drift
        assert np.abs(holding[0] - cfg.rest).max() > 0.1  # it held the last pose, not rest
        t_ramp = t_h0 + bp["hold_duration"]
        ramping = [q for _, s, h, q in probe.mc if t_ramp + 0.2 <= s <= t_rest - 0.2]
        assert np.abs(np.diff(ramping, axis=0)).max() > 0  # and then moved to rest
        print(f"no commands: held for {bp['hold_duration']} s, then at rest within {rest_err():.4f} rad")
        probe.wait_for(lambda: probe.diag["g1_bridge"][-1]["state"] == "REST", 10, "the bridge to report REST")
        diag_sim = probe.diag["sim"][-1]
        diag_bridge = probe.diag["g1_bridge"][-1]
        print(f"sim diagnostics: joint_states {float(diag_sim['joint_states_hz']):.0f} Hz, physics "
              f"{float(diag_sim['physics_hz']):.0f} Hz, real-time factor {float(diag_sim['real_time_factor']):.2f}, "
              f"contact frames {diag_sim['contact_frames']}/{diag_sim['checked_frames']}; bridge control "
              f"{float(diag_bridge['control_rate_hz']):.0f} Hz, state {diag_bridge['state']}")  # fmt: skip
        assert diag_sim["contact_frames"] == "0" and int(diag_sim["checked_frames"]) > 200
        # physics / control rates in real time depend on the machine's load: reported above, not asserted
        # (the 500 Hz physics step is the model's timestep, checked in test_bridge)
        assert float(diag_sim["physics_hz"]) > 0 and float(diag_bridge["control_rate_hz"]) > 0

        # ---- an e-stop publisher with default (volatile) QoS cannot reach the bridge: it says so
        from rclpy.qos import QoSProfile

        wrong = probe.create_publisher(Bool, "/robot/estop", QoSProfile(depth=1))
        wrong.publish(Bool(data=True))
        probe.wait_for(lambda: "incompatible QoS" in probe.diag["g1_bridge"][-1]["message"], 15,
                       "the bridge to report the incompatible e-stop publisher")  # fmt: skip
        assert probe.diag["g1_bridge"][-1]["state"] == "REST"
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
