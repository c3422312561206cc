"""recorder: records topics into a rosbag2 (MCAP storage) written with the ``rosbags`` library.

Subscriptions are raw (``create_subscription(..., raw=True)``): the CDR bytes rmw received go into
the bag unchanged, exactly what ``ros2 bag record`` stores, with no per-message conversion. Each
topic is subscribed once it has a publisher (checked every ``discovery_period``), with its type
from the ROS graph and a QoS matched to its publishers (reliable / transient_local only when every
publisher offers it, as rosbag2 does); the publishers' QoS is written to the bag's metadata.

The bag is self-describing: every connection carries its full message definition, the
robogesture_msgs types parsed from their installed .msg files with ``rosbags.typesys``
(``get_types_from_msg``), the standard ones from rosbags' Jazzy type store. The writer is closed
(MCAP summary, metadata.yaml) on shutdown: Ctrl-C, SIGTERM or a supervisor's stop.

A recorder that cannot close (SIGKILL, a crash, power loss) leaves an MCAP file without its summary
and no metadata.yaml: every ``flush_period`` the messages written so far are closed into an MCAP
chunk and flushed to disk, so such a file holds all but the last ``flush_period`` of the
recording; ``robogesture bag recover DIR`` reads it record by record and writes a complete bag
(robogesture/bag_recover.py). MCAP readers (the ``mcap`` library, Foxglove, ``ros2 bag`` after
``reindex``) read the closed bags. Parameters: :class:`robogesture.node_params.RecorderParams`
(config/recorder.yaml).
"""

from __future__ import annotations

import importlib
import time
from datetime import datetime
from pathlib import Path

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from robogesture import paths
from robogesture.node_params import RecorderParams
from robogesture_nodes.common import ERROR, OK, DiagnosticsPublisher, run_node
from robogesture_nodes.params import NodeParams

STORAGES = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
_INFINITE_NS = 0x7FFFFFFFFFFFFFFF
_INFINITE = QosTime(2147483647, 4294967295)  # how rosbag2 writes an infinite QoS duration


def message_class(msgtype: str):
    """The rclpy class of ``pkg/msg/Name``."""
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def msg_file(msgtype: str) -> Path | None:
    """The installed ``share/<pkg>/msg/<Name>.msg`` of a type (ament index), else the source tree's."""
    pkg, kind, name = msgtype.split("/")
    try:
        from ament_index_python.packages import get_package_share_directory

        path = Path(get_package_share_directory(pkg)) / kind / f"{name}.msg"
        if path.is_file():
            return path
    except (ImportError, LookupError, ValueError):
        pass
    path = paths.project_root() / "src" / pkg / kind / f"{name}.msg"
    return path if path.is_file() else None


def build_typestore() -> Typestore:
    """rosbags' Jazzy type store plus every robogesture_msgs message (from its .msg file)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    probe = msg_file("robogesture_msgs/msg/AudioChunk")
    if probe is not None:
        types = {}
        for f in sorted(probe.parent.glob("*.msg")):
            types.update(get_types_from_msg(f.read_text(), f"robogesture_msgs/msg/{f.stem}"))
        store.register(types)
    return store


def _qos_time(d: Duration) -> QosTime:
    ns = d.nanoseconds
    return _INFINITE if ns >= _INFINITE_NS or ns < 0 else QosTime(ns // 1_000_000_000, ns % 1_000_000_000)


def to_bag_qos(q: QoSProfile) -> Qos:
    """An rclpy QoS profile as rosbags' metadata Qos."""
    return Qos(
        QosHistory[q.history.name],
        int(q.depth),
        QosReliability[q.reliability.name],
        QosDurability[q.durability.name],
        _qos_time(q.deadline),
        _qos_time(q.lifespan),
        QosLiveliness[q.liveliness.name],
        _qos_time(q.liveliness_lease_duration),
        bool(q.avoid_ros_namespace_conventions),
    )


class RecorderNode(Node):
    def __init__(self) -> None:
        super().__init__("recorder")
        prm = NodeParams(self, RecorderParams).values
        topics = [prm.topics] if isinstance(prm.topics, str) else list(prm.topics)
        if not all(t.startswith("/") for t in topics):
            raise ValueError(f"parameter topics must be a list of absolute topic names, got {topics!r}")
        self.wanted = list(dict.fromkeys(topics))
        output, storage, version, period = prm.output, prm.storage, prm.bag_version, prm.discovery_period
        self.depth, flush_period = prm.depth, prm.flush_period
        self.split_bytes, self.split_s = prm.split_size_mb * 1e6, prm.split_duration_s

        self.typestore = build_typestore()
        base = Path(output) if output else paths.out_dir() / "bags" / datetime.now().strftime("%Y%m%d-%H%M%S")
        self.path = base
        n = 1
        while self.path.exists():  # e.g. a restarted recorder: never overwrite, write a new bag beside it
            self.path = base.with_name(f"{base.name}_{n}")
            n += 1
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.first_path, self.version, self.storage = self.path, version, storage
        self.parts = 1
        self._topics: dict[str, tuple[str, list[Qos]]] = {}  # topic -> (msgtype, offered QoS): for every part
        self._conns: dict[str, object] = {}  # topic -> the current part's connection
        self._latched: dict[str, bytes] = {}  # transient_local topic -> its last message (repeated in each part)
        self._open_part()
        self.counts: dict[str, int] = {}
        self.bytes = 0
        self.errors: dict[str, str] = {}  # topic -> why it is not recorded
        self.write_errors = 0
        self._subs = {}
        self._closed = False
        self._discover()
        self.discovery_timer = self.create_timer(period, self._discover)
        self.flushes = 0
        if flush_period > 0 and storage == "mcap":
            self.flush_timer = self.create_timer(flush_period, self._flush)
        self.diagnostics = DiagnosticsPublisher(self, self._status, prm.diagnostics_period)
        self.get_logger().info(f"recording {len(self.wanted)} topics to {self.path} ({storage}, rosbag2 v{version})")

    # ------------------------------------------------------------------ subscriptions
    def _discover(self) -> None:
        missing = [t for t in self.wanted if t not in self._subs and t not in self.errors]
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
                self.errors[topic] = f"{msgtype}: {type(exc).__name__}: {exc}"
                self.get_logger().error(f"cannot record {topic}: {self.errors[topic]}")

    def _ensure_type(self, msgtype: str) -> None:
        if msgtype in self.typestore.fielddefs:
            return
        path = msg_file(msgtype)
        if path is None:
            raise LookupError(f"no message definition for {msgtype} (neither in rosbags' store nor installed)")
        self.typestore.register(get_types_from_msg(path.read_text(), msgtype))

    def _subscribe(self, topic: str, msgtype: str, offered: list[QoSProfile]) -> None:
        self._ensure_type(msgtype)
        cls = message_class(msgtype)
        reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
        latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=self.depth,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )
        self._topics[topic] = (msgtype, [to_bag_qos(q) for q in offered])
        self._conns[topic] = self.writer.add_connection(
            topic, msgtype, typestore=self.typestore, offered_qos_profiles=self._topics[topic][1]
        )
        self.counts[topic] = 0

        def write(data: bytes, topic=topic, latched=latched) -> None:
            if self._closed:
                return
            now = self.get_clock().now().nanoseconds
            if self._split_due(now):
                self._next_part(now)
            try:
                self.writer.write(self._conns[topic], now, data)
            except Exception as exc:  # noqa: BLE001 - count, keep recording the rest
                self.write_errors += 1
                self.get_logger().error(f"{topic}: write failed: {exc!r}", throttle_duration_sec=5.0)
                return
            if latched:
                self._latched[topic] = bytes(data)
            self.counts[topic] += 1
            self.bytes += len(data)
            self.part_bytes += len(data)

        self._subs[topic] = self.create_subscription(cls, topic, write, qos, raw=True)
        self.get_logger().info(
            f"recording {topic} [{msgtype}] ({'reliable' if reliable else 'best effort'}"
            f"{', transient local' if latched else ''})"
        )

    # ------------------------------------------------------------------ parts (split_size_mb, split_duration_s)
    def _open_part(self) -> None:
        self.writer = Writer(self.path, version=self.version, storage_plugin=STORAGES[self.storage])
        self.writer.open()
        self.part_started: int | None = None  # ns of the part's first message
        self.part_bytes = 0

    def _split_due(self, now: int) -> bool:
        if self.part_started is None:
            self.part_started = now
            return False
        return bool(
            (self.split_bytes and self.part_bytes >= self.split_bytes)
            or (self.split_s and (now - self.part_started) * 1e-9 >= self.split_s)
        )

    def _next_part(self, now: int) -> None:
        """Close this bag and go on in ``<first>_part<N>``: each part a complete rosbag2; the latched
        topics' last messages open it, so each part holds the state they carry (the e-stop)."""
        self.writer.close()
        k = self.parts
        while (path := self.first_path.with_name(f"{self.first_path.name}_part{k}")).exists():
            k += 1  # never overwrite (a restarted recorder's earlier parts)
        self.path = path
        self.parts += 1
        self._open_part()
        self.part_started = now
        for topic, (msgtype, qos) in self._topics.items():
            self._conns[topic] = self.writer.add_connection(
                topic, msgtype, typestore=self.typestore, offered_qos_profiles=qos
            )
        for topic, data in self._latched.items():
            self.writer.write(self._conns[topic], now, data)
        self.get_logger().info(f"bag part {self.parts}: {self.path}")

    def _unflushed(self) -> int:
        """Messages written into the pending MCAP chunk, not yet on disk."""
        chunk = getattr(getattr(self.writer, "storage", None), "chunk", None)
        return 0 if chunk is None else sum(len(v) for v in chunk.msgs.values())

    def _flush(self) -> None:
        """Close the pending MCAP chunk and flush the file (rosbags writes a chunk only per 1 MiB)."""
        if self._closed or not self._unflushed():
            return
        try:
            self.writer.storage.close_chunk()
            self.writer.storage.bio.flush()
            self.flushes += 1
        except Exception as exc:  # noqa: BLE001 - keep recording; the close at the end still writes it all
            self.write_errors += 1
            self.get_logger().error(f"flushing the bag failed: {exc!r}", throttle_duration_sec=5.0)

    # ------------------------------------------------------------------ diagnostics / shutdown
    def _status(self):
        values: dict[str, object] = {
            "bag": str(self.path),
            "parts": self.parts,
            "storage": self.storage,
            "topics_recording": len(self._subs),
            "topics_waiting": ",".join(t for t in self.wanted if t not in self._subs and t not in self.errors),
            "messages": sum(self.counts.values()),
            "bytes": self.bytes,
            "write_errors": self.write_errors,
            "flushes": self.flushes,
            "unflushed_messages": self._unflushed(),
            **{f"count{t.replace('/', '_')}": n for t, n in self.counts.items()},
            **{f"error{t.replace('/', '_')}": e for t, e in self.errors.items()},
        }
        if self.errors or self.write_errors:
            return ERROR, f"{len(self.errors)} topic(s) not recordable, {self.write_errors} write errors", values
        waiting = len(self.wanted) - len(self._subs)
        message = f"recording {len(self._subs)} topics" + (f", {waiting} without publishers yet" if waiting else "")
        return OK, message, values

    def close_bag(self) -> None:
        if self._closed:
            return
        self._closed = True
        t = time.perf_counter()
        self.writer.close()
        self.get_logger().info(
            f"bag closed: {self.path} ({sum(self.counts.values())} messages, {time.perf_counter() - t:.2f} s to close)"
        )

    def destroy_node(self) -> None:
        self.close_bag()
        super().destroy_node()


def main(args=None) -> int:
    return run_node(RecorderNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
