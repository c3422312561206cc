"""The reply's tag steers the gesture: /dialogue/style -> the generator scales that reply's motion.

Unit checks of :mod:`robogesture.dialogue.style` on known answers, then the installed ``generator``
as a real process on the tiny trained model: the same AlignerFeatures (an offline AlignerStage on
TTS speech made here) published once as an unannounced utterance and once as ``reply#7``, for
which a style with amplitude 0.5 was announced. The styled motion is the plain motion with the
upper body halved about the rest pose and the hands unchanged; malformed style messages are
counted and change nothing.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from robogesture.dialogue.responder import style_table
from robogesture.dialogue.style import GestureStyle, StyleBook, scale_motion
from robogesture.robot import RobotConfig
from ros_wait import wait_for as spin_wait

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def cfg() -> RobotConfig:
    return RobotConfig.load()


# ------------------------------------------------------------------ unit


def test_style_values_are_validated():
    assert GestureStyle("calm", 0.75, 0.85).amplitude == 0.75
    for amplitude, tempo in ((0.0, 1.0), (3.5, 1.0), (float("nan"), 1.0), (1.0, 0.2), (1.0, 5.0)):
        with pytest.raises(ValueError):
            GestureStyle("x", amplitude, tempo)
    rid, style = GestureStyle.from_payload({"reply_id": "reply#1", "tag": "sad", "amplitude": 0.7, "tempo": 0.8})
    assert rid == "reply#1" and style == GestureStyle("sad", 0.7, 0.8)
    for bad, why in (
        ({"tag": "sad", "amplitude": 1, "tempo": 1}, "reply_id"),
        ({"reply_id": "r", "tempo": 1}, "amplitude missing"),
        ({"reply_id": "r", "amplitude": "big", "tempo": 1}, "must be numbers"),
        ({"reply_id": "r", "amplitude": 9, "tempo": 1}, "amplitude must be"),
    ):
        with pytest.raises(ValueError, match=why):
            GestureStyle.from_payload(bad)
    with pytest.raises(ValueError, match="out of range"):  # the responder's table uses the same ranges
        style_table(["chat", "wild"], [1.0, 4.0], [1.0, 1.0])


def test_style_book_keeps_the_newest_styles_by_utterance():
    book = StyleBook(capacity=2)
    assert book.lookup("reply#1") == (GestureStyle(), False)
    for i in range(3):
        book.add(f"reply#{i}", GestureStyle("excited", 1.0 + 0.1 * i, 1.0))
    assert len(book) == 2 and book.lookup("reply#0")[1] is False  # the oldest dropped
    assert book.lookup("reply#2") == (GestureStyle("excited", 1.2, 1.0), True)


def test_scale_motion_scales_the_upper_body_about_rest(cfg):
    rng = np.random.default_rng(0)
    span = cfg.upper - cfg.lower
    q = (cfg.rest + rng.uniform(-0.2, 0.2, (30, cfg.dim)) * span).clip(cfg.lower, cfg.upper).astype(np.float32)
    body, hands = cfg.upper_body_indices, cfg.hand_indices
    assert scale_motion(q, cfg.rest, cfg.lower, cfg.upper, body, 1.0) is q
    half = scale_motion(q, cfg.rest, cfg.lower, cfg.upper, body, 0.5)
    assert half.dtype == q.dtype and half.shape == q.shape
    np.testing.assert_allclose(half[:, body] - cfg.rest[body], 0.5 * (q[:, body] - cfg.rest[body]), atol=1e-6)
    np.testing.assert_array_equal(half[:, hands], q[:, hands])
    big = scale_motion(q, cfg.rest, cfg.lower, cfg.upper, body, 3.0)
    assert np.all(big >= cfg.lower - 1e-6) and np.all(big <= cfg.upper + 1e-6)
    clipped = np.isclose(big[:, body], cfg.lower[body], atol=1e-6) | np.isclose(
        big[:, body], cfg.upper[body], atol=1e-6
    )
    assert clipped.any()  # 3 x 20 % of a range leaves it somewhere: those frames sit at the limit
    free = ~clipped
    np.testing.assert_allclose(
        (big[:, body] - cfg.rest[body])[free], 3.0 * (q[:, body] - cfg.rest[body])[free], atol=1e-5
    )


# ------------------------------------------------------------------ the generator node


@pytest.mark.ros
@pytest.mark.slow
def test_generator_scales_an_announced_reply(tiny_gesture_model, launch_node, cfg):
    rclpy = pytest.importorskip("rclpy")
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node
    from std_msgs.msg import String

    from robogesture.audio import tts
    from robogesture.audio.resample import resample
    from robogesture.audio.tokenizer import make_tokenizer
    from robogesture.models.inference import AlignerStage
    from robogesture_msgs.msg import AlignerFeatures, MotionChunk
    from robogesture_nodes import dialogue_topics as dt
    from robogesture_nodes.aligner_node import features_msg
    from robogesture_nodes.common import QOS_CHUNKS, QOS_DIAGNOSTICS, diagnostic_values, to_stamp

    tok = make_tokenizer()
    u = tts.synthesize("I am so happy to see you here today, my friend.", engine="espeak")
    codes = tok.encode(resample(u.samples, u.sample_rate, tok.sample_rate).astype(np.float32), pad_end=True)
    stage = AlignerStage.from_dir(tiny_gesture_model["aligner"], num_threads=1)
    feats = stage.push(codes) + stage.flush()
    assert len(feats) >= 2
    T = tiny_gesture_model["cfg"].aligner.chunk_frames
    names = tiny_gesture_model["names"]

    # noise: fixed -- the plain and the styled utterance must draw the same noise to compare their motion
    generator = launch_node(
        "robogesture_nodes", "generator", "-p", f"checkpoint:={tiny_gesture_model['generator']}", "-p", "noise:=fixed"
    )
    rclpy.init()
    node = Node("style_probe")
    motion: dict[str, list[MotionChunk]] = {}
    diag: list[dict] = []
    node.create_subscription(
        MotionChunk, "/gesture/motion_raw", lambda m: motion.setdefault(m.utterance_id, []).append(m), QOS_CHUNKS
    )
    node.create_subscription(
        DiagnosticArray,
        "/diagnostics",
        lambda m: diag.extend(diagnostic_values(s) for s in m.status if s.name == "generator"),
        QOS_DIAGNOSTICS,
    )
    features_pub = node.create_publisher(AlignerFeatures, "/gesture/features", QOS_CHUNKS)
    style_pub = node.create_publisher(String, dt.STYLE, dt.QOS_DIALOGUE)

    def wait_for(cond, timeout: float, what: str) -> None:
        spin_wait(node, cond, timeout, what, (generator,))

    def speak(utt: str) -> None:
        t0 = node.get_clock().now().nanoseconds * 1e-9
        for f in feats:
            msg = features_msg(f, T, names)
            msg.header.stamp, msg.chunk_seq, msg.utterance_id = to_stamp(t0 + f.chunk_index), f.chunk_index, utt
            features_pub.publish(msg)
        wait_for(lambda: len(motion.get(utt, [])) == len(feats), 30, f"the motion of {utt}")

    try:
        wait_for(
            lambda: features_pub.get_subscription_count() >= 1 and style_pub.get_subscription_count() >= 1,
            60,
            "the generator's subscriptions",
        )
        for bad in (
            "not json",
            json.dumps({"reply_id": "reply#7", "amplitude": 0.0, "tempo": 1.0}),
            json.dumps({"reply_id": "reply#7", "tempo": 1.0}),
        ):
            style_pub.publish(String(data=bad))
        style_pub.publish(dt.to_msg({"reply_id": "reply#7", "tag": "calm", "amplitude": 0.5, "tempo": 0.85}))
        wait_for(
            lambda: diag and int(diag[-1]["styles_received"]) == 1 and int(diag[-1]["styles_rejected"]) == 3,
            10,
            "the styles counted",
        )
        speak("mic-1")  # no reply announced it: amplitude 1
        wait_for(lambda: diag[-1]["utterance_id"] == "mic-1", 10, "mic-1 on /diagnostics")
        assert diag[-1]["style_tag"] == "" and float(diag[-1]["style_amplitude"]) == 1.0
        speak("reply#7")
        wait_for(lambda: diag[-1]["utterance_id"] == "reply#7", 10, "reply#7 on /diagnostics")
        assert diag[-1]["style_tag"] == "calm" and float(diag[-1]["style_amplitude"]) == 0.5
        assert int(diag[-1]["styled_utterances"]) == 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()

    def positions(utt: str) -> np.ndarray:
        return np.concatenate([np.asarray(m.positions, np.float32).reshape(m.frames, cfg.dim) for m in motion[utt]])

    plain, styled = positions("mic-1"), positions("reply#7")  # the same features, seed and fresh history
    body, hands = cfg.upper_body_indices, cfg.hand_indices
    offset = plain[:, body] - cfg.rest[body]
    assert np.abs(offset).max() > 0.01  # the plain motion moves: there is something to scale
    want = np.clip(cfg.rest[body] + 0.5 * offset, cfg.lower[body], cfg.upper[body])  # the tiny model may overshoot
    np.testing.assert_allclose(styled[:, body], want, atol=1e-5)
    np.testing.assert_allclose(styled[:, hands], plain[:, hands], atol=1e-6)
    ratio = np.abs(styled[:, body] - cfg.rest[body]).mean() / np.abs(offset).mean()
    print(f"styled/plain upper-body excursion from rest: {ratio:.3f} over {len(plain)} frames")
