"""The installed ``recorder`` executable: topics of three types into an MCAP rosbag2, read back.

The test publishes robogesture_msgs/AudioChunk, sensor_msgs/JointState and a latched std_msgs/Bool
(one published before the recorder exists: transient_local must bring it in), stops the recorder
with SIGINT or SIGTERM, and reads the bag with rosbags' AnyReader WITHOUT registering any type:
the bag must describe its own messages.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

from robogesture_msgs.msg import AudioChunk
from robogesture_nodes.common import QOS_CHUNKS, QOS_DIAGNOSTICS, QOS_ESTOP, QOS_JOINT_CMD, diagnostic_values, to_stamp
from ros_wait import wait_for as spin_wait

pytestmark = [pytest.mark.ros, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[1]
EXE = REPO / "install/robogesture_nodes/lib/robogesture_nodes/recorder"
TOPICS = ["/t/chunk", "/robot/joint_cmd", "/t/estop"]
N_CHUNK, N_JOINT = 5, 7


class Source(Node):
    def __init__(self) -> None:
        super().__init__("recorder_probe")
        self.chunk_pub = self.create_publisher(AudioChunk, "/t/chunk", QOS_CHUNKS)
        self.joint_pub = self.create_publisher(JointState, "/robot/joint_cmd", QOS_JOINT_CMD)
        self.estop_pub = self.create_publisher(Bool, "/t/estop", QOS_ESTOP)
        self.diag: list[dict[str, str]] = []
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, QOS_DIAGNOSTICS)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name == "recorder":
                self.diag.append({"message": st.message, **diagnostic_values(st)})

    def wait_for(self, cond, timeout: float, what: str, proc) -> None:
        spin_wait(self, cond, timeout, what, (proc,))


def chunk_msg(i: int) -> AudioChunk:
    m = AudioChunk()
    m.header.stamp = to_stamp(1000.0 + i * 0.02)
    m.seq, m.utterance_id, m.sample_rate = i, "bag-test", 16000
    m.samples = np.linspace(-1, 1, 320, dtype=np.float32) * (i + 1) / 10
    m.end_of_utterance = i == N_CHUNK - 1
    return m


def joint_msg(i: int) -> JointState:
    m = JointState()
    m.header.stamp = to_stamp(2000.0 + i / 30)
    m.name = ["a", "b", "c"]
    m.position = [0.1 * i, -0.2 * i, 0.3]
    m.velocity = [1.0, 2.0, float(i)]
    return m


def record(tmp_path: Path, body, **params) -> Path:
    """Run the installed recorder on TOPICS into tmp_path/bag (``params`` over the defaults below),
    with the e-stop latched true before it starts; ``body(src, proc)`` publishes and stops it."""
    bag = tmp_path / "bag"
    path = tmp_path / "recorder.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "recorder": {
                    "ros__parameters": {
                        "topics": TOPICS,
                        "output": str(bag),
                        "storage": "mcap",
                        "discovery_period": 0.2,
                        **params,
                    }
                }
            }
        )
    )
    rclpy.init()
    src = Source()
    proc = None
    try:
        src.estop_pub.publish(Bool(data=True))  # before the recorder exists: latched
        assert EXE.is_file(), f"{EXE} is missing: build the workspace with colcon first"
        with open(tmp_path / "recorder.log", "w") as log:
            proc = subprocess.Popen(
                [str(EXE), "--ros-args", "--params-file", str(path)],
                stdout=log,
                stderr=subprocess.STDOUT,
                env=os.environ.copy(),
            )
        pubs = (src.chunk_pub, src.joint_pub, src.estop_pub)
        src.wait_for(lambda: all(p.get_subscription_count() >= 1 for p in pubs), 30, "the subscriptions", proc)
        # the latched sample reaches the late subscriber (keep_last 1: it must arrive before the next one)
        src.wait_for(lambda: src.diag and int(src.diag[-1].get("count_t_estop", 0)) == 1, 20, "the e-stop", proc)
        body(src, proc)
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()
        src.destroy_node()
        rclpy.try_shutdown()
    return bag


def publish_all(src: Source, proc) -> None:
    """N_CHUNK audio chunks, N_JOINT joint commands, the e-stop cleared; waits until all are recorded."""
    for i in range(max(N_CHUNK, N_JOINT)):
        if i < N_CHUNK:
            src.chunk_pub.publish(chunk_msg(i))
        if i < N_JOINT:
            src.joint_pub.publish(joint_msg(i))
    src.estop_pub.publish(Bool(data=False))
    expected = {"count_t_chunk": N_CHUNK, "count_robot_joint_cmd": N_JOINT, "count_t_estop": 2}
    src.wait_for(
        lambda: src.diag and all(int(src.diag[-1].get(k, -1)) == n for k, n in expected.items()),
        20,
        "every message recorded",
        proc,
    )


@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM], ids=["sigint", "sigterm"])
def test_recorder_writes_a_self_describing_mcap_bag(tmp_path, stop):
    def body(src, proc):
        publish_all(src, proc)
        proc.send_signal(stop)
        assert proc.wait(timeout=20) == 0

    bag = record(tmp_path, body)

    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap" and meta["version"] == 9
    assert [p for p in bag.iterdir() if p.suffix == ".mcap"]
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    assert counts == {"/t/chunk": N_CHUNK, "/robot/joint_cmd": N_JOINT, "/t/estop": 2}
    estop_qos = next(t for t in meta["topics_with_message_count"] if t["topic_metadata"]["name"] == "/t/estop")
    assert "transient_local" in str(estop_qos["topic_metadata"]["offered_qos_profiles"])

    got: dict[str, list] = {t: [] for t in TOPICS}
    with AnyReader([bag]) as reader:  # no types registered: the definitions come from the bag
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types == {
            "/t/chunk": "robogesture_msgs/msg/AudioChunk",
            "/robot/joint_cmd": "sensor_msgs/msg/JointState",
            "/t/estop": "std_msgs/msg/Bool",
        }
        chunk_conn = next(c for c in reader.connections if c.topic == "/t/chunk")
        assert "float32[] samples" in chunk_conn.msgdef.data and "end_of_utterance" in chunk_conn.msgdef.data
        for conn, _t, raw in reader.messages():
            got[conn.topic].append(reader.deserialize(raw, conn.msgtype))
    assert [m.data for m in got["/t/estop"]] == [True, False]
    for i, m in enumerate(got["/t/chunk"]):
        ref = chunk_msg(i)
        assert (m.seq, m.utterance_id, m.sample_rate, m.end_of_utterance) == (i, "bag-test", 16000, i == N_CHUNK - 1)
        assert (m.header.stamp.sec, m.header.stamp.nanosec) == (ref.header.stamp.sec, ref.header.stamp.nanosec)
        np.testing.assert_array_equal(m.samples, np.asarray(ref.samples))
    for i, m in enumerate(got["/robot/joint_cmd"]):
        assert list(m.name) == ["a", "b", "c"]
        np.testing.assert_array_equal(m.position, joint_msg(i).position)
        np.testing.assert_array_equal(m.velocity, joint_msg(i).velocity)
    check_with_mcap_readers(bag, {"/t/chunk": N_CHUNK, "/robot/joint_cmd": N_JOINT, "/t/estop": 2})


def check_with_mcap_readers(bag: Path, counts: dict[str, int]) -> None:
    """The reference MCAP readers (``mcap`` + ``mcap-ros2-support``, what Foxglove builds on) open the
    bag's file, count every topic's messages and decode the first /robot/joint_cmd as it was published."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    (path,) = [p for p in bag.iterdir() if p.suffix == ".mcap"]
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        by_id = {cid: ch.topic for cid, ch in summary.channels.items()}
        assert {by_id[c]: n for c, n in summary.statistics.channel_message_counts.items()} == counts
        seen: dict[str, int] = {}
        first_joint = None
        for _schema, channel, _message, decoded in reader.iter_decoded_messages():
            seen[channel.topic] = seen.get(channel.topic, 0) + 1
            if channel.topic == "/robot/joint_cmd" and first_joint is None:
                first_joint = decoded
    assert seen == counts
    ref = joint_msg(0)
    assert list(first_joint.name) == list(ref.name)
    assert (first_joint.header.stamp.sec, first_joint.header.stamp.nanosec) == (
        ref.header.stamp.sec,
        ref.header.stamp.nanosec,
    )
    np.testing.assert_array_equal(first_joint.position, ref.position)
    np.testing.assert_array_equal(first_joint.velocity, ref.velocity)


def test_a_killed_recorder_leaves_a_file_that_recovers_into_a_whole_bag(tmp_path):
    """SIGKILL after a flush: no metadata.yaml, no MCAP summary, yet every message flushed is in the
    file, and `robogesture bag recover` writes a bag that rosbags and the MCAP readers open."""

    def body(src, proc):
        publish_all(src, proc)
        src.wait_for(
            lambda: int(src.diag[-1]["unflushed_messages"]) == 0 and int(src.diag[-1]["flushes"]) > 0,
            20,
            "the messages flushed to disk",
            proc,
        )
        proc.kill()
        proc.wait(timeout=20)

    bag = record(tmp_path, body, flush_period=0.3)

    from robogesture.bag_recover import read_unclosed

    assert not (bag / "metadata.yaml").exists()  # the recorder never closed the bag
    (path,) = [p for p in bag.iterdir() if p.suffix == ".mcap"]
    raw = read_unclosed(path)
    assert not raw.complete and raw.stopped_by  # no footer: the reader ran into the end of the file
    topics = [raw.channels[m.channel_id].topic for m in raw.messages]
    assert {t: topics.count(t) for t in TOPICS} == {"/t/chunk": N_CHUNK, "/robot/joint_cmd": N_JOINT, "/t/estop": 2}

    out = tmp_path / "recovered"
    res = subprocess.run(
        [str(REPO / "install/bin/robogesture"), "bag", "recover", str(bag), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["messages"] == {"/t/chunk": N_CHUNK, "/robot/joint_cmd": N_JOINT, "/t/estop": 2}
    with AnyReader([out]) as reader:
        got = {}
        for conn, _t, data in reader.messages():
            got.setdefault(conn.topic, []).append(reader.deserialize(data, conn.msgtype))
        estop = next(c for c in reader.connections if c.topic == "/t/estop")
        assert "transient_local" in str(estop.ext.offered_qos_profiles).lower()  # the QoS came along
    assert [m.seq for m in got["/t/chunk"]] == list(range(N_CHUNK)) and [m.data for m in got["/t/estop"]] == [
        True,
        False,
    ]
    np.testing.assert_array_equal(got["/t/chunk"][-1].samples, np.asarray(chunk_msg(N_CHUNK - 1).samples))
    check_with_mcap_readers(out, {"/t/chunk": N_CHUNK, "/robot/joint_cmd": N_JOINT, "/t/estop": 2})
    bad = subprocess.run(
        [str(REPO / "install/bin/robogesture"), "bag", "recover", str(tmp_path / "nothing")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 2 and "not a bag directory" in bad.stderr


def test_a_long_recording_splits_into_complete_bags_by_duration(tmp_path):
    """split_duration_s 1: messages over ~3.5 s land in several parts; each part is a closed rosbag2,
    later parts open with the latched e-stop's last value, and together they hold every message."""
    n_joint = 36  # 3.5 s at 10 Hz

    def body(src, proc):
        for i in range(n_joint):
            src.joint_pub.publish(joint_msg(i))
            end = time.monotonic() + 0.1
            while time.monotonic() < end:
                rclpy.spin_once(src, timeout_sec=0.01)
        src.wait_for(
            lambda: src.diag and int(src.diag[-1].get("count_robot_joint_cmd", -1)) == n_joint,
            20,
            "every message recorded",
            proc,
        )
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0

    bag = record(tmp_path, body, split_duration_s=1.0)
    parts = [bag, *sorted(tmp_path.glob("bag_part*"), key=lambda p: int(p.name.rsplit("part", 1)[1]))]
    assert len(parts) >= 3, parts  # 3.5 s of messages, 1 s per part
    joints, estops = [], []
    for part in parts:
        meta = yaml.safe_load((part / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        assert meta["duration"]["nanoseconds"] <= 1.3e9, (part, meta["duration"])  # <= 1 s + one message gap
        with AnyReader([part]) as reader:
            msgs = [(c.topic, reader.deserialize(d, c.msgtype)) for c, _t, d in reader.messages()]
        joints += [m for t, m in msgs if t == "/robot/joint_cmd"]
        estops.append([m.data for t, m in msgs if t == "/t/estop"])
    assert [list(m.position) for m in joints] == [list(joint_msg(i).position) for i in range(n_joint)]  # all, in order
    assert all(e == [True] for e in estops)  # the e-stop state opens every part
