"""foxglove: the live view. Serves the graph to the Foxglove app over the Foxglove WebSocket protocol.

Thin adapter: the transforms and the message conversions are robogesture.live_view (ROS-free,
tested); this node subscribes to the ROS topics, hands the messages to it and logs the results on
the channels of a foxglove-sdk WebSocket server bound to 127.0.0.1 (``port``, default 8765; 0 = any
free port, reported on /diagnostics and in the log). Channels (live_view.CHANNELS): /tf (the link
transforms from ``pose_topic``, at most ``tf_rate`` Hz, and at least once a second), /robot_description
(the URDF: the committed file until the sim's latched topic arrives; sent again to every client
that subscribes, as a latched topic would be), /robot/joint_cmd and /joint_states
(foxglove.JointStates), /audio/chunk (RawAudio) and /audio/level, /gesture/class and /gesture/beat
(from /gesture/features), /diagnostics. The node subscribes to a ROS topic only while a viewer
subscribes to a channel it feeds (checked 4 times a second): with no viewer it costs next to
nothing. /joint_states (250 Hz) is not handed to a callback per message: each tick takes the newest
sample from a keep-last-1 reader and converts only that one.

Read-only and local: the only capability is ``assets`` (a viewer cannot publish, call services or
set parameters), the only asset served is the URDF (``package://robogesture_nodes/description/
g1_brainco.urdf``), and the socket listens on localhost only; docs/GRAPH.md "Live view (Foxglove)".
Parameters: config/foxglove.yaml.
"""

from __future__ import annotations

import json
import time

import foxglove
from diagnostic_msgs.msg import DiagnosticArray
from foxglove import channels as fox_channels
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from robogesture import live_view as lv
from robogesture.robot import RobotConfig
from robogesture_msgs.msg import AlignerFeatures, AudioChunk
from robogesture_nodes.common import (
    OK,
    QOS_ROBOT_DESCRIPTION,
    WARN,
    DiagnosticsPublisher,
    declare,
    run_node,
    sub_qos,
)
from robogesture_nodes.description_pub import robot_description_path

HOST = "127.0.0.1"  # localhost only, deliberately not a parameter: the server has no authentication
URDF_ASSET = "package://robogesture_nodes/description/g1_brainco.urdf"
IDLE_TF_PERIOD = 1.0  # s: /tf goes out at least this often, so a viewer that joins a still robot sees it
FOLLOW_PERIOD = 0.25  # s between checks of which channels viewers subscribe to (the ROS side follows)
FEATURES = "/gesture/features"
QOS_NEWEST = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


class FoxgloveNode(Node):
    def __init__(self) -> None:
        super().__init__("foxglove")
        port = declare(self, "port", 8765, "TCP port on 127.0.0.1 (0 = any free port)")
        if not 0 <= port <= 65535:
            raise ValueError(f"parameter port must be in [0, 65535], got {port}")
        self.pose_topic = declare(
            self,
            "pose_topic",
            lv.JOINT_STATES,
            "JointState topic the 3D pose follows (/joint_states: measured; /robot/joint_cmd: commanded)",
        )
        if self.pose_topic not in (lv.JOINT_STATES, lv.JOINT_CMD):
            raise ValueError(
                f"parameter pose_topic must be {lv.JOINT_STATES} or {lv.JOINT_CMD}, got {self.pose_topic!r}"
            )
        tf_rate = declare(self, "tf_rate", 30.0, "Hz, most /tf messages per second")
        if not tf_rate > 0:
            raise ValueError(f"parameter tf_rate must be positive, got {tf_rate}")
        root_frame = declare(self, "root_frame", "world", "frame the robot's root link (pelvis) hangs from")
        self.cfg = RobotConfig.load()
        self.fps = float(self.cfg.fps)
        root = self.cfg.description["bodies"][0]  # the MJCF's placement of the pelvis in the world
        self.root_placement = dict(
            root_frame=root_frame,
            root_xyz=root.get("pos", (0, 0, 0)),
            root_rotation=_xyzw(root.get("quat", (1, 0, 0, 0))),
            suffix=self.cfg.ros_joint_suffix,
        )
        self.urdf_source = str(robot_description_path())
        self._set_description(robot_description_path().read_text())

        self.counts: dict[str, int] = dict.fromkeys(lv.CHANNELS, 0)
        self.errors: dict[str, int] = {}
        self.last_error = ""
        self.unknown_joints: set[str] = set()
        self.subscriptions_active = 0
        self.channels = {}
        for topic, (schema, _source) in lv.CHANNELS.items():
            if isinstance(schema, str):
                self.channels[topic] = getattr(fox_channels, f"{schema}Channel")(topic)
            else:
                self.channels[topic] = foxglove.Channel(topic, schema=schema)
        self.server = foxglove.start_server(
            name="robogesture", host=HOST, port=port, server_listener=self, asset_handler=self._asset, capabilities=[]
        )
        self.port = self.server.port

        self._pose: JointState | bytes | None = None  # the latest message of pose_topic (raw: /joint_states)
        self._pose_new = False
        self._measured: bytes | None = None  # the latest /joint_states, serialized (sent throttled, with /tf)
        self._measured_new = False
        self._last_tf = 0.0
        # ROS topic -> (type, QoS, callback, raw, the Foxglove channels it feeds): subscribed only while a
        # viewer subscribes to one of those channels. /joint_states (250 Hz) is not spun at all: a callback
        # per message cost 20 % of a core here; its reader keeps the newest sample only and each tick takes
        # that (as rclpy.wait_for_message does), on a node of its own that no executor spins
        pose_feeds = (lv.TF,)
        self._reader = Node(
            f"{self.get_name()}_joint_states_reader", use_global_arguments=False
        )  # not renamed by -r __node:=
        self.inputs = {
            lv.JOINT_STATES: (
                JointState,
                QOS_NEWEST,
                None,
                True,
                (lv.JOINT_STATES, *(pose_feeds if self.pose_topic == lv.JOINT_STATES else ())),
            ),
            lv.JOINT_CMD: (
                JointState,
                sub_qos(lv.JOINT_CMD),
                self._on_joint_cmd,
                False,
                (lv.JOINT_CMD, *(pose_feeds if self.pose_topic == lv.JOINT_CMD else ())),
            ),
            lv.AUDIO: (AudioChunk, sub_qos(lv.AUDIO), self._on_audio, False, (lv.AUDIO, lv.AUDIO_LEVEL)),
            FEATURES: (AlignerFeatures, sub_qos(FEATURES), self._on_features, False, (lv.GESTURE_CLASS, lv.BEAT)),
            lv.DIAGNOSTICS: (DiagnosticArray, sub_qos(lv.DIAGNOSTICS), self._on_diagnostics, False, (lv.DIAGNOSTICS,)),
        }
        self.ros_subs: dict[str, object] = {}
        self._retired_subs: list[object] = []
        self.create_timer(FOLLOW_PERIOD, self._follow_viewers)
        self.create_subscription(String, lv.ROBOT_DESCRIPTION, self._on_description, QOS_ROBOT_DESCRIPTION)
        self.create_timer(1.0 / tf_rate, self._tick)
        self.diagnostics = DiagnosticsPublisher(self, self._status, declare(self, "diagnostics_period", 1.0))
        self.get_logger().info(f"Foxglove WebSocket on ws://{HOST}:{self.port} (layout: config/foxglove_layout.json)")

    # ------------------------------------------------------------------ the robot
    def _set_description(self, text: str) -> None:
        self.kin = lv.UrdfKinematics(text, **self.root_placement)  # raises on a broken URDF
        self.description = json.dumps(lv.robot_description(text)).encode()
        self.urdf_bytes = text.encode()

    def _on_description(self, msg: String) -> None:
        if msg.data.encode() == self.urdf_bytes:
            return
        q = dict(self.kin.q)
        try:
            self._set_description(msg.data)
        except (ValueError, SyntaxError) as exc:  # ET.ParseError is a SyntaxError
            self._error(lv.ROBOT_DESCRIPTION, f"unusable URDF on /robot_description: {exc}")
            return
        self.kin.update(list(q), list(q.values()))
        self.urdf_source = lv.ROBOT_DESCRIPTION
        self._log(lv.ROBOT_DESCRIPTION, self.description)

    def _follow_viewers(self) -> None:
        """Subscribe to each ROS input while a viewer subscribes to a channel it feeds; unsubscribe after."""
        for topic, (msg_type, qos, callback, raw, feeds) in self.inputs.items():
            wanted = any(self._wanted(c) for c in feeds)
            node = self if callback is not None else self._reader
            if wanted and topic not in self.ros_subs:
                self.ros_subs[topic] = node.create_subscription(msg_type, topic, callback or _unused, qos, raw=raw)
            elif not wanted and topic in self.ros_subs:
                sub = self.ros_subs.pop(topic)
                node.destroy_subscription(sub)
                # kept referenced: the supervisor's hearing check (common.GraphHearing) knows the subscriptions
                # it counts by id(), which a new subscription would reuse once this object is freed
                self._retired_subs.append(sub)
                if topic == lv.JOINT_STATES:
                    self._measured_new = False

    def _tick(self) -> None:
        """/tf from the latest pose (when it is new, or a second went by) and the latest /joint_states."""
        reader = self.ros_subs.get(lv.JOINT_STATES)
        taken = reader.handle.take_message(JointState, True) if reader is not None else None
        if taken is not None:  # the newest /joint_states since the last tick, serialized
            self._measured, self._measured_new = taken[0], True
            if self.pose_topic == lv.JOINT_STATES:
                self._pose, self._pose_new = taken[0], True
        if self._measured_new and self._wanted(lv.JOINT_STATES):
            msg = deserialize_message(self._measured, JointState)
            self._convert(lv.JOINT_STATES, lambda: lv.joint_states(msg, self._urdf_name))
        self._measured_new = False
        now = time.monotonic()
        if not self._wanted(lv.TF) or (not self._pose_new and now - self._last_tf < IDLE_TF_PERIOD):
            return
        msg, self._pose_new, self._last_tf = self._pose, False, now
        stamp = self.get_clock().now().nanoseconds
        if msg is not None:
            if isinstance(msg, bytes):
                msg = deserialize_message(msg, JointState)
            try:
                self.unknown_joints.update(self.kin.update(list(msg.name), list(msg.position)))
            except ValueError as exc:
                self._error(lv.TF, str(exc))
                return
            stamp = lv.stamp_ns(msg.header.stamp) or stamp
        self._convert(lv.TF, lambda: lv.frame_transforms(self.kin.transforms(), stamp))

    def _urdf_name(self, name: str) -> str:
        return self.kin.joint_name(name) or name

    # ------------------------------------------------------------------ the stream
    def _on_joint_cmd(self, msg: JointState) -> None:
        if self.pose_topic == lv.JOINT_CMD:
            self._pose, self._pose_new = msg, True
        if self._wanted(lv.JOINT_CMD):
            self._convert(lv.JOINT_CMD, lambda: lv.joint_states(msg, self._urdf_name))

    def _on_audio(self, msg: AudioChunk) -> None:
        if self._wanted(lv.AUDIO):
            self._convert(lv.AUDIO, lambda: lv.raw_audio(msg))
        if self._wanted(lv.AUDIO_LEVEL):
            self._convert(lv.AUDIO_LEVEL, lambda: lv.audio_level(msg))

    def _on_features(self, msg: AlignerFeatures) -> None:
        if self._wanted(lv.GESTURE_CLASS) and msg.frames > 0:  # frames 0: the end-of-utterance marker
            self._convert(lv.GESTURE_CLASS, lambda: lv.gesture_class(msg))
        if self._wanted(lv.BEAT):
            self._convert(lv.BEAT, lambda: lv.beat_frames(msg, self.fps))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        if self._wanted(lv.DIAGNOSTICS):
            self._convert(lv.DIAGNOSTICS, lambda: lv.diagnostic_array(msg))

    # ------------------------------------------------------------------ channels
    def _wanted(self, topic: str) -> bool:
        return self.channels[topic].has_sinks()

    def _convert(self, topic: str, make) -> None:
        """Log ``make()`` on ``topic`` (a list: each element); a message that does not convert is counted."""
        try:
            out = make()
        except (ValueError, TypeError) as exc:
            self._error(topic, str(exc))
            return
        for item in out if isinstance(out, list) else [out]:
            self._log(topic, item)

    def _log(self, topic: str, item, sink_id: int | None = None) -> None:
        channel = self.channels[topic]
        if isinstance(item, dict):
            item = json.dumps(item).encode()
        if isinstance(item, bytes):
            channel.log(item, sink_id=sink_id)
        else:
            channel.log(item)
        self.counts[topic] += 1

    def _error(self, topic: str, text: str) -> None:
        self.errors[topic] = self.errors.get(topic, 0) + 1
        self.last_error = f"{topic}: {text}"
        self.get_logger().warn(self.last_error, throttle_duration_sec=5.0)

    # ------------------------------------------------------------------ foxglove.websocket.ServerListener
    def on_subscribe(self, client, channel) -> None:
        """A client subscribed (a server thread): the URDF goes to it at once, as a latched topic would."""
        self.subscriptions_active += 1
        if channel.topic == lv.ROBOT_DESCRIPTION:
            self._log(lv.ROBOT_DESCRIPTION, self.description, sink_id=client.id)

    def on_unsubscribe(self, client, channel) -> None:
        self.subscriptions_active = max(0, self.subscriptions_active - 1)

    def _asset(self, uri: str) -> bytes | None:
        """fetchAsset: the URDF for its package:// URI, nothing else (no file system behind it)."""
        return self.urdf_bytes if uri == URDF_ASSET else None

    # ------------------------------------------------------------------ diagnostics / shutdown
    def _status(self):
        values: dict[str, object] = {
            "url": f"ws://{HOST}:{self.port}",
            "port": self.port,
            "pose_topic": self.pose_topic,
            "urdf": self.urdf_source,
            "subscriptions": self.subscriptions_active,
            "ros_inputs": ",".join(sorted(self.ros_subs)),
            "unknown_joints": ",".join(sorted(self.unknown_joints)),
            "last_error": self.last_error,
            **{f"sent{t.replace('/', '_')}": n for t, n in self.counts.items()},
            **{f"errors{t.replace('/', '_')}": n for t, n in self.errors.items()},
        }
        if self.errors:
            return WARN, f"{sum(self.errors.values())} message(s) not converted ({self.last_error})", values
        return OK, f"serving ws://{HOST}:{self.port}, {self.subscriptions_active} subscription(s)", values

    def destroy_node(self) -> None:
        self.server.stop()
        self._reader.destroy_node()
        super().destroy_node()


def _unused(_msg) -> None:
    """The callback of a subscription that no executor runs (its messages are taken by the tick)."""


def _xyzw(wxyz) -> tuple[float, float, float, float]:
    """An MJCF quaternion (w, x, y, z) as (x, y, z, w)."""
    w, x, y, z = (float(v) for v in wxyz)
    return (x, y, z, w)


def main(args=None) -> int:
    return run_node(FoxgloveNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
