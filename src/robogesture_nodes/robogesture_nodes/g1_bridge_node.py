"""g1_bridge: /robot/joint_cmd -> PD targets at the control rate (sim: /robot/motor_cmd; unitree: rt/arm_sdk).

Thin adapter around :class:`robogesture.bridge.G1Bridge`. Subscribes /robot/joint_cmd
(sensor_msgs/JointState), /robot/estop (std_msgs/Bool; three readers, so that a publisher of any
QoS reaches it) and /joint_states (measured pose); a timer ticks the bridge at ``control_rate``.
An e-stop is latched on disk (``estop_latch_file``): a bridge started while it is there starts
stopped, and only the service /robot/rearm (std_srvs/Trigger, after /robot/estop went false)
releases it. Backend ``sim`` (default) publishes
robogesture_msgs/MotorCommand with gravity feed-forward; backend ``unitree`` is used only when the
parameter says so explicitly and publishes LowCmd_ on DDS ``rt/arm_sdk`` plus the BrainCo hand
commands (see docs/BRIDGE.md). Parameters: robogesture.node_params.G1BridgeParams, set in
config/g1_bridge.yaml; ``vel_scale`` and ``gain_scale`` can change while it runs (next tick).
"""

from __future__ import annotations

import signal
import time

import numpy as np
import rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from robogesture.bridge import EStopLatch, G1Bridge, GravityCompensation, MotorTargets, State
from robogesture.node_params import G1BridgeParams
from robogesture.realtime import set_realtime
from robogesture.robot import RobotConfig
from robogesture.timing import RollingStats
from robogesture_msgs.msg import MotorCommand
from robogesture_nodes.common import (
    ERROR,
    OK,
    QOS_ESTOP_READERS,
    WARN,
    DiagnosticsPublisher,
    JointStateConverter,
    now_sec,
    pub_qos,
    run_node,
    sub_qos,
    to_sec,
    to_stamp,
)
from robogesture_nodes.description_pub import publish_robot_description
from robogesture_nodes.params import NodeParams

DEFAULT_RATE = {"sim": 200.0, "unitree": 50.0}  # Hz; unitree: arm_sdk runs at about 50 Hz (facts)
REARM_SETTLE_S = 2.0  # s after the start before /robot/rearm is allowed (a latched true may still be on its way)
CATCHABLE_STOPS = (signal.SIGHUP, signal.SIGQUIT)  # beside SIGINT/SIGTERM (rclpy's): all end in the release


class G1BridgeNode(Node):
    def __init__(self) -> None:
        super().__init__("g1_bridge")
        self.params = NodeParams(self, G1BridgeParams, self._apply_params)
        p = self.params.values
        backend = p.backend
        self.backend_name = backend
        rate = p.control_rate or DEFAULT_RATE[backend]
        self.bridge_config = p.bridge_config(rate)  # as started (the bridge's own config has the changes)
        self.latch = EStopLatch(p.estop_latch_file or None)
        self.latch_error = ""
        self.cfg = RobotConfig.load(p.robot_config or None)
        self.measured_timeout = p.measured_timeout
        self.gravity_ff = p.gravity_ff and backend == "sim"
        feedforward = GravityCompensation(self.cfg.mujoco_model()) if self.gravity_ff else None
        latched = self.latch.engaged
        self.bridge = G1Bridge(self.cfg, self.bridge_config, feedforward=feedforward, estopped=latched)
        if latched:
            self.get_logger().warn(
                f"an e-stop is latched on disk ({self.latch.path}: {self.latch.read()}): starting stopped; "
                "publish /robot/estop false, then call /robot/rearm"
            )
        # robot-facing names: Unitree's (robot.yaml ros_joint_suffix) out, either form in
        self.names = list(self.cfg.ros_joint_names)
        self.cmd_conv = JointStateConverter(self.names, aliases=self.cfg.joint_names)
        self.meas_conv = JointStateConverter(self.names, aliases=self.cfg.joint_names)

        self.unitree = None
        self.motor_pub = None
        if backend == "unitree":
            from robogesture.bridge.unitree import UnitreeBackend, UnitreeSettings

            values = p.unitree.settings()
            self.unitree = UnitreeBackend(self.cfg, UnitreeSettings(**values))
            self.release_on_idle = p.unitree.release_on_idle
            self._release_hold: MotorTargets | None = None  # what is held while the weight ramps down
            self.js_pub = self.create_publisher(JointState, "/joint_states", pub_qos("/joint_states"))
            self.js_conv = JointStateConverter(self.names, aliases=self.cfg.joint_names)
            for sig in CATCHABLE_STOPS:  # a hang-up or quit ends like Ctrl-C: release, then exit
                signal.signal(sig, lambda *_: rclpy.try_shutdown())
            self.get_logger().warn(
                f"backend unitree: publishing LowCmd_ on rt/arm_sdk (DDS domain {values['dds_domain']}, "
                f"interface {values['interface']}); blend weight ramps in over {values['takeover_duration']} s"
            )
        else:
            self.motor_pub = self.create_publisher(MotorCommand, "/robot/motor_cmd", pub_qos("/robot/motor_cmd"))
        self.description_pub = publish_robot_description(self)  # latched URDF on /robot_description

        self.q_meas: np.ndarray | None = None
        self.meas_at: float | None = None
        self.estop_latched_at: float | None = now_sec(self) if latched else None
        self.started = time.monotonic()
        self.rearms = 0
        self.rearm_refused = ""
        self.tick_ms = RollingStats(400)
        self._tick_times: list[float] = []
        self._rate_window: tuple[float, int] = (time.monotonic(), 0)
        self.measured_rate = 0.0

        self.create_subscription(JointState, "/robot/joint_cmd", self._on_cmd, sub_qos("/robot/joint_cmd"))
        self.create_subscription(JointState, "/joint_states", self._on_measured, sub_qos("/joint_states"))
        for qos in QOS_ESTOP_READERS:
            self.create_subscription(Bool, "/robot/estop", self._on_estop, qos)
        self.create_service(Trigger, "/robot/rearm", self._on_rearm)
        self.timer = self.create_timer(self.bridge_config.dt, lambda: self._tick(now_sec(self)))
        self.rt_priority = p.rt_priority
        self.rt_error = set_realtime(self.rt_priority)
        if self.rt_error:
            self.get_logger().warn(f"rt_priority: {self.rt_error}; running at normal priority")
        self.diagnostics = DiagnosticsPublisher(self, self._status, p.diagnostics_period)
        self.get_logger().info(
            f"g1_bridge: backend {backend}, {rate:g} Hz, {self.bridge_config.interpolation} interpolation, "
            f"delay {self.bridge_config.delay * 1e3:.1f} ms, timeout {self.bridge_config.command_timeout} s, "
            f"gravity feed-forward {'on' if self.gravity_ff else 'off'}"
        )

    # ------------------------------------------------------------------ callbacks
    def _apply_params(self, new: G1BridgeParams, changed: frozenset[str]) -> str | None:
        """The run-time parameters (vel_scale, gain_scale): the bridge uses them from its next tick."""
        self.bridge.set_scales(vel_scale=new.vel_scale, gain_scale=new.gain_scale)  # ValueError: refused
        return None

    def _on_cmd(self, msg: JointState) -> None:
        parsed = self.cmd_conv.from_msg(msg)
        if parsed is None:
            self.bridge.rejected["bad_message"] += 1
            return
        self.bridge.command(to_sec(msg.header.stamp), parsed[0], now=now_sec(self))

    def _on_measured(self, msg: JointState) -> None:
        parsed = self.meas_conv.from_msg(msg)
        if parsed is not None:
            self.q_meas = parsed[0]
            self.meas_at = now_sec(self)

    def _on_estop(self, msg: Bool) -> None:
        now = now_sec(self)
        was_clear = self.bridge.watchdog.estop_topic_clear
        if not self.bridge.set_estop(bool(msg.data), now):
            if not msg.data and not was_clear and self.bridge.state is State.ESTOP:
                self.get_logger().info("/robot/estop cleared: still stopped until /robot/rearm is called")
            return
        self._tick(now)  # act at once, stamped with the e-stop's own time, not at the next timer tick
        self.estop_latched_at = now
        try:
            self.latch.latch("/robot/estop", now)
            self.latch_error = ""
        except OSError as exc:  # stopped anyway; a restart would not remember it: say so loudly
            self.latch_error = f"cannot write the e-stop latch {self.latch.path}: {exc}"
            self.get_logger().error(self.latch_error)
        self.get_logger().warn("e-stop latched: holding, commands ignored until /robot/estop false and /robot/rearm")

    def _on_rearm(self, request, response):
        now = now_sec(self)
        if time.monotonic() - self.started < REARM_SETTLE_S and self.bridge.state is State.ESTOP:
            ok, reason = False, f"started {REARM_SETTLE_S:g} s ago at most: wait for latched /robot/estop samples"
        else:
            ok, reason = self.bridge.rearm(now, self._measured(now))
        if ok:
            try:
                self.latch.release()
            except OSError as exc:
                reason += f" (the latch file {self.latch.path} could not be removed: {exc})"
            self.rearms += 1
            self.estop_latched_at = None
            self.rearm_refused = ""
            self._tick(now)
            self.get_logger().info(f"/robot/rearm: {reason}")
        else:
            self.rearm_refused = reason
            self.get_logger().warn(f"/robot/rearm refused: {reason}")
        response.success, response.message = ok, reason
        return response

    def _measured(self, now: float) -> np.ndarray | None:
        if self.unitree is not None:  # the robot's own state only: no takeover without rt/lowstate
            self.unitree.poll(now)
            return self.unitree.measured_q(now)
        if self.meas_at is not None and now - self.meas_at <= self.measured_timeout:
            return self.q_meas
        return None

    def _own_arms(self, now: float, measured: np.ndarray | None) -> str:
        """Take the arms (weight -> 1) or hand them back (-> 0); returns why they are not wanted."""
        u, b = self.unitree, self.bridge
        if u.releasing or not b.initialized:
            return ""
        idle = (
            self.release_on_idle
            and b.state is State.HOLD
            and b.watchdog.last_command is not None
            and now - (b.watchdog.since or now) >= self.bridge_config.hold_duration
        )
        why = "rt/lowstate is stale" if not u.lowstate_fresh(now) else ("the stream stopped" if idle else "")
        if not why and not u.owned and measured is not None:
            b.resync(now, measured)  # the arms moved while they were Unitree's: start from where they are
            u.set_owned(True)
            self.get_logger().info("taking the arms over again from the measured pose")
        elif why and u.owned:
            self._release_hold = b.last
            u.set_owned(False)
            self.get_logger().warn(
                f"{why}: handing the arms back (blend weight -> 0 over {u.settings.release_duration} s)"
            )
        return why

    def _tick(self, now: float) -> None:
        t0 = time.perf_counter()
        measured = self._measured(now)
        if self.unitree is not None:
            self._own_arms(now, measured)
        targets = self.bridge.tick(now, measured)
        if targets is None:
            return
        if self.unitree is not None:
            if not self.unitree.owned and self._release_hold is not None:
                targets = self._release_hold  # handing back: hold, never follow
            self.unitree.send(targets, now)
            q = self.unitree.measured_q_any()
            if q is not None and self.unitree.lowstate_fresh(now):  # the robot's own pose, for other stacks
                self.js_pub.publish(self.js_conv.to_msg(q, stamp=to_stamp(now)))
        else:
            self.motor_pub.publish(self._motor_msg(targets))
        self.tick_ms.add((time.perf_counter() - t0) * 1e3)
        start, count = self._rate_window
        count += 1
        elapsed = time.monotonic() - start
        if elapsed >= 1.0:
            self.measured_rate = count / elapsed
            start, count = time.monotonic(), 0
        self._rate_window = (start, count)

    def _motor_msg(self, t: MotorTargets) -> MotorCommand:
        msg = MotorCommand()
        msg.header.stamp = to_stamp(t.stamp)
        msg.joint_names = self.names
        msg.q = t.q.astype(np.float32)
        msg.dq = t.dq.astype(np.float32)
        msg.kp = t.kp.astype(np.float32)
        msg.kd = t.kd.astype(np.float32)
        msg.tau = t.tau.astype(np.float32)
        msg.hold = bool(t.hold)
        return msg

    # ------------------------------------------------------------------ diagnostics
    def _status(self):
        now = now_sec(self)
        b = self.bridge
        values: dict[str, object] = {
            "backend": self.backend_name,
            "control_rate_hz": self.measured_rate,
            "control_rate_setting_hz": self.bridge_config.control_rate,
            **b.status(),
            "tick_ms_median": self.tick_ms.summary()["median"],
            "tick_ms_p99": self.tick_ms.summary()["p99"],
            "measured_age_s": (now - self.meas_at) if self.meas_at is not None else float("nan"),
            "estop_latched_at": self.estop_latched_at if self.estop_latched_at is not None else "",
            "estop_latch_file": str(self.latch.path),
            "rt_priority": 0 if self.rt_error else self.rt_priority,
            "rt_error": self.rt_error,
            "estop_topic_clear": self.bridge.watchdog.estop_topic_clear,
            "rearms": self.rearms,
            "rearm_refused": self.rearm_refused,
            "return_to_rest": self.bridge_config.return_to_rest,
            "vel_scale": b.config.vel_scale,
            "gain_scale": b.config.gain_scale,
            "parameter_changes": self.params.changes,
            "joint_cmd_errors": self.cmd_conv.errors,
            "joint_cmd_last_error": self.cmd_conv.last_error,
            "gravity_ff": self.gravity_ff,
        }
        if self.unitree is not None:
            values.update(self.unitree.status(now))
        if self.latch_error:
            return ERROR, self.latch_error, values
        if not b.initialized:
            source = "rt/lowstate" if self.unitree is not None else "/joint_states"
            if self.unitree is not None and self.unitree.lowstate_fresh(now) and self.unitree.waiting_for_hands(now):
                source = "rt/brainco/{left,right}/state"
            return WARN, f"waiting for the measured pose ({source})", values
        if self.unitree is not None and not self.unitree.lowstate_fresh(now):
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

    def destroy_node(self) -> None:
        if self.unitree is not None:
            self._release_unitree()
        super().destroy_node()

    def _release_unitree(self) -> None:
        """Ramp the arm_sdk blend weight to 0 while holding, so Unitree's controller takes the arms back."""
        u = self.unitree
        held = self.bridge.last
        if held is not None and u.last_lowcmd is not None:  # otherwise it never took over
            u.begin_release()
            deadline = time.monotonic() + u.settings.release_duration + 2.0
            while not u.released and time.monotonic() < deadline:
                u.send(held, time.time())
                time.sleep(self.bridge_config.dt)
        u.close()
        self.unitree = None


def main(args=None) -> int:
    return run_node(G1BridgeNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
