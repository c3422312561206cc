"""foxglove: the live view. Serves the graph to the Foxglove app over the Foxglove WebSocket protocol.

Thin adapter: the transforms and message conversions are robogesture.live_view, the bookkeeping
(the inputs viewers need, the robot model, the /tf throttle, the channels and their counters) is
robogesture.live_view_state, both ROS-free and tested. This node subscribes to the ROS topics, hands
the messages to them and logs the results on the channels of a foxglove-sdk WebSocket server bound
to 127.0.0.1 (``port``, default 8765; 0 = any free port, reported on /diagnostics and in the log).
A ROS topic is subscribed only while a viewer subscribes to a channel it feeds; /joint_states
(250 Hz) is not handed to a callback per message: each tick takes the newest sample from a
keep-last-1 reader and converts only that one. Read-only and local: the only capability is
``assets`` and the only asset the URDF; docs/GRAPH.md "Live view (Foxglove)" has the channels,
the costs and the security notes. Parameters: :class:`robogesture.node_params.FoxgloveParams`
(config/foxglove.yaml).
"""

from __future__ import annotations

import time

import foxglove
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from robogesture import live_view as lv
from robogesture import live_view_state as lvs
from robogesture.node_params import FoxgloveParams
from robogesture.robot import RobotConfig
from robogesture_msgs.msg import AlignerFeatures, AudioChunk
from robogesture_nodes.common import QOS_ROBOT_DESCRIPTION, DiagnosticsPublisher, run_node, sub_qos
from robogesture_nodes.description_pub import robot_description_path
from robogesture_nodes.params import NodeParams

HOST = "127.0.0.1"  # localhost only, deliberately not a parameter: the server has no authentication
URDF_ASSET = "package://robogesture_nodes/description/g1_brainco.urdf"
FOLLOW_PERIOD = 0.25  # s between checks of which channels viewers subscribe to (the ROS side follows)
QOS_NEWEST = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


class FoxgloveNode(Node):
    def __init__(self) -> None:
        super().__init__("foxglove")
        p = NodeParams(self, FoxgloveParams).values
        self.pose_topic = p.pose_topic
        self.cfg = RobotConfig.load()
        placement = lvs.root_placement(self.cfg.description["bodies"][0], p.root_frame, self.cfg.ros_joint_suffix)
        path = robot_description_path()
        self.robot = lvs.RobotModel(path.read_text(), str(path), placement)
        self.live = lvs.LiveChannels()
        self.stats = self.live.stats
        self.tf = lvs.TfThrottle()
        self.server = foxglove.start_server(
            name="robogesture", host=HOST, port=p.port, server_listener=self, asset_handler=self._asset, capabilities=[]
        )
        self.port = self.server.port
        # ROS topic -> (type, QoS, callback); None: /joint_states, whose keep-last-1 reader is on a node no
        # executor spins (a callback per message at 250 Hz cost 20 % of a core); each tick takes its newest.
        # use_global_arguments=False: that node is not renamed by -r __node:=
        self._reader = Node(f"{self.get_name()}_joint_states_reader", use_global_arguments=False)
        self.feeds = lvs.input_feeds(self.pose_topic)
        self.inputs = {
            lv.JOINT_STATES: (JointState, QOS_NEWEST, None),
            lv.JOINT_CMD: (JointState, sub_qos(lv.JOINT_CMD), self._on_joint_cmd),
            lv.AUDIO: (AudioChunk, sub_qos(lv.AUDIO), self._on_audio),
            lvs.FEATURES: (AlignerFeatures, sub_qos(lvs.FEATURES), self._on_features),
            lv.DIAGNOSTICS: (DiagnosticArray, sub_qos(lv.DIAGNOSTICS), self._on_diagnostics),
        }
        self.ros_subs: dict[str, object] = {}
        self._retired_subs: list[object] = []
        self.create_timer(FOLLOW_PERIOD, self._follow_viewers)
        self.create_subscription(String, lv.ROBOT_DESCRIPTION, self._on_description, QOS_ROBOT_DESCRIPTION)
        self.create_timer(1.0 / p.tf_rate, self._tick)
        self.diagnostics = DiagnosticsPublisher(self, self._status, p.diagnostics_period)
        self.get_logger().info(f"Foxglove WebSocket on ws://{HOST}:{self.port} (layout: config/foxglove_layout.json)")

    # ------------------------------------------------------------------ the robot and the viewers
    def _on_description(self, msg: String) -> None:
        try:
            changed = self.robot.replace(msg.data, lv.ROBOT_DESCRIPTION)
        except (ValueError, SyntaxError) as exc:  # ET.ParseError is a SyntaxError
            self._error(lv.ROBOT_DESCRIPTION, f"unusable URDF on /robot_description: {exc}")
            return
        if changed:
            self.live.log(lv.ROBOT_DESCRIPTION, self.robot.description)

    def _follow_viewers(self) -> None:
        """Subscribe to each ROS input while a viewer subscribes to a channel it feeds; unsubscribe after."""
        wanted = lvs.wanted_inputs(self.feeds, self._wanted)
        for topic, (msg_type, qos, callback) in self.inputs.items():
            node = self if callback is not None else self._reader
            if topic in wanted and topic not in self.ros_subs:
                raw = callback is None
                self.ros_subs[topic] = node.create_subscription(msg_type, topic, callback or _unused, qos, raw=raw)
            elif topic not in wanted and topic in self.ros_subs:
                sub = self.ros_subs.pop(topic)
                node.destroy_subscription(sub)
                # kept referenced: the supervisor's hearing check (common.GraphHearing) knows the subscriptions
                # it counts by id(), which a new subscription would reuse once this object is freed
                self._retired_subs.append(sub)

    def _tick(self) -> None:
        """/tf from the latest pose (when it is new, or a second went by) and the latest /joint_states."""
        reader = self.ros_subs.get(lv.JOINT_STATES)
        taken = reader.handle.take_message(JointState, True) if reader is not None else None
        if taken is not None:  # the newest /joint_states since the last tick, serialized
            if self.pose_topic == lv.JOINT_STATES:
                self.tf.update(taken[0])
            if self._wanted(lv.JOINT_STATES):
                msg = deserialize_message(taken[0], JointState)
                self._convert(lv.JOINT_STATES, lambda: lv.joint_states(msg, self.robot.urdf_name))
        due, pose = self.tf.take(time.monotonic(), self._wanted(lv.TF))
        if not due:
            return
        stamp = self.get_clock().now().nanoseconds
        kin = self.robot.kin
        if pose is not None:
            if isinstance(pose, bytes):
                pose = deserialize_message(pose, JointState)
            try:
                self.stats.unknown_joints.update(kin.update(list(pose.name), list(pose.position)))
            except ValueError as exc:
                self._error(lv.TF, str(exc))
                return
            stamp = lv.stamp_ns(pose.header.stamp) or stamp
        self._convert(lv.TF, lambda: lv.frame_transforms(kin.transforms(), stamp))

    # ------------------------------------------------------------------ the stream
    def _on_joint_cmd(self, msg: JointState) -> None:
        if self.pose_topic == lv.JOINT_CMD:
            self.tf.update(msg)
        if self._wanted(lv.JOINT_CMD):
            self._convert(lv.JOINT_CMD, lambda: lv.joint_states(msg, self.robot.urdf_name))

    def _on_audio(self, msg: AudioChunk) -> None:
        if self._wanted(lv.AUDIO):
            self._convert(lv.AUDIO, lambda: lv.raw_audio(msg))
        if self._wanted(lv.AUDIO_LEVEL):
            self._convert(lv.AUDIO_LEVEL, lambda: lv.audio_level(msg))

    def _on_features(self, msg: AlignerFeatures) -> None:
        if self._wanted(lv.GESTURE_CLASS) and msg.frames > 0:  # frames 0: the end-of-utterance marker
            self._convert(lv.GESTURE_CLASS, lambda: lv.gesture_class(msg))
        if self._wanted(lv.BEAT):
            self._convert(lv.BEAT, lambda: lv.beat_frames(msg, float(self.cfg.fps)))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        if self._wanted(lv.DIAGNOSTICS):
            self._convert(lv.DIAGNOSTICS, lambda: lv.diagnostic_array(msg))

    # ------------------------------------------------------------------ channels
    def _wanted(self, topic: str) -> bool:
        return self.live.wanted(topic)

    def _convert(self, topic: str, make) -> None:
        """Log ``make()`` on ``topic``; a message that does not convert is counted and logged."""
        why = self.live.convert(topic, make)
        if why is not None:
            self._error(topic, why)

    def _error(self, topic: str, text: str) -> None:
        self.get_logger().warn(self.stats.error(topic, text), throttle_duration_sec=5.0)

    # ------------------------------------------------------------------ foxglove.websocket.ServerListener
    def on_subscribe(self, client, channel) -> None:
        """A client subscribed (a server thread): the URDF goes to it at once, as a latched topic would."""
        self.stats.subscriptions += 1
        if channel.topic == lv.ROBOT_DESCRIPTION:
            self.live.log(lv.ROBOT_DESCRIPTION, self.robot.description, sink_id=client.id)

    def on_unsubscribe(self, client, channel) -> None:
        self.stats.subscriptions = max(0, self.stats.subscriptions - 1)

    def _asset(self, uri: str) -> bytes | None:
        """fetchAsset: the URDF for its package:// URI, nothing else (no file system behind it)."""
        return self.robot.urdf_bytes if uri == URDF_ASSET else None

    # ------------------------------------------------------------------ diagnostics / shutdown
    def _status(self):
        url = f"ws://{HOST}:{self.port}"
        return self.stats.status(url, self.port, self.pose_topic, self.robot.source, self.ros_subs)

    def destroy_node(self) -> None:
        self.server.stop()
        self._reader.destroy_node()
        super().destroy_node()


def _unused(_msg) -> None:
    """The callback of a subscription that no executor runs (its messages are taken by the tick)."""


def main(args=None) -> int:
    return run_node(FoxgloveNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
