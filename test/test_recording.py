"""BagRecorder and the recorder's choices (robogesture.recording), ROS-free, on a simulated clock.

Messages are CDR bytes serialized with rosbags' type store (what a raw subscription hands over),
written at nanosecond times the test advances; the bags are read back with rosbags' AnyReader
without any type registered (the definitions come from the bag), and an unclosed file with
robogesture.bag_recover's reader. The installed recorder node is tested in test_recorder.py.
"""

from __future__ import annotations

from datetime import datetime

import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader
from rosbags.interfaces import QosDurability, QosReliability, QosTime

from robogesture.bag_recover import read_unclosed
from robogesture.node_status import ERROR, OK
from robogesture.recording import (
    BagRecorder,
    build_typestore,
    default_output,
    ensure_type,
    matched_qos,
    msg_file,
    to_bag_qos,
    unique_path,
    wanted_topics,
)

T0 = 1_700_000_000 * 10**9  # ns, the ROS (epoch) time base
MS = 1_000_000


@pytest.fixture(scope="module")
def store():
    return build_typestore()


def cdr(store, msgtype: str, **fields) -> bytes:
    return bytes(store.serialize_cdr(store.types[msgtype](**fields), msgtype))


def joint(store, i: int) -> bytes:
    header = store.types["std_msgs/msg/Header"](
        stamp=store.types["builtin_interfaces/msg/Time"](sec=i, nanosec=0), frame_id=""
    )
    return cdr(
        store,
        "sensor_msgs/msg/JointState",
        header=header,
        name=["a"],
        position=np.array([float(i)]),
        velocity=np.array([], float),
        effort=np.array([], float),
    )


def read(path) -> list[tuple[str, int, object]]:
    with AnyReader([path]) as reader:  # no types registered: the definitions come from the bag
        return [(c.topic, t, reader.deserialize(d, c.msgtype)) for c, t, d in reader.messages()]


def test_topics_are_absolute_and_each_once():
    assert wanted_topics("/a") == ["/a"]
    assert wanted_topics(("/a", "/b", "/a")) == ["/a", "/b"]
    with pytest.raises(ValueError, match=r"parameter topics must be a list of absolute topic names, got \['/a', 'b'\]"):
        wanted_topics(["/a", "b"])


def test_typestore_has_the_projects_messages_and_installed_ones_on_demand(store):
    assert msg_file("robogesture_msgs/msg/AudioChunk") is not None
    assert (
        "robogesture_msgs/msg/AudioChunk" in store.fielddefs and "robogesture_msgs/msg/MotionChunk" in store.fielddefs
    )
    ensure_type(store, "std_msgs/msg/Bool")  # rosbags' own: nothing to do
    with pytest.raises(LookupError, match="no message definition for nope_msgs/msg/Thing"):
        ensure_type(store, "nope_msgs/msg/Thing")


def test_qos_matches_every_publisher_and_goes_into_the_metadata():
    qos = pytest.importorskip("rclpy.qos")
    from rclpy.duration import Duration

    latched = qos.QoSProfile(
        depth=1, reliability=qos.ReliabilityPolicy.RELIABLE, durability=qos.DurabilityPolicy.TRANSIENT_LOCAL
    )
    volatile = qos.QoSProfile(depth=5, reliability=qos.ReliabilityPolicy.RELIABLE)
    sensor = qos.QoSProfile(depth=5, reliability=qos.ReliabilityPolicy.BEST_EFFORT)
    assert matched_qos([latched]) == (True, True)
    assert matched_qos([latched, volatile]) == (True, False)  # one volatile publisher: volatile
    assert matched_qos([volatile, sensor]) == (False, False)  # one best-effort publisher: best effort
    q = to_bag_qos(latched)
    assert (q.depth, q.reliability, q.durability) == (1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL)
    timed = qos.QoSProfile(depth=1, deadline=Duration(seconds=1.5), lifespan=Duration(nanoseconds=2**63 - 1))
    q = to_bag_qos(timed)
    assert q.deadline == QosTime(1, 500_000_000)
    assert q.lifespan == QosTime(2147483647, 4294967295)  # infinite, as rosbag2 writes it


def test_paths_never_overwrite(tmp_path, monkeypatch):
    monkeypatch.setenv("ROBOGESTURE_OUT", str(tmp_path / "out"))
    assert default_output(datetime(2026, 12, 20, 18, 15, 0)) == tmp_path / "out" / "bags" / "20261220-181500"
    base = tmp_path / "bag"
    assert unique_path(base) == base
    base.mkdir()
    (tmp_path / "bag_1").mkdir()
    assert unique_path(base) == tmp_path / "bag_2"


def test_a_bag_records_counts_and_reads_back(tmp_path, store):
    bag = BagRecorder(["/joints", "/estop", "/later"], tmp_path / "bag", typestore=store)
    assert bag.missing() == ["/joints", "/estop", "/later"]
    level, message, _ = bag.status()
    assert (level, message) == (OK, "recording 0 topics, 3 without publishers yet")
    bag.add_topic("/joints", "sensor_msgs/msg/JointState", [], latched=False)
    bag.add_topic("/estop", "std_msgs/msg/Bool", [], latched=True)
    assert bag.missing() == ["/later"]
    t = T0
    for i in range(5):
        t += 100 * MS
        assert not bag.split_due(t)  # no split configured
        assert bag.write("/joints", t, joint(store, i)) is None
    assert bag.write("/estop", t, cdr(store, "std_msgs/msg/Bool", data=True)) is None
    level, message, values = bag.status()
    assert (level, message) == (OK, "recording 2 topics, 1 without publishers yet")
    assert values["messages"] == 6 and values["count_joints"] == 5 and values["count_estop"] == 1
    assert values["topics_recording"] == 2 and values["topics_waiting"] == "/later" and values["parts"] == 1
    assert values["bytes"] == bag.bytes > 0
    bag.fail("/later", "pkg/msg/Later: LookupError: no definition")
    level, message, values = bag.status()
    assert (level, message) == (ERROR, "1 topic(s) not recordable, 0 write errors")
    assert values["error_later"] == "pkg/msg/Later: LookupError: no definition" and bag.missing() == []
    assert isinstance(bag.write("/nowhere", t, b"x"), KeyError) and bag.write_errors == 1  # counted, not raised
    assert bag.close() is not None and bag.close() is None
    assert bag.write("/joints", t, joint(store, 9)) is None and bag.counts["/joints"] == 5  # closed: ignored
    got = read(tmp_path / "bag")
    assert [m.position[0] for topic, _, m in got if topic == "/joints"] == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert [stamp for topic, stamp, _ in got if topic == "/joints"] == [T0 + (i + 1) * 100 * MS for i in range(5)]
    assert [m.data for topic, _, m in got if topic == "/estop"] == [True]


def test_parts_by_duration_start_with_the_latched_state(tmp_path, store):
    (tmp_path / "bag_part1").mkdir()  # a restarted recorder's earlier part: never overwritten
    bag = BagRecorder(["/joints", "/estop"], tmp_path / "bag", split_duration_s=1.0, typestore=store)
    bag.add_topic("/joints", "sensor_msgs/msg/JointState", [], latched=False)
    bag.add_topic("/estop", "std_msgs/msg/Bool", [], latched=True)
    opened = []

    def write(topic: str, t: int, data: bytes) -> None:
        if bag.split_due(t):
            opened.append((bag.next_part(t), t))
        assert bag.write(topic, t, data) is None

    write("/estop", T0, cdr(store, "std_msgs/msg/Bool", data=True))
    for i in range(35):  # 10 Hz for 3.5 s; the e-stop clears at 1.5 s
        t = T0 + (i + 1) * 100 * MS
        write("/joints", t, joint(store, i))
        if i == 14:
            write("/estop", t, cdr(store, "std_msgs/msg/Bool", data=False))
    bag.close()
    assert [p.name for p, _ in opened] == ["bag_part2", "bag_part3", "bag_part4"]  # part1 existed
    assert [t - T0 for _, t in opened] == [1000 * MS, 2000 * MS, 3000 * MS]  # a part per second
    assert bag.parts == 4 and bag.path == tmp_path / "bag_part4" and bag.first_path == tmp_path / "bag"
    joints, estops = [], []
    for part in [tmp_path / "bag", *(p for p, _ in opened)]:
        meta = yaml.safe_load((part / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        assert meta["duration"]["nanoseconds"] < 1000 * MS  # each part a closed bag of < 1 s
        got = read(part)
        joints += [m.position[0] for topic, _, m in got if topic == "/joints"]
        estops.append([(stamp - T0, m.data) for topic, stamp, m in got if topic == "/estop"])
    assert joints == [float(i) for i in range(35)]  # every message once, in order
    # the latched topic's last message opens each later part, at the part's start
    assert estops == [[(0, True)], [(1000 * MS, True), (1500 * MS, False)], [(2000 * MS, False)], [(3000 * MS, False)]]
    assert bag.counts["/estop"] == 2  # the repeats at part starts are not counted as received


def test_parts_by_size(tmp_path, store):
    one = len(joint(store, 0))
    bag = BagRecorder(["/joints"], tmp_path / "bag", split_size_mb=(4 * one - 0.5) / 1e6, typestore=store)
    bag.add_topic("/joints", "sensor_msgs/msg/JointState", [], latched=False)
    for i in range(10):
        t = T0 + i * MS
        if bag.split_due(t):
            bag.next_part(t)
        bag.write("/joints", t, joint(store, i))
    bag.close()
    sizes = [len(read(p)) for p in (tmp_path / "bag", tmp_path / "bag_part1", tmp_path / "bag_part2")]
    assert sizes == [4, 4, 2] and bag.status()[2]["parts"] == 3


def test_flush_puts_the_pending_chunk_on_disk(tmp_path, store):
    bag = BagRecorder(["/joints"], tmp_path / "bag", typestore=store)
    bag.add_topic("/joints", "sensor_msgs/msg/JointState", [], latched=False)
    assert bag.flush() is None and bag.flushes == 0  # nothing pending: nothing to do
    for i in range(3):
        bag.write("/joints", T0 + i * MS, joint(store, i))
    assert bag.unflushed() == 3 and bag.status()[2]["unflushed_messages"] == 3
    assert bag.flush() is None and bag.flushes == 1 and bag.unflushed() == 0
    bag.write("/joints", T0 + 3 * MS, joint(store, 3))  # not flushed: lost if the recorder died now
    (mcap,) = (tmp_path / "bag").glob("*.mcap")
    raw = read_unclosed(mcap)  # what a killed recorder would leave: the flushed messages
    assert not raw.complete and [m.log_time for m in raw.messages] == [T0, T0 + MS, T0 + 2 * MS]
    bag.close()
    assert len(read(tmp_path / "bag")) == 4
