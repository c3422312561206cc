"""g1_bridge: /robot/joint_cmd -> PD targets at the control rate (sim: /robot/motor_cmd; unitree: rt/arm_sdk).

Thin adapter around :class:`robogesture.bridge.G1Bridge` and the node's logic around it,
:class:`robogesture.bridge.runner.BridgeRunner` (backend, measured pose, e-stop latch and re-arm,
the unitree arms, diagnostics; its module doc has the rules). Subscribes /robot/joint_cmd
(sensor_msgs/JointState), /robot/estop (std_msgs/Bool; three readers, so that a publisher of any
QoS reaches it) and /joint_states (measured pose); a timer ticks the bridge at ``control_rate``.
An e-stop is latched on disk (``estop_latch_file``): a bridge started while it is there starts
stopped, and only the service /robot/rearm (std_srvs/Trigger, after /robot/estop went false)
releases it. Backend ``sim`` (default) publishes robogesture_msgs/MotorCommand with gravity
feed-forward; backend ``unitree`` is used only when the parameter says so explicitly and publishes
LowCmd_ on DDS ``rt/arm_sdk`` plus the BrainCo hand commands, and the robot's own pose on
/joint_states (see docs/BRIDGE.md). Parameters: robogesture.node_params.G1BridgeParams, set in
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

from robogesture.bridge import MotorTargets
from robogesture.bridge.runner import BridgeRunner, unitree_backend
from robogesture.node_params import G1BridgeParams
from robogesture.robot import RobotConfig
from robogesture_msgs.msg import MotorCommand
from robogesture_nodes.common import (
    QOS_ESTOP_READERS,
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

CATCHABLE_STOPS = (signal.SIGHUP, signal.SIGQUIT)  # beside SIGINT/SIGTERM (rclpy's): all end in the release


class G1BridgeNode(Node):
    def __init__(self) -> None:
        super().__init__("g1_bridge")
        self.params = NodeParams(self, G1BridgeParams, self._apply_params)
        p = self.params.values
        self.cfg = RobotConfig.load(p.robot_config or None)
        self.runner = BridgeRunner(p, self.cfg, now_sec(self), unitree=unitree_backend(p, self.cfg))
        self.bridge = self.runner.bridge
        # robot-facing names: Unitree's (robot.yaml ros_joint_suffix) out, either form in
        self.names = list(self.cfg.ros_joint_names)
        self.cmd_conv = JointStateConverter(self.names, aliases=self.cfg.joint_names)
        self.meas_conv = JointStateConverter(self.names, aliases=self.cfg.joint_names)
        self.motor_pub = None
        if self.runner.unitree is not None:
            self.js_pub = self.create_publisher(JointState, "/joint_states", pub_qos("/joint_states"))
            self.js_conv = JointStateConverter(self.names, aliases=self.cfg.joint_names)
            for sig in CATCHABLE_STOPS:  # a hang-up or quit ends like Ctrl-C: release, then exit
                signal.signal(sig, lambda *_: rclpy.try_shutdown())
        else:
            self.motor_pub = self.create_publisher(MotorCommand, "/robot/motor_cmd", pub_qos("/robot/motor_cmd"))
        self._log_notes()
        self.description_pub = publish_robot_description(self)  # latched URDF on /robot_description

        self.create_subscription(JointState, "/robot/joint_cmd", self._on_cmd, sub_qos("/robot/joint_cmd"))
        self.create_subscription(JointState, "/joint_states", self._on_measured, sub_qos("/joint_states"))
        for qos in QOS_ESTOP_READERS:
            self.create_subscription(Bool, "/robot/estop", self._on_estop, qos)
        self.create_service(Trigger, "/robot/rearm", self._on_rearm)
        self.timer = self.create_timer(self.runner.config.dt, lambda: self._tick(now_sec(self)))
        if self.runner.set_realtime():  # after the subscriptions: every thread of the bridge
            self.get_logger().warn(f"rt_priority: {self.runner.rt_error}; running at normal priority")
        self.diagnostics = DiagnosticsPublisher(self, self._status, p.diagnostics_period)
        self.get_logger().info(self.runner.describe())

    def _log_notes(self) -> None:
        """The runner's log lines, in order (rclpy wants one severity per call site)."""
        for note in self.runner.notes.drain():
            if note.level == "error":
                self.get_logger().error(note.text)
            elif note.level == "warn":
                self.get_logger().warn(note.text)
            else:
                self.get_logger().info(note.text)

    # ------------------------------------------------------------------ callbacks
    def _apply_params(self, new: G1BridgeParams, changed: frozenset[str]) -> str | None:
        """The run-time parameters (vel_scale, gain_scale): the bridge uses them from its next tick."""
        self.bridge.set_scales(vel_scale=new.vel_scale, gain_scale=new.gain_scale)  # ValueError: refused
        return None

    def _on_cmd(self, msg: JointState) -> None:
        parsed = self.cmd_conv.from_msg(msg)
        if parsed is None:
            self.runner.bad_message()
            return
        self.runner.command(to_sec(msg.header.stamp), parsed[0], now=now_sec(self))

    def _on_measured(self, msg: JointState) -> None:
        parsed = self.meas_conv.from_msg(msg)
        if parsed is not None:
            self.runner.on_measured(parsed[0], now_sec(self))

    def _on_estop(self, msg: Bool) -> None:
        now = now_sec(self)
        if self.runner.estop(bool(msg.data), now):
            self._tick(now)  # act at once, stamped with the e-stop's own time, not at the next timer tick
            self.runner.latch_estop(now)
        self._log_notes()

    def _on_rearm(self, request, response):
        now = now_sec(self)
        ok, reason = self.runner.rearm(now)
        if ok:
            self._tick(now)
            self.get_logger().info(f"/robot/rearm: {reason}")
        else:
            self.get_logger().warn(f"/robot/rearm refused: {reason}")
        response.success, response.message = ok, reason
        return response

    def _tick(self, now: float) -> None:
        t0 = time.perf_counter()
        targets = self.runner.tick(now)
        self._log_notes()
        if targets is None:
            return
        if self.motor_pub is not None:
            self.motor_pub.publish(self._motor_msg(targets))
        else:
            q = self.runner.robot_pose(now)
            if q is not None:  # the robot's own pose, for other stacks
                self.js_pub.publish(self.js_conv.to_msg(q, stamp=to_stamp(now)))
        self.runner.tick_done((time.perf_counter() - t0) * 1e3)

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

    # ------------------------------------------------------------------ diagnostics / shutdown
    def _status(self):
        node_values = {
            "parameter_changes": self.params.changes,
            "joint_cmd_errors": self.cmd_conv.errors,
            "joint_cmd_last_error": self.cmd_conv.last_error,
        }
        return self.runner.status(now_sec(self), node_values)

    def destroy_node(self) -> None:
        self.runner.release_arms()  # unitree: hand the arms back before the process ends
        super().destroy_node()


def main(args=None) -> int:
    return run_node(G1BridgeNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
