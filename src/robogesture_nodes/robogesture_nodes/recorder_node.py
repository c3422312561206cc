"""recorder: records topics into a rosbag2 (MCAP storage) written with the ``rosbags`` library.

Thin adapter around :class:`robogesture.recording.BagRecorder` (the bag, its parts, message
definitions and QoS choices; its module doc has the rules). Subscriptions are raw
(``create_subscription(..., raw=True)``): the CDR bytes rmw received go into the bag unchanged,
exactly what ``ros2 bag record`` stores, with no per-message conversion. Each topic is subscribed
once it has a publisher (checked every ``discovery_period``), with its type from the ROS graph and
a QoS matched to its publishers; the publishers' QoS is written to the bag's metadata. The bag is
self-describing (every connection carries its full message definition). The writer is closed (MCAP
summary, metadata.yaml) on shutdown: Ctrl-C, SIGTERM or a supervisor's stop; every
``flush_period`` the pending MCAP chunk goes to disk, so a recorder that cannot close (SIGKILL, a
crash) leaves a file that ``robogesture bag recover DIR`` completes. docs/GRAPH.md "recorder".
Parameters: :class:`robogesture.node_params.RecorderParams` (config/recorder.yaml).
"""

from __future__ import annotations

from pathlib import Path

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from robogesture.node_params import RecorderParams
from robogesture.recording import BagRecorder, default_output, ensure_type, matched_qos, message_class, to_bag_qos
from robogesture_nodes.common import DiagnosticsPublisher, run_node
from robogesture_nodes.params import NodeParams


class RecorderNode(Node):
    def __init__(self) -> None:
        super().__init__("recorder")
        prm = NodeParams(self, RecorderParams).values
        self.depth = prm.depth
        self.bag = BagRecorder(
            prm.topics,
            Path(prm.output) if prm.output else default_output(),
            storage=prm.storage,
            version=prm.bag_version,
            split_size_mb=prm.split_size_mb,
            split_duration_s=prm.split_duration_s,
        )
        self._subs = {}
        self._discover()
        self.discovery_timer = self.create_timer(prm.discovery_period, self._discover)
        if prm.flush_period > 0 and prm.storage == "mcap":
            self.flush_timer = self.create_timer(prm.flush_period, self._flush)
        self.diagnostics = DiagnosticsPublisher(self, self.bag.status, prm.diagnostics_period)
        self.get_logger().info(
            f"recording {len(self.bag.wanted)} topics to {self.bag.path} ({prm.storage}, rosbag2 v{prm.bag_version})"
        )

    # ------------------------------------------------------------------ subscriptions
    def _discover(self) -> None:
        missing = self.bag.missing()
        if not missing:
            return
        graph = dict(self.get_topic_names_and_types())
        for topic in missing:
            types = graph.get(topic)
            if not types:
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # only subscribers so far: wait for a publisher to match its QoS
            msgtype = types[0]
            if len(types) > 1:
                self.get_logger().warn(f"{topic} has several types {types}: recording {msgtype}")
            try:
                self._subscribe(topic, msgtype, [p.qos_profile for p in publishers])
            except Exception as exc:  # noqa: BLE001 - one unrecordable topic must not stop the others
                self.bag.fail(topic, f"{msgtype}: {type(exc).__name__}: {exc}")
                self.get_logger().error(f"cannot record {topic}: {self.bag.errors[topic]}")

    def _subscribe(self, topic: str, msgtype: str, offered: list[QoSProfile]) -> None:
        ensure_type(self.bag.typestore, msgtype)  # before the class: a missing definition is the reason
        cls = message_class(msgtype)
        reliable, latched = matched_qos(offered)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=self.depth,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )
        self.bag.add_topic(topic, msgtype, [to_bag_qos(q) for q in offered], latched)

        def write(data: bytes, topic=topic) -> None:
            now = self.get_clock().now().nanoseconds
            if self.bag.split_due(now):
                path = self.bag.next_part(now)
                self.get_logger().info(f"bag part {self.bag.parts}: {path}")
            error = self.bag.write(topic, now, data)
            if error is not None:
                self.get_logger().error(f"{topic}: write failed: {error!r}", throttle_duration_sec=5.0)

        self._subs[topic] = self.create_subscription(cls, topic, write, qos, raw=True)
        self.get_logger().info(
            f"recording {topic} [{msgtype}] ({'reliable' if reliable else 'best effort'}"
            f"{', transient local' if latched else ''})"
        )

    # ------------------------------------------------------------------ disk / shutdown
    def _flush(self) -> None:
        error = self.bag.flush()
        if error is not None:
            self.get_logger().error(f"flushing the bag failed: {error!r}", throttle_duration_sec=5.0)

    def close_bag(self) -> None:
        seconds = self.bag.close()
        if seconds is not None:
            messages = sum(self.bag.counts.values())
            self.get_logger().info(f"bag closed: {self.bag.path} ({messages} messages, {seconds:.2f} s to close)")

    def destroy_node(self) -> None:
        self.close_bag()
        super().destroy_node()


def main(args=None) -> int:
    return run_node(RecorderNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
