"""sim: MuJoCo G1 + BrainCo stand-in. /robot/motor_cmd in, /joint_states out.

Thin adapter around :class:`robogesture.sim.stage.SimStage`. A timer at ``publish_every`` x
``timestep`` (default 2 x 2 ms: /joint_states at 250 Hz) steps the physics until sim time has
caught up with the ROS clock (real-time pacing; at most ``max_catchup`` s per callback, the rest is
dropped and shows as a real-time factor below 1), then publishes the measured state stamped with
the ROS time that sim time corresponds to. Self-contacts are checked at ``contact_rate``.
``video_path`` (non-empty) records poses at ``video_fps`` and writes the mp4 on shutdown.
Parameters: :class:`robogesture_sim.node_params.SimParams` (config/sim.yaml).
"""

from __future__ import annotations

import time

from rclpy.node import Node
from sensor_msgs.msg import JointState

from robogesture.robot import RobotConfig
from robogesture.sim.stage import SimStage
from robogesture_msgs.msg import MotorCommand
from robogesture_nodes.common import (
    OK,
    WARN,
    DiagnosticsPublisher,
    JointOrder,
    now_sec,
    pub_qos,
    run_node,
    sub_qos,
    to_stamp,
)
from robogesture_nodes.description_pub import publish_robot_description
from robogesture_nodes.params import NodeParams
from robogesture_sim.node_params import SimParams


class SimNode(Node):
    def __init__(self) -> None:
        super().__init__("sim")
        prm = NodeParams(self, SimParams).values
        timestep, self.publish_every, self.max_catchup = prm.timestep, prm.publish_every, prm.max_catchup
        self.contact_rate, self.video_path, self.video_fps = prm.contact_rate, prm.video_path, prm.video_fps
        self.video_size, self.video_camera, robot_yaml = prm.video_size, prm.video_camera, prm.robot_config
        self.cfg = RobotConfig.load(robot_yaml or None)
        self.sim = SimStage(self.cfg, timestep=timestep, contacts=self.contact_rate > 0)
        if self.video_path:
            w, _, h = self.video_size.partition("x")
            if not (w.isdigit() and h.isdigit()):
                raise ValueError(f"video_size must look like 640x480, got {self.video_size!r}")
            self.sim.start_recording(self.video_fps)
        self.names = list(self.cfg.ros_joint_names)  # /joint_states: Unitree's names (robot.yaml ros_joint_suffix)
        self.order = JointOrder(self.names, aliases=self.cfg.joint_names)  # /robot/motor_cmd: either form
        self.bad_commands = 0
        self.last_command_error = ""
        self.last_command_at: float | None = None

        self.pub = self.create_publisher(JointState, "/joint_states", pub_qos("/joint_states"))
        self.description_pub = publish_robot_description(self)  # latched URDF on /robot_description
        self.create_subscription(MotorCommand, "/robot/motor_cmd", self._on_cmd, sub_qos("/robot/motor_cmd"))
        self.t0 = now_sec(self)  # ROS time of sim time 0
        self.dropped = 0.0  # seconds of real time skipped because the physics fell behind
        self.published = 0
        self._next_contact = 0.0
        self._window = (time.monotonic(), 0, 0, self.sim.time)  # wall, published, steps, sim time
        self.rates = {"joint_states_hz": 0.0, "physics_hz": 0.0, "real_time_factor": 0.0}
        self.timer = self.create_timer(timestep * self.publish_every, self._on_timer)
        self.diagnostics = DiagnosticsPublisher(self, self._status, prm.diagnostics_period)
        self.get_logger().info(
            f"sim: physics {1 / timestep:.0f} Hz, /joint_states every {self.publish_every} steps "
            f"({1 / (timestep * self.publish_every):.0f} Hz), contacts at {self.contact_rate:g} Hz"
            + (f", video -> {self.video_path}" if self.video_path else "")
        )

    def _on_cmd(self, msg: MotorCommand) -> None:
        try:
            names = list(msg.joint_names)
            arrays = [self.order.reorder(names, getattr(msg, f), f) for f in ("q", "dq", "kp", "kd", "tau")]
            self.sim.set_targets(*arrays)
            self.last_command_at = now_sec(self)
        except ValueError as exc:
            self.bad_commands += 1
            self.last_command_error = str(exc)

    def _on_timer(self) -> None:
        sim = self.sim
        now = now_sec(self)
        behind = (now - self.t0 - self.dropped) - sim.time
        if behind > self.max_catchup:  # fell behind (load, a pause): skip ahead instead of racing
            self.dropped += behind - self.max_catchup
            behind = self.max_catchup
        n = int(behind / sim.timestep + 1e-6)
        if n <= 0:
            return
        sim.step(n)
        stamp = to_stamp(self.t0 + self.dropped + sim.time)
        msg = JointState()
        msg.header.stamp = stamp
        msg.name = self.names
        msg.position = sim.q.tolist()
        msg.velocity = sim.dq.tolist()
        msg.effort = sim.effort.tolist()
        self.pub.publish(msg)
        self.published += 1
        if sim.collision is not None and sim.time >= self._next_contact:
            sim.check_contacts()
            self._next_contact = sim.time + 1.0 / self.contact_rate
        self._update_rates()

    def _update_rates(self) -> None:
        wall0, pub0, steps0, t_sim0 = self._window
        wall = time.monotonic()
        if wall - wall0 >= 1.0:
            el = wall - wall0
            self.rates = {
                "joint_states_hz": (self.published - pub0) / el,
                "physics_hz": (self.sim.steps - steps0) / el,
                "real_time_factor": (self.sim.time - t_sim0) / el,
            }
            self._window = (wall, self.published, self.sim.steps, self.sim.time)

    def _status(self):
        sim = self.sim
        now = now_sec(self)
        values = {
            **self.rates,
            "sim_time_s": sim.time,
            "dropped_real_time_s": self.dropped,
            "commands": sim.commands,
            "bad_commands": self.bad_commands,
            "last_command_error": self.last_command_error,
            "command_age_s": (now - self.last_command_at) if self.last_command_at is not None else float("nan"),
            "contact_frames": sim.contact_frames,
            "checked_frames": sim.checked_frames,
            "max_contact_pairs": sim.max_contact_pairs,
            "contacts_now": ";".join(sim.last_contacts),
            "video_frames": len(sim.video_frames),
        }
        if sim.commands == 0:
            return OK, "holding the initial pose: no /robot/motor_cmd yet", values
        if self.rates["real_time_factor"] and self.rates["real_time_factor"] < 0.9:
            return WARN, f"physics behind real time (factor {self.rates['real_time_factor']:.2f})", values
        return OK, "running", values

    def destroy_node(self) -> None:
        if self.video_path and self.sim.video_frames:
            w, _, h = self.video_size.partition("x")
            try:
                out = self.sim.write_video(self.video_path, int(w), int(h), self.video_camera)
                self.get_logger().info(f"wrote {len(self.sim.video_frames)} frames to {out}")
            except Exception as exc:  # noqa: BLE001 - report, do not lose the shutdown
                self.get_logger().error(f"could not write the video {self.video_path}: {exc}")
        super().destroy_node()


def main(args=None) -> int:
    return run_node(SimNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
