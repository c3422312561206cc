"""The installed ``recorder`` executable: topics of three types into an MCAP rosbag2, read back.

The test publishes robogesture_msgs/AudioChunk, sensor_msgs/JointState and a latched std_msgs/Bool
(one published before the recorder exists: transient_local must bring it in), stops the recorder
with SIGINT or SIGTERM, and reads the bag with rosbags' AnyReader WITHOUT registering any type:
the bag must describe its own messages.
"""

from __future__ import annotations

import os
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Bool  # noqa: E402

from robogesture_msgs.msg import AudioChunk  # noqa: E402
from robogesture_nodes.common import QOS_CHUNKS, QOS_DIAGNOSTICS, QOS_ESTOP, QOS_JOINT_CMD, diagnostic_values, to_stamp  # noqa: E402
from ros_wait import wait_for as spin_wait  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[1]
EXE = REPO / "install/robogesture_nodes/lib/robogesture_nodes/recorder"
TOPICS = ["/t/chunk", "/t/joint", "/t/estop"]
N_CHUNK, N_JOINT = 5, 7


class Source(Node):
    def __init__(self) -> None:
        super().__init__("recorder_probe")
        self.chunk_pub = self.create_publisher(AudioChunk, "/t/chunk", QOS_CHUNKS)
        self.joint_pub = self.create_publisher(JointState, "/t/joint", QOS_JOINT_CMD)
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


@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM], ids=["sigint", "sigterm"])
def test_recorder_writes_a_self_describing_mcap_bag(tmp_path, stop):
    bag = tmp_path / "bag"
    params = tmp_path / "recorder.yaml"
    params.write_text(yaml.safe_dump({"recorder": {"ros__parameters": {
        "topics": TOPICS, "output": str(bag), "storage": "mcap", "discovery_period": 0.2}}}))  # fmt: skip
    rclpy.init()
    src = Source()
    proc = None
    try:
        src.estop_pub.publish(Bool(data=True))  # before the recorder exists: latched
        assert EXE.is_file(), f"{EXE} is missing: build the workspace with colcon first"
        with open(tmp_path / "recorder.log", "w") as log:
            proc = subprocess.Popen([str(EXE), "--ros-args", "--params-file", str(params)],
                                    stdout=log, stderr=subprocess.STDOUT, env=os.environ.copy())  # fmt: skip
        pubs = (src.chunk_pub, src.joint_pub, src.estop_pub)
        src.wait_for(lambda: all(p.get_subscription_count() >= 1 for p in pubs), 30, "the subscriptions", proc)
        # the latched sample reaches the late subscriber (keep_last 1: it must arrive before the next one)
        src.wait_for(lambda: src.diag and int(src.diag[-1].get("count_t_estop", 0)) == 1, 20, "the e-stop", proc)
        for i in range(max(N_CHUNK, N_JOINT)):
            if i < N_CHUNK:
                src.chunk_pub.publish(chunk_msg(i))
            if i < N_JOINT:
                src.joint_pub.publish(joint_msg(i))
        src.estop_pub.publish(Bool(data=False))
        expected = {"count_t_chunk": N_CHUNK, "count_t_joint": N_JOINT, "count_t_estop": 2}
        src.wait_for(lambda: src.diag and all(int(src.diag[-1].get(k, -1)) == n for k, n in expected.items()),
                     20, "every message recorded", proc)  # fmt: skip
        proc.send_signal(stop)
        assert proc.wait(timeout=20) == 0
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()
        src.destroy_node()
        rclpy.try_shutdown()

    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap" and meta["version"] == 9
    assert [p for p in bag.iterdir() if p.suffix == ".mcap"]
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    assert counts == {"/t/chunk": N_CHUNK, "/t/joint": N_JOINT, "/t/estop": 2}
    estop_qos = next(t for t in meta["topics_with_message_count"] if t["topic_metadata"]["name"] == "/t/estop")
    assert "transient_local" in str(estop_qos["topic_metadata"]["offered_qos_profiles"])

    got: dict[str, list] = {t: [] for t in TOPICS}
    with AnyReader([bag]) as reader:  # no types registered: the definitions come from the bag
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types == {"/t/chunk": "robogesture_msgs/msg/AudioChunk", "/t/joint": "sensor_msgs/msg/JointState",
                         "/t/estop": "std_msgs/msg/Bool"}  # fmt: skip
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
    for i, m in enumerate(got["/t/joint"]):
        assert list(m.name) == ["a", "b", "c"]
        np.testing.assert_array_equal(m.position, joint_msg(i).position)
        np.testing.assert_array_equal(m.velocity, joint_msg(i).velocity)
