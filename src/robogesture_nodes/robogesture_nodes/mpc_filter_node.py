"""mpc_filter: /gesture/motion_raw -> MPC safety filter -> timed playout -> /robot/joint_cmd at 30 Hz.

Thin adapter around :class:`robogesture.filter_stream.FilterStream` (which runs
:class:`robogesture.safety.SafetyFilter` and :class:`robogesture.playout.PlayoutScheduler`; the
rules are in its module doc) and :class:`robogesture.filter_stream.PlayoutThread`:

1. each MotionChunk is validated (joint names mapped onto the config order, shape, fps, finite
   values, stamp, seq); a bad chunk is rejected with its reason on /diagnostics, nothing else changes;
2. its frames are filtered in one streaming ``filter_chunk`` call, continuing from the previous
   chunk's last safe frame; a new utterance resets the filter to the measured pose (/joint_states,
   when fresh), else the last commanded frame, else the rest pose;
3. the safe frames go to the playout scheduler: frame k is commanded at audio time + k / fps +
   ``playout_delay``; a chunk that comes too late is reported, its past frames skipped, never shifted;
   with ``adaptive_playout`` the delay follows the measured need of the chunks (from the next
   utterance on; published latched on /pipeline/playout_delay for the speaker playback and the
   generator's deadlines);
4. a playout thread publishes each due frame as sensor_msgs/JointState (names in config order,
   positions, velocities as backward differences, header.stamp = playout time) the moment its
   time comes, without waiting for the executor.

E-stop belongs to the g1_bridge: this node keeps publishing while /robot/estop is latched and the
bridge ignores the commands. Parameters: robogesture.node_params.MpcFilterParams, set in
config/mpc_filter.yaml; the filter's margins ``dist_th`` and ``activation_margin`` can change while
it runs (from the next chunk). Timing model: docs/GRAPH.md.
"""

from __future__ import annotations

import sys

from rclpy.node import Node
from sensor_msgs.msg import JointState, TimeReference
from std_msgs.msg import Float64MultiArray

from robogesture.diagnostics import Rejections, SinceLastReport
from robogesture.filter_stream import FilterStream, PlayoutThread
from robogesture.node_params import MpcFilterParams
from robogesture.robot import RobotConfig
from robogesture.utterance import InputRejected
from robogesture_msgs.msg import MotionChunk
from robogesture_nodes.common import (
    ERROR,
    OK,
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
from robogesture_nodes.params import NodeParams
from robogesture_nodes.pipeline_timing import (
    AHEAD_TOPIC,
    DELAY_TOPIC,
    QOS_DELAY,
    QOS_TIMING,
    AudioArrivalLog,
    delay_msg,
)
from robogesture_nodes.pipeline_timing import TOPIC as TIMING_TOPIC


class MpcFilterNode(Node):
    def __init__(self) -> None:
        super().__init__("mpc_filter")
        self.params = NodeParams(self, MpcFilterParams, self._apply_params)
        p = self.params.values
        self.cfg = RobotConfig.load(p.robot_config or None)
        self.arrivals = AudioArrivalLog()
        self.stream = FilterStream(p, self.cfg, lambda: now_sec(self), arrival=self.arrivals.arrival)
        if p.gil_switch_interval > 0:
            # the playout thread must get the interpreter back within ~1 ms while a chunk is filtered
            sys.setswitchinterval(p.gil_switch_interval)
        use_sim_time = bool(self.get_parameter("use_sim_time").value)
        # robot-facing topics: Unitree's names out (robot.yaml ros_joint_suffix), either form in
        self.conv = JointStateConverter(self.cfg.ros_joint_names, aliases=self.cfg.joint_names)
        self.meas_conv = JointStateConverter(self.cfg.ros_joint_names, aliases=self.cfg.joint_names)
        self.chunks_received = 0
        self.rejections = Rejections()
        self._since = SinceLastReport("filter_errors", "rejected_chunks", "late_chunks")

        self.cmd_pub = self.create_publisher(JointState, "/robot/joint_cmd", pub_qos("/robot/joint_cmd"))
        self.create_subscription(MotionChunk, "/gesture/motion_raw", self._on_chunk, sub_qos("/gesture/motion_raw"))
        self.create_subscription(JointState, "/joint_states", self._on_measured, sub_qos("/joint_states"))
        self.create_subscription(TimeReference, TIMING_TOPIC, self._on_timing, QOS_TIMING)
        self.delay_pub = self.create_publisher(Float64MultiArray, DELAY_TOPIC, QOS_DELAY)
        self.delay_pub.publish(delay_msg(p.playout_delay, -1.0))  # the initial delay, latched
        self.stream.on_delay = self._on_delay
        self.ahead_pub = self.create_publisher(Float64MultiArray, AHEAD_TOPIC, QOS_DELAY)
        self.stream.on_ahead_delay = self._on_ahead_delay
        self.diagnostics = DiagnosticsPublisher(self, self._status, p.diagnostics_period)

        # with sim time the ROS clock may run at any pace: re-read it at least every 10 ms
        self.playout = PlayoutThread(
            self.stream.sched,
            self.stream.lock,
            lambda: now_sec(self),
            self._frame_msg,
            self.cmd_pub.publish,
            0.01 if use_sim_time else 0.5,
            p.playout_priority,
            self.get_logger().warn,
        )
        self.stream.on_queued = self.playout.wake
        self.playout.start()
        self.get_logger().info(
            f"mpc_filter: playout delay {p.playout_delay:.3f} s, {self.cfg.fps} fps, late policy "
            f"{p.late_policy} (max lag {p.max_lag * 1e3:.1f} ms), {len(self.stream.collision)} collision pairs"
        )

    def _apply_params(self, new: MpcFilterParams, changed: frozenset[str]) -> str | None:
        """The run-time parameters (dist_th, activation_margin; < 0 = filter.yaml's): the filter uses
        them from the next chunk (chunks are filtered in this executor's thread, one at a time)."""
        return self.stream.set_margins(new)

    # ------------------------------------------------------------------ input
    def _on_measured(self, msg: JointState) -> None:
        parsed = self.meas_conv.from_msg(msg)
        if parsed is not None:
            self.stream.measured(parsed[0], now_sec(self))

    def _on_timing(self, msg: TimeReference) -> None:
        self.arrivals.add(to_sec(msg.header.stamp), to_sec(msg.time_ref))

    def _on_delay(self, delay: float, effective_from: float) -> None:
        """Adaptive playout: a new delay from the next utterance that starts after ``effective_from``."""
        self.delay_pub.publish(delay_msg(delay, effective_from))
        a = self.stream.adapter
        self.get_logger().info(
            f"playout delay {delay:.2f} s from the next utterance on (need p99 "
            f"{a.need_p99:.3f} s over {len(a.need)} chunks)"
        )

    def _on_ahead_delay(self, delay: float) -> None:
        """Replies ahead of real time: the delay their first chunk needs, for the speaker's next reply."""
        self.ahead_pub.publish(Float64MultiArray(data=[float(delay)]))
        a = self.stream.ahead_adapter
        self.get_logger().info(
            f"ahead delay {delay:.2f} s for the next replies (first-chunk need p99 {a.need_p99:.3f} s over "
            f"{len(a.need)} replies)"
        )

    def _reject(self, reason: str, detail: str, msg: MotionChunk) -> None:
        what = self.rejections.add(reason, f"seq {msg.seq} ({msg.utterance_id!r}): {reason}: {detail}")
        self.get_logger().warn(f"chunk rejected: {what}")

    def _on_chunk(self, msg: MotionChunk) -> None:
        self.chunks_received += 1
        now, stamp, utt, seq = now_sec(self), to_sec(msg.header.stamp), str(msg.utterance_id), int(msg.seq)
        try:
            Q = self.stream.frames_of(
                msg.fps, msg.joint_names, msg.positions, msg.frames, msg.end_of_utterance, stamp, now
            )
            res = self.stream.push(utt, seq, Q, stamp, bool(msg.end_of_utterance), now).playout
        except InputRejected as exc:
            self._reject(exc.reason, str(exc), msg)
            return
        if res.late:
            self.get_logger().warn(
                f"late chunk seq {seq} ({utt!r}): frame 0 due {res.lateness * 1e3:.1f} ms ago; "
                f"{res.late_frames} past frames skipped, {res.queued} play at their own times"
            )

    # ------------------------------------------------------------------ output
    def _frame_msg(self, f) -> JointState:
        """A playout frame as the /robot/joint_cmd message (header.stamp = its playout time)."""
        return self.conv.to_msg(f.q, f.dq, stamp=to_stamp(f.stamp))

    # ------------------------------------------------------------------ diagnostics
    def _status(self):
        values = self.stream.diagnostics()
        lag = self.playout.lag_summary()
        values.update(
            chunks_received=self.chunks_received,
            rejected_chunks=self.rejections.count,
            frames_published=self.playout.frames_published,
            joint_cmd_rate_hz=self.playout.rate_hz(),
            publish_lag_ms_min=lag["min"],
            publish_lag_ms_median=lag["median"],
            publish_lag_ms_p99=lag["p99"],
            publish_lag_ms_max=lag["max"],
            rejected_by_reason=self.rejections.summary(),
            last_reject=self.rejections.last,
            parameter_changes=self.params.changes,
            playout_priority=self.playout.priority if not self.playout.priority_error else 0,
        )
        grown = self._since.update(values)
        if grown["filter_errors"]:
            return ERROR, "safety filter failed on a chunk (rejected)", values
        new_late, new_rejects = grown["late_chunks"], grown["rejected_chunks"]
        if new_late or new_rejects:
            parts = [f"{new_late} late chunk(s)"] if new_late else []
            parts += [f"{new_rejects} rejected chunk(s)"] if new_rejects else []
            return WARN, ", ".join(parts) + " since the last report", values
        if values["pending_frames"]:
            return OK, "playing", values
        return OK, "idle: waiting for /gesture/motion_raw", values

    def destroy_node(self) -> None:
        self.playout.stop(timeout=2.0)
        super().destroy_node()


def main(args=None) -> int:
    return run_node(MpcFilterNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
