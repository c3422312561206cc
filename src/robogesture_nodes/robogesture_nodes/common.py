"""ROS helpers shared by every RoboGesture node: QoS per topic, diagnostics, stamps, main().

QoS per topic (``TOPIC_QOS[topic] = (publisher profile, subscriber profile)``):

| topic | publisher | subscriber |
|---|---|---|
| /audio/chunk, /audio/tokens | reliable, keep_last 500, volatile | same |
| /gesture/features, /gesture/motion_raw | reliable, keep_last 50, volatile | same |
| /robot/joint_cmd | reliable, keep_last 10, volatile | same |
| /joint_states, /robot/motor_cmd | reliable, keep_last 5, volatile | best_effort, keep_last 5 |
| /robot/estop | reliable, keep_last 1, transient_local | three readers: that, reliable volatile, best_effort volatile |
| /diagnostics | reliable, keep_last 10, volatile | same |

Why:

- chunks: the models' input stream; a lost chunk is a gap in the speech. The audio topics keep 500:
  10 s of the fastest stream (20 ms tokenizer frames), because a reply's known audio goes through
  ahead of real time (the speaker's ``ahead_delay``), a whole sentence at once; 50 motion-rate
  chunks are 50 s.
- /robot/joint_cmd: 30 Hz playout frames the bridge interpolates between, so each one matters;
  a reliable writer also matches best-effort readers of other robot stacks. 10 frames = 0.33 s;
  older frames are outdated anyway, and keep_last never blocks the writer on stale motion.
- /joint_states, /robot/motor_cmd (200-250 Hz): readers want the newest sample, never a
  retransmitted stale one, so they read best-effort (the ROS sensor-data norm); the writer offers
  reliable so tools with default (reliable) QoS, e.g. a recorder or robot_state_publisher, still
  match (a best-effort writer would not match a reliable reader).
- /robot/estop: an e-stop must not be lost, and a bridge that starts late must still see a
  latched ``true``: publish reliable + transient_local (``QOS_ESTOP``). So that no publisher's QoS
  can miss the bridge, it reads the topic three times: transient_local (the latched sample),
  reliable volatile (the ROS default, e.g. ``ros2 topic pub``) and best_effort volatile (sensor-data
  publishers); repeated values change nothing.
- /diagnostics: the ROS default, 1 Hz.

The other helpers: :class:`DiagnosticsPublisher` (1 Hz DiagnosticArray from a status function),
:func:`to_sec` / :func:`to_stamp`, :func:`run_node` (the Jazzy main() pattern) and
:class:`JointOrder` / :class:`JointStateConverter` (names <-> config-order arrays, validated).
Parameters are declared from each node's dataclass (robogesture_nodes.params.NodeParams).
"""

from __future__ import annotations

import functools
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from robogesture.hearing import HearingCheck, Peer, Topic
from robogesture.robot import JointOrder  # ROS-free; here for the nodes that import it from common
from robogesture_msgs.msg import AudioChunk


def _qos(depth: int, reliable: bool = True, latched: bool = False) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


QOS_CHUNKS = _qos(50)
QOS_AUDIO = _qos(500)
QOS_JOINT_CMD = _qos(10)
QOS_STATE_PUB = _qos(5)
QOS_STATE_SUB = _qos(5, reliable=False)
QOS_ESTOP = _qos(1, latched=True)
QOS_ESTOP_READERS = (QOS_ESTOP, _qos(1), _qos(1, reliable=False))  # the bridge's three /robot/estop readers
QOS_DIAGNOSTICS = _qos(10)
QOS_ROBOT_DESCRIPTION = _qos(1, latched=True)  # the URDF, as robot_state_publisher offers and reads it

TOPIC_QOS: dict[str, tuple[QoSProfile, QoSProfile]] = {
    "/audio/chunk": (QOS_AUDIO, QOS_AUDIO),
    "/audio/tokens": (QOS_AUDIO, QOS_AUDIO),
    "/gesture/features": (QOS_CHUNKS, QOS_CHUNKS),
    "/gesture/motion_raw": (QOS_CHUNKS, QOS_CHUNKS),
    "/robot/joint_cmd": (QOS_JOINT_CMD, QOS_JOINT_CMD),
    "/robot/motor_cmd": (QOS_STATE_PUB, QOS_STATE_SUB),
    "/joint_states": (QOS_STATE_PUB, QOS_STATE_SUB),
    "/robot/estop": (QOS_ESTOP, QOS_ESTOP),
    "/diagnostics": (QOS_DIAGNOSTICS, QOS_DIAGNOSTICS),
}


def pub_qos(topic: str) -> QoSProfile:
    return TOPIC_QOS[topic][0]


def sub_qos(topic: str) -> QoSProfile:
    return TOPIC_QOS[topic][1]


# ---------------------------------------------------------------------------------------------- audio
def audio_block(x: np.ndarray, i: int, utterance_id: str, sample_rate: int = 16000, block: int = 320) -> AudioChunk:
    """Block ``i`` (``block`` samples; 20 ms at 16 kHz, a microphone's) of the utterance ``x`` as the
    AudioChunk a microphone source would publish on /audio/input (the last block ends the utterance)."""
    msg = AudioChunk()
    msg.seq, msg.utterance_id, msg.sample_rate = i, utterance_id, sample_rate
    msg.samples = np.asarray(x[i * block : (i + 1) * block], dtype=np.float32)
    msg.end_of_utterance = (i + 1) * block >= len(x)
    return msg


# ---------------------------------------------------------------------------------------------- time
def to_sec(stamp: Time) -> float:
    """``builtin_interfaces/Time`` -> float seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def to_stamp(seconds: float) -> Time:
    """Float seconds (>= 0) -> ``builtin_interfaces/Time``; NaN/negative give time 0."""
    if not math.isfinite(seconds) or seconds <= 0:
        return Time()
    ns = round(seconds * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def now_sec(node: Node) -> float:
    """The node's ROS clock (system time, or /clock with use_sim_time) in seconds."""
    return node.get_clock().now().nanoseconds * 1e-9


# ---------------------------------------------------------------------------------------------- diagnostics
OK, WARN, ERROR, STALE = (
    int.from_bytes(v, "little")
    for v in (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR, DiagnosticStatus.STALE)
)

StatusFn = Callable[[], tuple[int, str, dict[str, object]]]


def _fmt(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return f"{v:.6f}" if abs(v) >= 1e5 else f"{v:.6g}"  # times since the epoch keep their microseconds
    return str(value)


class DiagnosticsPublisher:
    """Publishes one DiagnosticStatus on /diagnostics every ``period`` seconds.

    ``status_fn()`` returns ``(level, message, values)``; level is OK/WARN/ERROR/STALE from this
    module, values a flat dict (rendered as strings). An exception in ``status_fn`` is reported
    as an ERROR status, never raised into the executor. Each publish is also the node's heartbeat
    for the supervisor (:func:`heartbeat`): a node whose executor hangs stops publishing both.
    """

    def __init__(self, node: Node, status_fn: StatusFn, period: float = 1.0, hardware_id: str = "") -> None:
        self._node = node
        self._fn = status_fn
        self.name = f"{node.get_name()}"
        self.hardware_id = hardware_id or node.get_name()
        self._pub = node.create_publisher(DiagnosticArray, "/diagnostics", QOS_DIAGNOSTICS)
        self._timer = node.create_timer(period, self.publish)
        ready_dir = os.environ.get("ROBOGESTURE_READY_DIR")
        # under the supervisor: the heartbeat, and the check that this node still hears the graph
        self._hearing = GraphHearing(node, ready_dir, period) if ready_dir else None

    def publish(self) -> None:
        try:
            level, message, values = self._fn()
        except Exception as exc:  # noqa: BLE001 - diagnostics must never take the node down
            level, message, values = ERROR, f"status failed: {exc!r}", {}
        status = DiagnosticStatus(
            level=int(level).to_bytes(1, "little"),
            name=self.name,
            message=str(message),
            hardware_id=self.hardware_id,
            values=[KeyValue(key=str(k), value=_fmt(v)) for k, v in values.items()],
        )
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self._node.get_clock().now().to_msg()
        self._pub.publish(msg)
        if self._hearing is None:
            heartbeat(self._node)
        else:
            self._hearing.beat()


class GraphHearing:
    """The node's side of robogesture.hearing: what it heard, its heartbeat file, and the verdict.

    It listens to /diagnostics (who is heard), counts the node's messages per topic (each publisher's
    ``publish`` and each subscription's callback are wrapped once they exist: nodes need not do
    anything), writes them into RUN_DIR/ready/<name>.alive with each heartbeat, reads the other
    nodes' files, and raises :class:`NodeLeftGraph` (exit 75, RUN_DIR/ready/<name>.deaf says why)
    when :class:`~robogesture.hearing.HearingCheck` says the node cannot hear the graph or is not heard.
    """

    SKIP = ("/diagnostics", "/rosout", "/parameter_events")  # /diagnostics is judged per peer, by name
    MARK = "_robogesture_counted"

    def __init__(self, node: Node, ready_dir: str, period: float) -> None:
        self._node = node
        self.name = node.get_name()
        self._dir = Path(ready_dir)
        timeout = float(os.environ.get("ROBOGESTURE_HEARING_TIMEOUT", "6"))
        self.check = HearingCheck(self.name, timeout=timeout, period=period, fresh_s=3 * period)
        self.published: dict[str, int] = {}
        self.received: dict[str, float] = {}
        self._own_sub = node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, _qos(50))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        now = time.time()
        for status in msg.status:
            self.check.heard(status.name, now)

    def _wrap(self) -> None:
        # the wrapped objects carry a mark: an id() set would skip a new subscription that reuses the
        # id of a destroyed one (a node that subscribes only while someone watches, e.g. foxglove)
        for pub in self._node.publishers:
            if not getattr(pub, self.MARK, False) and pub.topic_name not in self.SKIP:
                setattr(pub, self.MARK, True)
                pub.publish = self._counting(pub.publish, pub.topic_name)
        for sub in self._node.subscriptions:
            if not getattr(sub, self.MARK, False) and sub is not self._own_sub and sub.topic_name not in self.SKIP:
                setattr(sub, self.MARK, True)
                sub.callback = self._stamping(sub.callback, sub.topic_name)

    def _counting(self, publish, topic: str):
        @functools.wraps(publish)
        def counted(*args, **kwargs):
            result = publish(*args, **kwargs)
            self.published[topic] = self.published.get(topic, 0) + 1
            return result

        return counted

    def _stamping(self, callback, topic: str):
        @functools.wraps(callback)  # rclpy reads the signature (message, or message and info) through it
        def stamped(*args, **kwargs):
            self.received[topic] = time.time()
            return callback(*args, **kwargs)

        return stamped

    def _topics(self) -> tuple[dict[str, Topic], dict[str, Topic]]:
        """This node's inputs (their publishers) and outputs (their subscribers), by node name."""
        inputs, outputs = {}, {}
        for topic in {s.topic_name for s in self._node.subscriptions if s is not self._own_sub} - set(self.SKIP):
            names = tuple(i.node_name for i in self._node.get_publishers_info_by_topic(topic))
            inputs[topic] = Topic(names, last=self.received.get(topic, 0.0))
        for topic in {p.topic_name for p in self._node.publishers} - set(self.SKIP):
            names = tuple(i.node_name for i in self._node.get_subscriptions_info_by_topic(topic))
            outputs[topic] = Topic(names, count=self.published.get(topic, 0))
        return inputs, outputs

    def beat(self) -> None:
        self._wrap()
        now = time.time()
        lines = [f"hears {p}" for p in self.check.hears(now)]
        lines += [f"pub {t} {n}" for t, n in sorted(self.published.items())]
        lines += [f"sub {t} {v:.6f}" for t, v in sorted(self.received.items())]
        write_heartbeat(self._dir / f"{self.name}.alive", lines)
        reason = self.check.check(now, read_peers(self._dir, self.check.fresh_s), *self._topics())
        if reason is None:
            return
        self._node.get_logger().error(f"{reason}: leaving the graph so that the supervisor restarts this node")
        try:
            (self._dir / f"{self.name}.deaf").write_text(reason + "\n")
        except OSError:
            pass
        raise NodeLeftGraph(reason)


def heartbeat(node: Node) -> None:
    """Touch $ROBOGESTURE_READY_DIR/<name>.alive: its mtime is the heartbeat (scripts/graph.sh treats
    a silent node as failed); under the supervisor, GraphHearing also writes what the node heard."""
    ready_dir = os.environ.get("ROBOGESTURE_READY_DIR")
    if ready_dir:
        write_heartbeat(Path(ready_dir) / f"{node.get_name()}.alive", [])


def write_heartbeat(path: Path, lines: Sequence[str]) -> None:
    """Write a heartbeat file through a temporary file and a rename: a reader never sees half of it."""
    try:
        tmp = path.with_name(f".{path.name}.tmp")
        tmp.write_text("".join(f"{line}\n" for line in lines))
        os.replace(tmp, path)
    except OSError:  # the run folder went away (graph down): nothing to tell
        pass


def read_peers(ready_dir: Path, fresh_s: float) -> dict[str, Peer]:
    """The nodes' heartbeat files: running (newer than ``fresh_s``), whom each hears, its traffic."""
    peers: dict[str, Peer] = {}
    now = time.time()
    for path in ready_dir.glob("*.alive"):
        try:
            written = path.stat().st_mtime
            lines = path.read_text().splitlines()
        except OSError:  # removed meanwhile (restart, graph down)
            continue
        hears, published, received = set(), {}, {}
        for line in lines:
            kind, _, rest = line.partition(" ")
            try:
                if kind == "hears":
                    hears.add(rest)
                elif kind == "pub":
                    topic, count = rest.rsplit(" ", 1)
                    published[topic] = int(count)
                elif kind == "sub":
                    topic, stamp = rest.rsplit(" ", 1)
                    received[topic] = float(stamp)
            except ValueError:  # a line this version does not know: skip it
                continue
        peers[path.name[: -len(".alive")]] = Peer(
            now - written <= fresh_s, frozenset(hears), published, received, written
        )
    return peers


class NodeLeftGraph(RuntimeError):
    """Raised out of spin when the node cannot hear the graph (see robogesture.hearing): exit code 75."""


def diagnostic_values(status: DiagnosticStatus) -> dict[str, str]:
    """A DiagnosticStatus's key/values as a dict (for tools and tests)."""
    return {kv.key: kv.value for kv in status.values}


# ---------------------------------------------------------------------------------------------- main
def mark_ready(node: Node) -> None:
    """Tell the supervisor (scripts/graph.sh) that the node is up: $ROBOGESTURE_READY_DIR/<name>.ready.

    Called once the node's constructor has returned (parameters read, models loaded, publishers and
    subscriptions created). Without the environment variable (ros2 run, tests) it does nothing.
    """
    ready_dir = os.environ.get("ROBOGESTURE_READY_DIR")
    if not ready_dir:
        return
    path = Path(ready_dir) / f"{node.get_name()}.ready"
    path.parent.mkdir(parents=True, exist_ok=True)
    heartbeat(node)
    path.write_text(f"{os.getpid()}\n")
    node.get_logger().info(f"ready ({path})")


EXIT_LEFT_GRAPH = 75  # EX_TEMPFAIL: the node left a graph it could not hear; restart it


def run_node(node_cls: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """The Jazzy main(): init, spin until Ctrl-C / SIGTERM / shutdown, destroy, try_shutdown.

    rclpy's signal handlers turn both SIGINT and SIGTERM into a shutdown, so ``destroy_node`` (the
    sim's video, the unitree release) runs either way. A ``ValueError`` while building the node (a
    bad parameter) is reported on stderr with exit code 2 instead of a traceback. A callback that was
    mid-publish (or mid-take) when the signal shut the context down raises RCLError / RuntimeError
    out of spin: that is the shutdown, not a failure.
    """
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = node_cls()
        mark_ready(node)
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except NodeLeftGraph:
        code = EXIT_LEFT_GRAPH
    except ValueError as exc:
        if node is not None:
            raise
        print(f"{getattr(node_cls, '__name__', 'node')}: {exc}", file=sys.stderr)
        code = 2
    except (RCLError, RuntimeError):
        # rclpy raises RCLError (a publish) or a bare RuntimeError (pybind11 failing to convert a
        # message taken while the context goes down) out of spin when the signal's shutdown races a
        # callback: once the context is shut down that is the shutdown, not a failure
        if rclpy.ok():  # a real error while the context is alive
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


# ---------------------------------------------------------------------------------------------- joints
class JointStateConverter:
    """``sensor_msgs/JointState`` <-> config-order numpy arrays, never raising on bad input.

    :meth:`from_msg` returns ``(position, velocity or None, effort or None)`` or ``None`` for an
    unusable message; then ``errors`` is incremented and ``last_error`` says why.
    """

    def __init__(self, joint_names: Sequence[str], aliases: Sequence[str] = ()) -> None:
        self.order = JointOrder(joint_names, aliases)
        self.errors = 0
        self.last_error = ""

    def from_msg(self, msg: JointState) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None] | None:
        try:
            names = list(msg.name)
            if not names:
                raise ValueError("JointState has no joint names")
            q = self.order.reorder(names, msg.position, "position")
            if not np.all(np.isfinite(q)):
                raise ValueError("position contains NaN/Inf")
            dq = self.order.reorder(names, msg.velocity, "velocity") if len(msg.velocity) else None
            eff = self.order.reorder(names, msg.effort, "effort") if len(msg.effort) else None
            if dq is not None and not np.all(np.isfinite(dq)):
                dq = None  # a bad velocity must not discard a good position
            return q, dq, eff
        except (ValueError, TypeError) as exc:
            self.errors += 1
            self.last_error = str(exc)
            return None

    def to_msg(
        self,
        q: np.ndarray,
        dq: np.ndarray | None = None,
        effort: np.ndarray | None = None,
        stamp: Time | None = None,
    ) -> JointState:
        msg = JointState()
        if stamp is not None:
            msg.header.stamp = stamp
        msg.name = list(self.order.names)
        msg.position = np.asarray(q, dtype=np.float64).tolist()
        if dq is not None:
            msg.velocity = np.asarray(dq, dtype=np.float64).tolist()
        if effort is not None:
            msg.effort = np.asarray(effort, dtype=np.float64).tolist()
        return msg
