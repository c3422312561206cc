"""The installed ``aligner`` and ``generator`` executables as real processes, on a tiny trained model.

A tiny aligner + generator (the tokenizer's real geometry, the robot's 41 joints) is trained for a
few steps on the models package's synthetic task and exported in the shipped checkpoint layout.
The test streams AudioTokens made by the shipped tokenizer from TTS speech it writes, one message
per token frame at the tokenizer's rate, like the tokenizer node:

1. utterance 1 (3.3 s): one /gesture/features per 30 motion frames of audio (3 complete + the
   flushed partial one), stamped audio start + k s, equal to ``AlignerStage`` run offline on the
   same codes; one /gesture/motion_raw per features message (30 x 41, finite, config joint order,
   same stamps), equal to ``generate_clip`` offline. Two mismatching AudioTokens (4 codebooks, another
   tokenizer) are reported as an ERROR on /diagnostics and change nothing.
2. utterance 2 (2.0 s, ends on a chunk boundary with an empty end marker, as the tokenizer sends
   it): a fresh start (new utterance_id), a repeated seq dropped, a lost frame bridged by holding
   the previous code frame; the end comes as an empty end-of-utterance features message that the
   generator forwards as an empty MotionChunk.
3. bad AlignerFeatures (wrong shape, NaN) sent to the generator: rejected with their reasons.
4. a missing checkpoint: exit code 2 and one line naming the path and `robogesture train`.
"""

from __future__ import annotations

import copy
import os
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import torch

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node

from robogesture.audio import tts
from robogesture.audio.resample import resample
from robogesture.audio.tokenizer import make_tokenizer
from robogesture.models.inference import AlignerStage, GeneratorStage, generate_clip, utterance_seed_of
from robogesture_msgs.msg import AlignerFeatures, AudioTokens, MotionChunk
from robogesture_nodes.common import QOS_CHUNKS, QOS_DIAGNOSTICS, diagnostic_values, to_sec, to_stamp
from ros_wait import wait_for as spin_wait

pytestmark = [pytest.mark.ros, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[1]
BIN = REPO / "install/robogesture_nodes/lib/robogesture_nodes"
torch.set_num_threads(1)
ERROR = 2


@pytest.fixture(scope="module")
def tokenizer():
    return make_tokenizer()


@pytest.fixture(scope="module")
def model(tiny_gesture_model):
    """A tiny model trained for 20 steps, exported as <dir>/aligner and <dir>/generator (conftest)."""
    return tiny_gesture_model


class Probe(Node):
    def __init__(self) -> None:
        super().__init__("aligner_generator_probe")
        self.features: list[AlignerFeatures] = []
        self.motion: list[MotionChunk] = []
        self.diag: dict[str, list[dict]] = {"aligner": [], "generator": []}
        self.create_subscription(AlignerFeatures, "/gesture/features", self.features.append, QOS_CHUNKS)
        self.create_subscription(MotionChunk, "/gesture/motion_raw", self.motion.append, QOS_CHUNKS)
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, QOS_DIAGNOSTICS)
        self.tokens_pub = self.create_publisher(AudioTokens, "/audio/tokens", QOS_CHUNKS)
        self.features_pub = self.create_publisher(AlignerFeatures, "/gesture/features", QOS_CHUNKS)

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name in self.diag:
                self.diag[st.name].append(
                    {"level": int.from_bytes(st.level, "little"), "message": st.message, **diagnostic_values(st)}
                )

    def wait_for(self, cond, timeout: float, what: str, procs=()) -> None:
        spin_wait(self, cond, timeout, what, procs)

    def spin_until(self, cond, timeout: float, procs=()) -> bool:
        deadline = time.monotonic() + timeout
        while not cond() and time.monotonic() < deadline:
            for p in procs:
                assert p.poll() is None, f"{p.args[0]} exited ({p.returncode})"
            rclpy.spin_once(self, timeout_sec=0.01)
        return bool(cond())

    def of(self, utt: str) -> tuple[list[AlignerFeatures], list[MotionChunk]]:
        return [f for f in self.features if f.utterance_id == utt], [m for m in self.motion if m.utterance_id == utt]


@pytest.fixture
def probe():
    rclpy.init()
    node = Probe()
    yield node
    node.destroy_node()
    rclpy.try_shutdown()


def tokens_msg(codes: np.ndarray, seq: int, stamp: float, utt: str, name: str, rate: float, eou: bool = False):
    msg = AudioTokens()
    msg.header.stamp = msg.first_frame_stamp = to_stamp(stamp)
    msg.seq, msg.utterance_id, msg.tokenizer, msg.frame_rate = seq, utt, name, rate
    msg.num_codebooks, msg.frames = codes.shape[1], codes.shape[0]
    msg.codes = np.ascontiguousarray(codes, dtype=np.int32).ravel()
    msg.end_of_utterance = eou
    return msg


def stream(probe: Probe, msgs: list[AudioTokens], rate: float) -> None:
    """Publish at the tokenizer's frame rate (as a real-time tokenizer does), spinning in between."""
    start = time.monotonic()
    for i, m in enumerate(msgs):
        while time.monotonic() < start + i / rate:
            rclpy.spin_once(probe, timeout_sec=0.002)
        probe.tokens_pub.publish(m)


def speech(tokenizer, seconds: float) -> np.ndarray:
    u = tts.synthesize(
        "Hello there. I am a robot, and I like to wave my hands while I am talking to you.", engine="espeak"
    )
    x = resample(u.samples, u.sample_rate, tokenizer.sample_rate).astype(np.float32)
    n = int(round(seconds * tokenizer.sample_rate))
    return np.pad(x, (0, max(0, n - len(x))))[:n]


def features_array(msg: AlignerFeatures, name: str) -> np.ndarray:
    return np.asarray(getattr(msg, name), np.float32).reshape([int(v) for v in getattr(msg, f"{name}_shape")])


def test_streamed_tokens_become_features_and_motion(model, tokenizer, launch_node, probe):
    cfg, name, F = model["cfg"], tokenizer.name, float(tokenizer.frame_rate)
    K = tokenizer.num_codebooks
    aligner = launch_node("robogesture_nodes", "aligner", "-p", f"checkpoint:={model['aligner']}")
    generator = launch_node("robogesture_nodes", "generator", "-p", f"checkpoint:={model['generator']}")
    procs = (aligner, generator)
    probe.wait_for(
        lambda: probe.tokens_pub.get_subscription_count() >= 1 and probe.count_publishers("/gesture/motion_raw") >= 1,
        60,
        "both nodes",
        procs,
    )
    # handshake: short utterances until one comes back as motion, so every link is matched
    zeros = np.zeros((1, K), np.int64)

    def warmed_up() -> bool:
        return any(m.utterance_id.startswith("warmup") for m in probe.motion)

    for n in range(10):
        t = probe.now()
        for i in range(5):
            probe.tokens_pub.publish(tokens_msg(zeros, i, t + i / F, f"warmup-{n}", name, F, eou=i == 4))
        if probe.spin_until(warmed_up, 5.0, procs):
            break
    assert warmed_up(), "no warm-up utterance came back as motion"

    # utterance 1: 3.3 s of speech, with two mismatching messages in the middle
    wav = speech(tokenizer, 4.0)
    codes1 = tokenizer.encode(wav[: int(3.3 * tokenizer.sample_rate)], pad_end=True)
    assert len(codes1) == 165
    t0 = probe.now() + 0.5
    msgs = [tokens_msg(codes1[i : i + 1], i, t0 + i / F, "speech-1", name, F, eou=i == 164) for i in range(165)]
    msgs.insert(60, tokens_msg(np.zeros((1, 4), np.int64), 60, t0 + 60 / F, "speech-1", name, F))
    msgs.insert(101, tokens_msg(codes1[100:101], 100, t0 + 100 / F, "speech-1", "mimi", F))
    # utterance 2: 2.0 s, a repeat of seq 10 after seq 20, frame 40 lost, then the tokenizer's empty end marker
    codes2 = tokenizer.encode(wav[8000:40000])
    assert len(codes2) == 100
    t1 = t0 + 4.0
    msgs2 = [tokens_msg(codes2[i : i + 1], i, t1 + i / F, "speech-2", name, F) for i in range(100) if i != 40]
    msgs2.insert(21, tokens_msg(codes2[10:11], 10, t1 + 10 / F, "speech-2", name, F))
    msgs2.append(tokens_msg(np.zeros((0, K), np.int64), 100, t1 + 100 / F, "speech-2", name, F, eou=True))
    stream(probe, msgs + msgs2, F)
    probe.wait_for(lambda: any(m.end_of_utterance for m in probe.of("speech-2")[1]), 30, "utterance 2's end", procs)

    # bad features straight to the generator: wrong shape, NaN
    probe.wait_for(lambda: probe.features_pub.get_subscription_count() >= 1, 10, "the generator's subscription")
    bad_shape, bad_nan = (copy.deepcopy(f) for f in probe.of("speech-1")[0][:2])
    bad_shape.utterance_id, bad_shape.deep = "bad", np.asarray(bad_shape.deep)[:-1]
    bad_nan.utterance_id, bad_nan.beat = "bad", np.full(len(bad_nan.beat), np.nan, np.float32)
    probe.features_pub.publish(bad_shape)
    probe.features_pub.publish(bad_nan)
    n_diag = {k: len(v) for k, v in probe.diag.items()}

    def reported() -> bool:
        g = probe.diag["generator"][n_diag["generator"] :]
        a = probe.diag["aligner"][n_diag["aligner"] :]
        return bool(a) and bool(g) and int(g[-1]["rejected"]) >= 2

    probe.wait_for(reported, 10, "diagnostics after the stream", procs)

    # ----- utterance 1: features
    feats1, motion1 = probe.of("speech-1")
    assert [f.chunk_seq for f in feats1] == [0, 1, 2, 3]  # 3 complete chunks + the flushed 0.3 s
    assert [f.end_of_utterance for f in feats1] == [False, False, False, True]
    np.testing.assert_allclose([to_sec(f.header.stamp) for f in feats1], t0 + np.arange(4), atol=2e-6)
    a_cfg = cfg.aligner
    offline = AlignerStage.from_dir(model["aligner"], num_threads=1)
    ref1 = offline.push(codes1) + offline.flush()
    assert len(ref1) == 4
    for f, r in zip(feats1, ref1, strict=True):
        assert f.frames == a_cfg.chunk_frames
        for field in ("first", "shallow", "deep"):
            a = features_array(f, field)
            assert a.shape == (a_cfg.window_motion_frames, a_cfg.d_model)
            np.testing.assert_allclose(a, getattr(r, field), rtol=1e-5, atol=1e-6)
        beat = np.asarray(f.beat).reshape(-1, 2)
        assert beat.shape == (a_cfg.chunk_frames, 2) and np.all((beat >= 0) & (beat <= 1))
        np.testing.assert_allclose(beat, r.beat, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(f.global_semantic, r.global_semantic, rtol=1e-5, atol=1e-6)
        ids, probs = np.asarray(f.topk_ids), np.asarray(f.topk_probs)
        assert len(ids) == len(probs) == 5 and len(set(ids.tolist())) == 5
        assert np.all(np.diff(probs) <= 0) and probs.sum() <= 1 + 1e-6 and np.all(probs >= 0)
        assert np.all((ids >= 0) & (ids < a_cfg.num_outputs))
        np.testing.assert_array_equal(ids, r.topk_ids)
        np.testing.assert_allclose(probs, r.topk_probs, rtol=1e-5, atol=1e-7)
        assert f.semantic_class == ids[0] and f.semantic_confidence == pytest.approx(probs[0])
        assert f.semantic_label == model["names"][f.semantic_class]
    # ----- utterance 1: motion
    assert [m.seq for m in motion1] == [0, 1, 2, 3]
    assert [m.end_of_utterance for m in motion1] == [False, False, False, True]
    assert [m.header.stamp for m in motion1] == [f.header.stamp for f in feats1]
    gen_off = GeneratorStage.from_dir(model["generator"], {"num_threads": 1})
    # the node draws each utterance's noise from its id (parameter noise: utterance_id)
    clip1 = generate_clip(
        AlignerStage.from_dir(model["aligner"], num_threads=1),
        gen_off,
        codes1,
        utterance_seed=utterance_seed_of("speech-1"),
    )
    for m, c in zip(motion1, clip1.chunks, strict=True):
        assert list(m.joint_names) == model["joints"] and m.fps == pytest.approx(30.0) and m.frames == 30
        q = np.asarray(m.positions, np.float32).reshape(30, 41)
        assert np.all(np.isfinite(q))
        np.testing.assert_allclose(q, c.positions, rtol=1e-5, atol=1e-5)

    # ----- utterance 2: fresh start, lost frame held, repeat dropped, empty end marker
    feats2, motion2 = probe.of("speech-2")
    assert [f.chunk_seq for f in feats2] == [0, 1, 2] and [f.frames for f in feats2] == [30, 30, 0]
    assert [f.end_of_utterance for f in feats2] == [False, False, True]
    np.testing.assert_allclose([to_sec(f.header.stamp) for f in feats2], t1 + np.arange(3), atol=2e-6)
    held = codes2.copy()
    held[40] = codes2[39]
    offline.reset()
    ref2 = offline.push(held) + offline.flush()
    assert len(ref2) == 2
    for f, r in zip(feats2[:2], ref2, strict=True):
        np.testing.assert_allclose(features_array(f, "deep"), r.deep, rtol=1e-5, atol=1e-6)
    assert [m.frames for m in motion2] == [30, 30, 0] and [m.seq for m in motion2] == [0, 1, 2]
    assert [m.end_of_utterance for m in motion2] == [False, False, True] and len(motion2[2].positions) == 0
    clip2 = generate_clip(
        AlignerStage.from_dir(model["aligner"], num_threads=1),
        gen_off,
        held,
        utterance_seed=utterance_seed_of("speech-2"),
    )
    for m, c in zip(motion2[:2], clip2.chunks, strict=True):
        np.testing.assert_allclose(np.asarray(m.positions).reshape(30, 41), c.positions, rtol=1e-5, atol=1e-5)
    assert not probe.of("bad")[1]

    # ----- diagnostics
    a = probe.diag["aligner"][-1]
    assert a["rejected_by_reason"] == "num_codebooks:1,out_of_order:1,tokenizer:1"
    assert int(a["gap_frames"]) == 1 and int(a["rejected"]) == 3
    warm = len([m for m in probe.motion if m.utterance_id.startswith("warmup")])
    assert int(a["chunks_published"]) >= 6 + warm and int(a["markers_published"]) == 1
    assert a["tokenizer_expected"] == name and a["labels_source"] == "checkpoint"
    errors = [d for d in probe.diag["aligner"] if d["level"] == ERROR]
    assert errors and "tokenizer does not fit" in errors[0]["message"]
    assert float(a["aligner_ms_median"]) > 0
    g = probe.diag["generator"][-1]
    assert int(g["chunks_published"]) >= 6 + warm and int(g["markers_published"]) == 1
    assert g["rejected_by_reason"] == "nonfinite:1,shape:1"
    assert float(g["generation_ms_median"]) > 0 and float(g["generation_ms_p99"]) >= float(g["generation_ms_median"])
    expected_violations = sum(c.limit_violations for c in clip1.chunks + clip2.chunks)
    assert int(g["limit_violations"]) >= expected_violations  # the warm-up chunks add their own
    assert g["steps"] == str(cfg.inference.steps) and g["guidance"] == cfg.inference.guidance
    # graceful degradation is wired: every generated chunk is counted at its level
    levels = g["degrade_levels"].split(",")
    assert levels[0] == f"{cfg.inference.steps}x{1 if cfg.inference.guidance == 'none' else 2}", g
    assert sum(int(c) for c in g["chunks_per_level"].split(",")) >= int(g["chunks_published"]), g
    for d in (a, g):  # the default runtime, and threads measured at start (threads: 0)
        assert d["runtime"] == "onnx" and d["threads"] in ("1", "2"), d
        assert d["threads_choice"].startswith("measured: 1 thread(s) ") and "2 thread(s)" in d["threads_choice"], d
    assert aligner.poll() is None and generator.poll() is None


@pytest.mark.parametrize("node", ["aligner", "generator"])
def test_missing_checkpoint_exits_2_with_one_clear_line(node, tmp_path):
    missing = tmp_path / "no_model"
    proc = subprocess.run(
        [
            str(BIN / node),
            "--ros-args",
            "--params-file",
            str(REPO / "config" / f"{node}.yaml"),
            "-p",
            f"checkpoint:={missing}",
        ],
        capture_output=True,
        text=True,
        timeout=60,
        env=os.environ.copy(),
    )
    assert proc.returncode == 2
    err = proc.stderr.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1
    assert str(missing) in err and "robogesture train --stage" in err


def test_lookahead_stage_waits_for_the_lookahead_audio(model):
    """lookahead_s = 0.3: chunk k is emitted once 0.3 s of chunk k + 1 arrived, on a window moved that much."""
    from robogesture.models.aligner import window_resample_matrix
    from robogesture.models.checkpoint import load_aligner

    aligner = load_aligner(model["aligner"])
    c = aligner.cfg
    stage = AlignerStage(aligner, 1, 5, lookahead_s=0.3)
    codes = np.random.default_rng(0).integers(0, c.codebook_size, (105, c.num_codebooks))  # 2.1 s
    emitted = [(i, f) for i in range(len(codes)) for f in stage.push(codes[i : i + 1])]
    assert [(i, f.chunk_index) for i, f in emitted] == [(64, 0)]  # 1 s + 0.3 s = 65 frames
    tail = stage.flush()  # chunk 1 waits for audio that never comes, chunk 2 holds 0.1 s
    assert [f.chunk_index for f in tail] == [1, 2] and [f.end_of_utterance for f in tail] == [False, True]
    window = np.zeros((c.window_frames, c.num_codebooks), np.int64)
    pad = np.ones(c.window_frames, bool)
    window[85:], pad[85:] = codes[:65], False  # token frames [-85, 65): 0.3 s later than without lookahead
    R = torch.from_numpy(window_resample_matrix(c.window_frames, c.frame_rate, c.window_motion_frames, c.fps, 0.3))
    ref = AlignerStage(aligner, 1).process_window(window, pad, 0, R)
    for field in ("first", "deep", "beat", "global_semantic"):
        np.testing.assert_allclose(getattr(emitted[0][1], field), getattr(ref, field), rtol=1e-5, atol=1e-6)
    plain = AlignerStage(aligner, 1)
    assert not np.allclose(plain.push(codes[:50])[0].deep, ref.deep, atol=1e-4)  # the lookahead changed the input


def test_known_words_steer_the_chunk_class_unknown_speech_keeps_the_head(model, tokenizer, launch_node, probe):
    """semantics fused: a sentence's words on /dialogue/speech (as the speaker sends them) make the
    chunks around a trigger phrase carry its class; an utterance without words keeps the head's
    classes (the same as offline); malformed words are counted and change nothing."""
    from std_msgs.msg import String

    from robogesture.dialogue.text_semantics import TextSemantics
    from robogesture.gestures.library import load_library
    from robogesture_nodes import dialogue_topics as dt

    name, F, K = tokenizer.name, float(tokenizer.frame_rate), tokenizer.num_codebooks
    names = model[
        "names"
    ]  # the tiny model's classes: none + the library's first 4 (after_you, air_quotes, angry, apart)
    ids = {n: i for i, n in enumerate(names) if i}
    aligner = launch_node(
        "robogesture_nodes",
        "aligner",
        "-p",
        f"checkpoint:={model['aligner']}",
        "-p",
        "semantics:=fused",
        "-p",
        "text_weight:=0.8",
    )
    speech_pub = probe.create_publisher(String, dt.SPEECH, dt.QOS_DIALOGUE)
    probe.wait_for(
        lambda: probe.tokens_pub.get_subscription_count() >= 1 and speech_pub.get_subscription_count() >= 1,
        60,
        "the aligner",
        (aligner,),
    )
    zeros = np.zeros((1, K), np.int64)
    for n in range(10):  # handshake: an utterance comes back as features
        t = probe.now()
        for i in range(5):
            probe.tokens_pub.publish(tokens_msg(zeros, i, t + i / F, f"warmup-{n}", name, F, eou=i == 4))
        if probe.spin_until(lambda: any(f.utterance_id.startswith("warmup") for f in probe.features), 5.0, (aligner,)):
            break
    codes = tokenizer.encode(speech(tokenizer, 4.0), pad_end=True)
    assert len(codes) == 200
    t0 = probe.now() + 0.5
    text = "hmm hmm hmm hmm so angry hmm hmm hmm hmm hmm hmm"
    words = [[w, round(t0 + 0.3 * i, 4), round(t0 + 0.3 * i + 0.25, 4)] for i, w in enumerate(text.split())]
    event = {"reply_id": "reply#1", "audio_utterance_id": "reply#1", "event": "start", "sentence": 0, "words": words}
    speech_pub.publish(
        dt.to_msg(
            {"reply_id": "bad", "audio_utterance_id": "reply#0", "event": "start", "words": [["angry", "soon", 1.0]]}
        )
    )
    speech_pub.publish(dt.to_msg(event))
    probe.spin_until(lambda: False, 0.3, (aligner,))
    stream(
        probe, [tokens_msg(codes[i : i + 1], i, t0 + i / F, "reply#1", name, F, eou=i == 199) for i in range(200)], F
    )
    stream(
        probe, [tokens_msg(codes[i : i + 1], i, t0 + 5 + i / F, "mic-1", name, F, eou=i == 199) for i in range(200)], F
    )
    probe.wait_for(
        lambda: len(probe.of("reply#1")[0]) == 4 and len(probe.of("mic-1")[0]) == 4, 20, "the features", (aligner,)
    )
    ts = TextSemantics(load_library(), ids, 30.0, 30)
    assert [g.classes for g in ts.add_sentence("reply#1", [tuple(w) for w in words])] == [("angry",)]
    expected = [ids[c[0]] if (c := ts.chunk_classes("reply#1", t0 + k)) else 0 for k in range(4)]
    assert ids["angry"] in expected and 0 in expected
    feats = sorted(probe.of("reply#1")[0], key=lambda f: f.chunk_seq)
    assert [f.semantic_class for f in feats] == expected
    for f in feats:
        assert f.semantic_confidence >= 0.8 - 1e-6 and f.topk_ids[0] == f.semantic_class
        assert f.semantic_label == names[f.semantic_class] and np.all(np.diff(f.topk_probs) <= 1e-7)
    # no words for mic-1: the semantic head's own classes, as offline
    stage = AlignerStage.from_dir(model["aligner"], 1, 5)
    offline = [f for i in range(200) for f in stage.push(codes[i : i + 1])] + stage.flush()
    mic = sorted(probe.of("mic-1")[0], key=lambda f: f.chunk_seq)
    assert [f.semantic_class for f in mic] == [f.class_id for f in offline]
    np.testing.assert_allclose(
        [f.semantic_confidence for f in mic], [f.confidence for f in offline], rtol=1e-4, atol=1e-5
    )
    probe.wait_for(
        lambda: probe.diag["aligner"] and int(probe.diag["aligner"][-1]["text_chunks"]) == 4,
        10,
        "the aligner's diagnostics",
        (aligner,),
    )
    d = probe.diag["aligner"][-1]
    assert d["semantics"] == "fused" and int(d["words_rejected"]) == 1 and int(d["word_sentences"]) == 1
    assert int(d["text_gesture_chunks"]) == sum(1 for c in expected if c)
