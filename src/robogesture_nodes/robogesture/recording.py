"""The recorder node's bag logic (ROS-free): topics, message definitions, QoS, the bag and its parts.

robogesture_nodes/recorder_node.py finds each wanted topic's publishers in the ROS graph,
subscribes raw (the CDR bytes as received) and hands every message to a :class:`BagRecorder`,
which writes a rosbag2 with the ``rosbags`` library (docs/GRAPH.md "recorder"):

- **Topics**: :func:`wanted_topics` checks the ``topics`` parameter (absolute names, each once);
  :meth:`BagRecorder.missing` are those neither recorded nor failed yet, which the node keeps
  looking for (a topic is subscribed once it has a publisher).
- **Message definitions**: the bag is self-describing; :func:`build_typestore` is rosbags' Jazzy
  store plus every robogesture_msgs type parsed from its installed .msg file (:func:`msg_file`), and
  :func:`ensure_type` adds any other installed type a topic turns out to have.
- **QoS**: :func:`matched_qos` chooses the subscription's reliability and durability from the
  publishers' offers (reliable / transient_local only when every publisher offers it, as rosbag2
  does); :func:`to_bag_qos` writes those offers into metadata.yaml.
- **The bag** never overwrites a directory (:func:`unique_path`: ``_1``, ``_2`` ... beside it).
  Long recordings split by size or duration (:meth:`BagRecorder.split_due`,
  :meth:`BagRecorder.next_part`) into ``<first>_part1``, ``_part2`` ..., each a complete rosbag2
  that starts with the last message of every latched topic (each part knows the e-stop state).
  :meth:`BagRecorder.flush` closes the pending MCAP chunk and flushes it, so a killed recorder
  loses at most one ``flush_period`` (robogesture/bag_recover.py makes such a file whole again).
- **Diagnostics**: :meth:`BagRecorder.status`.

Times are the node's ROS clock in integer nanoseconds, passed in.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Sequence
from datetime import datetime
from pathlib import Path

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from robogesture import paths
from robogesture.node_status import ERROR, OK

STORAGES = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
_INFINITE_NS = 0x7FFFFFFFFFFFFFFF
_INFINITE = QosTime(2147483647, 4294967295)  # how rosbag2 writes an infinite QoS duration


# ---------------------------------------------------------------------------------------------- topics and types
def wanted_topics(topics: str | Sequence[str]) -> list[str]:
    """The ``topics`` parameter (one name or a list) as a list of absolute names, each once, in order."""
    topics = [topics] if isinstance(topics, str) else list(topics)
    if not all(t.startswith("/") for t in topics):
        raise ValueError(f"parameter topics must be a list of absolute topic names, got {topics!r}")
    return list(dict.fromkeys(topics))


def message_class(msgtype: str):
    """The rclpy class of ``pkg/msg/Name`` (imported from the installed package)."""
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


def ensure_type(store: Typestore, msgtype: str) -> None:
    """Register ``msgtype`` from its installed .msg file unless ``store`` has it; LookupError if none."""
    if msgtype in store.fielddefs:
        return
    path = msg_file(msgtype)
    if path is None:
        raise LookupError(f"no message definition for {msgtype} (neither in rosbags' store nor installed)")
    store.register(get_types_from_msg(path.read_text(), msgtype))


# ---------------------------------------------------------------------------------------------- QoS
def matched_qos(offered: Sequence) -> tuple[bool, bool]:
    """(reliable, transient_local) for a subscription that matches every offered publisher QoS.

    ``offered``: rclpy QoS profiles (their policies' names are read). Reliable only when every
    publisher is reliable, transient_local only when every one is (a late recorder still gets the
    latched e-stop); otherwise best effort / volatile, which match any publisher.
    """
    reliable = all(q.reliability.name == "RELIABLE" for q in offered)
    latched = all(q.durability.name == "TRANSIENT_LOCAL" for q in offered)
    return reliable, latched


def _qos_time(d) -> QosTime:
    ns = d.nanoseconds
    return _INFINITE if ns >= _INFINITE_NS or ns < 0 else QosTime(ns // 1_000_000_000, ns % 1_000_000_000)


def to_bag_qos(q) -> Qos:
    """An rclpy QoS profile as rosbags' metadata Qos (its policies by name, durations as QosTime)."""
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


# ---------------------------------------------------------------------------------------------- the bag
def default_output(now: datetime | None = None) -> Path:
    """``out/bags/<YYYYmmdd-HHMMSS>``: where ``output: ""`` records."""
    return paths.out_dir() / "bags" / (now or datetime.now()).strftime("%Y%m%d-%H%M%S")


def unique_path(base: Path) -> Path:
    """``base``, or ``base_1``, ``base_2`` ... if it exists (e.g. a restarted recorder's): never overwrite."""
    path, n = base, 1
    while path.exists():
        path = base.with_name(f"{base.name}_{n}")
        n += 1
    return path


class BagRecorder:
    """One recording: the wanted topics, the rosbag2 writer and its parts, the counters.

    ``add_topic`` once a topic's type and publishers' QoS are known, then ``write`` each raw
    message; ``split_due`` / ``next_part`` before a write rotate the bag when ``split_size_mb`` or
    ``split_duration_s`` (0 = off) is reached; ``close`` at the end (MCAP summary, metadata.yaml).
    """

    def __init__(
        self,
        topics: Sequence[str],
        output: Path,
        storage: str = "mcap",
        version: int = 9,
        split_size_mb: float = 0.0,
        split_duration_s: float = 0.0,
        typestore: Typestore | None = None,
    ) -> None:
        self.wanted = wanted_topics(topics)
        self.typestore = typestore if typestore is not None else build_typestore()
        self.path = unique_path(Path(output))
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.first_path, self.version, self.storage = self.path, version, storage
        self.split_bytes, self.split_s = split_size_mb * 1e6, split_duration_s
        self.parts = 1
        self._topics: dict[str, tuple[str, list[Qos]]] = {}  # topic -> (msgtype, offered QoS): for every part
        self._conns: dict[str, object] = {}  # topic -> the current part's connection
        self._latched_topics: set[str] = set()
        self._latched: dict[str, bytes] = {}  # transient_local topic -> its last message (repeated in each part)
        self.recording: list[str] = []  # topics subscribed and written
        self.errors: dict[str, str] = {}  # topic -> why it is not recorded
        self.counts: dict[str, int] = {}
        self.bytes = 0
        self.write_errors = 0
        self.flushes = 0
        self.closed = False
        self._open_part()

    # ------------------------------------------------------------------ topics
    def missing(self) -> list[str]:
        """Wanted topics neither recorded nor failed: the node waits for their publishers."""
        return [t for t in self.wanted if t not in self.recording and t not in self.errors]

    def add_topic(self, topic: str, msgtype: str, offered: list[Qos], latched: bool) -> None:
        """Record ``topic`` of ``msgtype`` (its definition goes into the bag) with the publishers' QoS.

        ``latched``: the subscription is transient_local; its last message opens each later part.
        """
        ensure_type(self.typestore, msgtype)
        self._topics[topic] = (msgtype, list(offered))
        self._conns[topic] = self.writer.add_connection(
            topic, msgtype, typestore=self.typestore, offered_qos_profiles=self._topics[topic][1]
        )
        if latched:
            self._latched_topics.add(topic)
        self.counts[topic] = 0
        self.recording.append(topic)

    def fail(self, topic: str, why: str) -> None:
        """``topic`` cannot be recorded (``why`` on /diagnostics); it is not looked for again."""
        self.errors[topic] = why
        if topic in self.recording:
            self.recording.remove(topic)

    # ------------------------------------------------------------------ messages
    def write(self, topic: str, now: int, data: bytes) -> Exception | None:
        """Write one raw message received at ``now`` (ns); a failure is counted and returned, not raised
        (one bad write must not stop the recording). Ignored once closed."""
        if self.closed:
            return None
        try:
            self.writer.write(self._conns[topic], now, data)
        except Exception as exc:  # noqa: BLE001 - count, keep recording the rest
            self.write_errors += 1
            return exc
        if topic in self._latched_topics:
            self._latched[topic] = bytes(data)
        self.counts[topic] += 1
        self.bytes += len(data)
        self.part_bytes += len(data)
        return None

    # ------------------------------------------------------------------ parts (split_size_mb, split_duration_s)
    def _open_part(self) -> None:
        self.writer = Writer(self.path, version=self.version, storage_plugin=STORAGES[self.storage])
        self.writer.open()
        self.part_started: int | None = None  # ns of the part's first message
        self.part_bytes = 0

    def split_due(self, now: int) -> bool:
        """Whether the message at ``now`` (ns) belongs in a new part (the first one starts the part's clock)."""
        if self.closed:
            return False
        if self.part_started is None:
            self.part_started = now
            return False
        return bool(
            (self.split_bytes and self.part_bytes >= self.split_bytes)
            or (self.split_s and (now - self.part_started) * 1e-9 >= self.split_s)
        )

    def next_part(self, now: int) -> Path:
        """Close this bag and go on in ``<first>_part<N>`` (returned): each part a complete rosbag2; the
        latched topics' last messages open it, so each part holds the state they carry (the e-stop)."""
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
        return path

    # ------------------------------------------------------------------ disk
    def unflushed(self) -> int:
        """Messages written into the pending MCAP chunk, not yet on disk."""
        chunk = getattr(getattr(self.writer, "storage", None), "chunk", None)
        return 0 if chunk is None else sum(len(v) for v in chunk.msgs.values())

    def flush(self) -> Exception | None:
        """Close the pending MCAP chunk and flush the file (rosbags writes a chunk only per 1 MiB).

        A failure is counted as a write error and returned; the close at the end still writes it all.
        """
        if self.closed or not self.unflushed():
            return None
        try:
            self.writer.storage.close_chunk()
            self.writer.storage.bio.flush()
            self.flushes += 1
        except Exception as exc:  # noqa: BLE001 - keep recording; the close at the end still writes it all
            self.write_errors += 1
            return exc
        return None

    def close(self) -> float | None:
        """Close the bag (MCAP summary, metadata.yaml); the seconds it took, None when closed already."""
        if self.closed:
            return None
        self.closed = True
        t = time.perf_counter()
        self.writer.close()
        return time.perf_counter() - t

    # ------------------------------------------------------------------ diagnostics
    def status(self) -> tuple[int, str, dict[str, object]]:
        """(level, message, values) for /diagnostics: ERROR once a topic or a write failed."""
        values: dict[str, object] = {
            "bag": str(self.path),
            "parts": self.parts,
            "storage": self.storage,
            "topics_recording": len(self.recording),
            "topics_waiting": ",".join(self.missing()),
            "messages": sum(self.counts.values()),
            "bytes": self.bytes,
            "write_errors": self.write_errors,
            "flushes": self.flushes,
            "unflushed_messages": self.unflushed(),
            **{f"count{t.replace('/', '_')}": n for t, n in self.counts.items()},
            **{f"error{t.replace('/', '_')}": e for t, e in self.errors.items()},
        }
        if self.errors or self.write_errors:
            return ERROR, f"{len(self.errors)} topic(s) not recordable, {self.write_errors} write errors", values
        waiting = len(self.wanted) - len(self.recording)
        message = f"recording {len(self.recording)} topics" + (f", {waiting} without publishers yet" if waiting else "")
        return OK, message, values
