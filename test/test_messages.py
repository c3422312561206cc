"""Every custom message crosses a real process boundary with its content intact."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from builtin_interfaces.msg import Time
from rclpy.node import Node

from robogesture_msgs.msg import AlignerFeatures, AudioChunk, AudioTokens, MotionChunk, MotorCommand

pytestmark = pytest.mark.ros
COUNT = 3


def _stamp(sec: int, nsec: int) -> Time:
    return Time(sec=sec, nanosec=nsec)


def make_messages(i: int, rng: np.random.Generator) -> dict:
    names = [f"j{k}" for k in range(41)]
    a = AudioChunk()
    a.header.stamp = _stamp(100 + i, 250_000_000)
    a.header.frame_id = "audio"
    a.seq = i
    a.utterance_id = f"utt-{i}"
    a.sample_rate = 16000
    a.samples = rng.uniform(-1, 1, 320).astype(np.float32)
    a.end_of_utterance = i == COUNT - 1

    t = AudioTokens()
    t.header.stamp = _stamp(100 + i, 0)
    t.seq = i
    t.utterance_id = f"utt-{i}"
    t.tokenizer = "rvq_mel"
    t.frame_rate = 50.0
    t.num_codebooks = 4
    t.frames = 5
    t.codes = rng.integers(0, 256, 20).astype(np.int32)
    t.first_frame_stamp = _stamp(100 + i, 0)

    f = AlignerFeatures()
    f.header.stamp = _stamp(200 + i, 5)
    f.chunk_seq = i
    f.frames = 30
    f.shallow_shape = [30, 8]
    f.shallow = rng.normal(size=240).astype(np.float32)
    f.deep_shape = [30, 4]
    f.deep = rng.normal(size=120).astype(np.float32)
    f.first_shape = [30, 2]
    f.first = rng.normal(size=60).astype(np.float32)
    f.beat = rng.uniform(0, 1, 60).astype(np.float32)
    f.semantic_class = 7
    f.semantic_label = "thumbs_up"
    f.semantic_confidence = 0.5
    f.topk_ids = np.array([7, 3, 0], dtype=np.int32)
    f.topk_probs = np.array([0.5, 0.3, 0.1], dtype=np.float32)
    f.global_semantic = rng.normal(size=16).astype(np.float32)

    m = MotionChunk()
    m.header.stamp = _stamp(300 + i, 33_333_333)
    m.seq = i
    m.fps = 30.0
    m.joint_names = names
    m.frames = 30
    m.positions = rng.normal(size=30 * 41).astype(np.float32)

    c = MotorCommand()
    c.header.stamp = _stamp(400 + i, 2_000_000)
    c.joint_names = names
    for field in ("q", "dq", "kp", "kd", "tau"):
        setattr(c, field, rng.normal(size=41).astype(np.float32))
    c.hold = bool(i % 2)
    return {"/t/audio_chunk": a, "/t/audio_tokens": t, "/t/features": f, "/t/motion": m, "/t/motor": c}


def test_every_message_type_round_trips_between_processes(spawn, tmp_path):
    out = tmp_path / "echo.json"
    echo = spawn("msg_echo.py", out, COUNT)
    rclpy.init()
    node = Node("msg_sender")
    try:
        types = {
            "/t/audio_chunk": AudioChunk,
            "/t/audio_tokens": AudioTokens,
            "/t/features": AlignerFeatures,
            "/t/motion": MotionChunk,
            "/t/motor": MotorCommand,
        }
        pubs = {topic: node.create_publisher(typ, topic, 10) for topic, typ in types.items()}
        deadline = time.monotonic() + 20
        while any(p.get_subscription_count() == 0 for p in pubs.values()):
            assert time.monotonic() < deadline, "echo process never subscribed"
            assert echo.poll() is None, "echo process died"
            rclpy.spin_once(node, timeout_sec=0.1)
        time.sleep(0.3)  # let the reliable readers finish matching on both sides
        rng = np.random.default_rng(0)
        sent = [make_messages(i, rng) for i in range(COUNT)]
        for batch in sent:
            for topic, msg in batch.items():
                pubs[topic].publish(msg)
            rclpy.spin_once(node, timeout_sec=0.02)
        echo.wait(timeout=20)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    assert echo.returncode == 0
    got = json.loads(out.read_text())

    for i in range(COUNT):
        a = got["/t/audio_chunk"][i]
        sa = sent[i]["/t/audio_chunk"]
        assert a["header"]["stamp"] == {"sec": 100 + i, "nanosec": 250_000_000}
        assert a["header"]["frame_id"] == "audio"
        assert a["seq"] == i and a["utterance_id"] == f"utt-{i}" and a["sample_rate"] == 16000
        np.testing.assert_array_equal(np.asarray(a["samples"], np.float32), np.asarray(sa.samples))
        assert a["end_of_utterance"] == (i == COUNT - 1)

        t = got["/t/audio_tokens"][i]
        st = sent[i]["/t/audio_tokens"]
        codes = np.asarray(t["codes"]).reshape(t["frames"], t["num_codebooks"])
        np.testing.assert_array_equal(codes, np.asarray(st.codes).reshape(5, 4))
        assert t["tokenizer"] == "rvq_mel" and t["frame_rate"] == 50.0
        assert t["first_frame_stamp"] == {"sec": 100 + i, "nanosec": 0}

        f = got["/t/features"][i]
        sf = sent[i]["/t/features"]
        shallow = np.asarray(f["shallow"], np.float32).reshape(f["shallow_shape"])
        assert shallow.shape == (30, 8)
        np.testing.assert_array_equal(shallow.ravel(), np.asarray(sf.shallow))
        np.testing.assert_array_equal(
            np.asarray(f["deep"], np.float32).reshape(f["deep_shape"]).ravel(), np.asarray(sf.deep)
        )
        np.testing.assert_array_equal(np.asarray(f["beat"], np.float32).reshape(30, 2).ravel(), np.asarray(sf.beat))
        assert f["semantic_class"] == 7 and f["semantic_label"] == "thumbs_up"
        assert f["topk_ids"] == [7, 3, 0]
        np.testing.assert_allclose(f["topk_probs"], [0.5, 0.3, 0.1], rtol=1e-6)
        assert len(f["global_semantic"]) == 16 and f["header"]["stamp"] == {"sec": 200 + i, "nanosec": 5}

        m = got["/t/motion"][i]
        sm = sent[i]["/t/motion"]
        pos = np.asarray(m["positions"], np.float32).reshape(m["frames"], len(m["joint_names"]))
        assert pos.shape == (30, 41)
        np.testing.assert_array_equal(pos.ravel(), np.asarray(sm.positions))
        assert m["joint_names"] == [f"j{k}" for k in range(41)] and m["fps"] == 30.0
        assert m["header"]["stamp"] == {"sec": 300 + i, "nanosec": 33_333_333}

        c = got["/t/motor"][i]
        sc = sent[i]["/t/motor"]
        for field in ("q", "dq", "kp", "kd", "tau"):
            np.testing.assert_array_equal(np.asarray(c[field], np.float32), np.asarray(getattr(sc, field)))
        assert c["hold"] == bool(i % 2) and c["header"]["stamp"] == {"sec": 400 + i, "nanosec": 2_000_000}
