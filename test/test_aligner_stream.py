"""robogesture.aligner_stream: the aligner node's stream logic, ROS-free, on a simulated clock.

A small aligner with random weights (the tiny test geometry at the tokenizer's 50 Hz) runs in the
real :class:`AlignerStage`; token messages are fed as the node gets them (one per token frame,
stamped on an audio timeline), and every emitted chunk is compared with the stage run offline on
the codes the stream should have heard.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from robogesture.aligner_stream import (
    AlignerDiagnostics,
    AlignerStream,
    ChunkOut,
    TextSteering,
    class_labels,
    class_names_from,
    expected_tokenizer,
    setup_aligner,
    token_codes,
)
from robogesture.diagnostics import ERROR, OK, WARN
from robogesture.models.aligner import Aligner
from robogesture.models.checkpoint import WEIGHTS, file_sha256, save_aligner
from robogesture.models.inference import AlignerStage
from robogesture.models.synthetic import tiny_model_config
from robogesture.node_params import AlignerParams
from robogesture.utterance import InputRejected

torch.set_num_threads(1)
FR = 50.0  # token frames per second
T0 = 1_700_000_000.25  # audio timeline on the ROS (epoch) time base, like the nodes


class SimClock:
    def __init__(self, t: float) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


@pytest.fixture(scope="module")
def aligner() -> Aligner:
    torch.manual_seed(0)
    cfg = tiny_model_config(41, FR, 64, 4).aligner
    return Aligner(cfg).eval()


@pytest.fixture
def run(aligner):
    """A stream, its emitted chunks and its clock."""
    out: list[ChunkOut] = []
    clock = SimClock(T0 - 5.0)
    stream = AlignerStream(AlignerStage(aligner, 1, 5, runtime="torch"), out.append, clock, max_gap_s=1.0)
    return stream, out, clock


def codes_of(aligner, frames: int, seed: int = 0) -> np.ndarray:
    c = aligner.cfg
    return np.random.default_rng(seed).integers(0, c.codebook_size, (frames, c.num_codebooks))


def offline(aligner, codes: np.ndarray):
    stage = AlignerStage(aligner, 1, 5, runtime="torch")
    return stage.push(codes) + stage.flush()


def feed(stream, codes, utt, t0, skip=(), eou_at=None, first_seq=0):
    """One message per token frame (frame i stamped t0 + i / FR), seq = i; ``skip``: lost frames."""
    last = len(codes) - 1 if eou_at is None else eou_at
    for i in range(len(codes)):
        if i not in skip:
            stream.push(utt, first_seq + i, t0 + i / FR, codes[i : i + 1], i == last)


def same(out: list[ChunkOut], ref, t0: float, utt: str, ended: bool = True) -> None:
    """The utterance's chunks as offline, stamped t0 + k s, the last flagged when it ``ended``."""
    assert [o.chunk_seq for o in out] == [f.chunk_index for f in ref]
    assert all(o.utterance_id == utt for o in out)
    np.testing.assert_allclose([o.stamp for o in out], t0 + np.arange(len(out)), atol=1e-6)
    assert [o.end_of_utterance for o in out] == [False] * (len(out) - 1) + [ended]
    for o, r in zip(out, ref, strict=True):
        for name in ("deep", "beat", "global_semantic"):
            np.testing.assert_allclose(getattr(o.features, name), getattr(r, name), rtol=1e-5, atol=1e-6)


def test_an_utterance_gives_one_chunk_per_second_and_the_flushed_rest(aligner, run):
    stream, out, _ = run
    codes = codes_of(aligner, 165)  # 3.3 s
    feed(stream, codes, "u", T0)
    same(out, offline(aligner, codes), T0, "u")
    assert [o.end_of_utterance for o in out] == [False, False, False, True]
    assert [o.waited_for - o.stamp for o in out] == pytest.approx([1.0] * 4)  # each waited for its own second
    assert stream.stats["chunks_published"] == 4 and stream.utterances == 1 and stream.tracker.in_progress is None


def test_a_lost_frame_is_held_a_repeat_dropped_and_an_overlap_rejected(aligner, run):
    stream, out, _ = run
    codes = codes_of(aligner, 100)
    feed(stream, codes[:21], "u", T0, skip={15}, eou_at=-1)
    with pytest.raises(InputRejected) as exc:  # a repeat of seq 10 after seq 20
        stream.push("u", 10, T0 + 10 / FR, codes[10:11], False)
    assert exc.value.reason == "out_of_order"
    with pytest.raises(InputRejected) as exc:  # a new seq whose frames were already heard
        stream.push("u", 21, T0 + 19 / FR, codes[19:21], False)
    assert exc.value.reason == "overlap"
    for i in range(21, 100):
        stream.push("u", i, T0 + i / FR, codes[i : i + 1], i == 99)
    held = codes.copy()
    held[15] = codes[14]
    same(out, offline(aligner, held), T0, "u")
    assert stream.stats["gap_frames"] == 1 and stream.stats["frames"] == 100


def test_an_utterance_ending_on_a_chunk_boundary_ends_with_an_empty_marker(aligner, run):
    stream, out, _ = run
    codes = codes_of(aligner, 100)  # 2.0 s: both chunks are complete before the end comes
    feed(stream, codes, "u", T0, eou_at=-1)
    stream.push("u", 100, T0 + 2.0, codes[:0], True)  # the tokenizer's empty end marker
    assert [(o.chunk_seq, o.features is None, o.end_of_utterance) for o in out] == [
        (0, False, False),
        (1, False, False),
        (2, True, True),
    ]
    assert out[2].stamp == pytest.approx(T0 + 2.0) and stream.stats["markers_published"] == 1
    stream.push("v", 0, T0 + 3.0, codes[:0], True)  # an utterance with nothing in it: no marker
    assert len(out) == 3 and stream.stats["markers_published"] == 1


def test_a_new_utterance_flushes_one_that_never_ended_and_starts_fresh(aligner, run):
    stream, out, _ = run
    a, b = codes_of(aligner, 70, 1), codes_of(aligner, 60, 2)
    feed(stream, a, "u", T0, eou_at=-1)  # its end never comes
    feed(stream, b, "v", T0 + 2.0)
    same([o for o in out if o.utterance_id == "u"], offline(aligner, a), T0, "u")
    same([o for o in out if o.utterance_id == "v"], offline(aligner, b), T0 + 2.0, "v")
    assert stream.utterances == 2


def test_a_gap_longer_than_max_gap_s_restarts_the_utterance(aligner, run):
    stream, out, _ = run
    a, b = codes_of(aligner, 40, 1), codes_of(aligner, 40, 2)
    feed(stream, a, "u", T0, eou_at=-1)
    t1 = T0 + (40 + 60) / FR  # 1.2 s of frames missing
    for i in range(40):
        stream.push("u", 40 + i, t1 + i / FR, b[i : i + 1], i == 39)
    assert stream.stats["restarts"] == 1 and stream.stats["gap_frames"] == 0
    first, second = out[:1], out[1:]
    same(first, offline(aligner, a), T0, "u")  # what was heard ends there, flagged
    same(second, offline(aligner, b), t1, "u")  # the rest is a new utterance from that message on


def test_a_stream_joining_mid_utterance_names_the_rest_and_times_it_from_its_first_message(aligner, run):
    stream, out, _ = run
    codes = codes_of(aligner, 80)
    feed(stream, codes, "reply#3", T0 + 1.0, first_seq=50)
    same(out, offline(aligner, codes), T0 + 1.0, "reply#3~join50")
    assert stream.tracker.joins == 1


def test_messages_without_a_stamp_are_timed_on_the_clock_and_an_abort_starts_afresh(aligner, run):
    stream, out, clock = run
    codes = codes_of(aligner, 115)
    for i in range(55):
        stream.push("u", i, 0.0, codes[i : i + 1], False)
    assert len(out) == 1 and out[0].stamp == clock.t  # the utterance's start: the clock at its first message
    stream.abort()  # a processing error: the state is unknown
    clock.t += 10.0
    for i in range(55, 115):
        stream.push("u", i, 0.0, codes[i : i + 1], i == 114)
    assert [o.chunk_seq for o in out] == [0, 0, 1]  # the same id, started afresh (nothing flushed)
    same(out[1:], offline(aligner, codes[55:]), clock.t, "u")


def test_token_codes_check_the_tokenizer_geometry(aligner):
    c = aligner.cfg
    good = dict(
        tokenizer="rvq",
        num_codebooks=c.num_codebooks,
        frame_rate=FR,
        frames=2,
        codes=np.arange(2 * c.num_codebooks) % c.codebook_size,
    )
    assert token_codes(c, "rvq", **good).shape == (2, c.num_codebooks)
    assert token_codes(c, "", **{**good, "tokenizer": "other"}).shape == (2, c.num_codebooks)  # not checked
    for change, reason in (
        ({"tokenizer": "mimi"}, "tokenizer"),
        ({"num_codebooks": 8}, "num_codebooks"),
        ({"frame_rate": 25.0}, "frame_rate"),
        ({"frame_rate": float("nan")}, "frame_rate"),
        ({"frames": 3}, "shape"),
        ({"codes": [c.codebook_size] * (2 * c.num_codebooks)}, "code_range"),
        ({"codes": [-1] * (2 * c.num_codebooks)}, "code_range"),
    ):
        with pytest.raises(InputRejected) as exc:
            token_codes(c, "rvq", **{**good, **change})
        assert exc.value.reason == reason


def test_labels_come_from_the_checkpoint_a_file_or_ids(aligner, tmp_path):
    c = aligner.cfg  # 4 classes + none
    warned: list[str] = []
    names = ["none", "a", "b", "c", "d"]
    assert class_labels({"classes": {"names": names}}, "", c, warned.append) == (names, "checkpoint")
    f = tmp_path / "meta.json"
    f.write_text(json.dumps({"classes": {"names": names[:3]}}))
    assert class_labels({}, str(f), c) == (names[:3] + ["class_3", "class_4"], str(f))
    y = tmp_path / "names.yaml"
    y.write_text("[none, a, b, c, d, e, f]\n")
    assert class_labels({}, str(y), c, warned.append) == (names, str(y))  # the extra names are unused
    assert warned and "extra names" in warned[-1]
    (tmp_path / "empty.json").write_text("{}")
    for bad in (tmp_path / "missing.json", tmp_path / "empty.json"):
        with pytest.raises(ValueError, match="parameter labels"):
            class_labels({}, str(bad), c)
    # the gesture library has more classes than this aligner: ids
    assert class_labels({}, "", c) == (["none", "class_1", "class_2", "class_3", "class_4"], "ids")
    assert class_names_from(["none", 3]) is None and class_names_from({"names": ["none"]}) == ["none"]


def test_the_expected_tokenizer_is_the_checkpoints_or_a_configured_one_that_fits(aligner):
    c = aligner.cfg
    assert expected_tokenizer({"tokenizer": "whisper_rvq"}, c) == "whisper_rvq"
    assert expected_tokenizer({"tokenizer": {"name": "rvq_mel"}}, c) == "rvq_mel"
    warned: list[str] = []
    assert expected_tokenizer({}, c, warned.append) == ""  # config/tokenizer.yaml's geometry is not 4 x 64
    assert warned and "does not fit this aligner" in warned[0]


def test_known_words_steer_a_chunk_class_unknown_ones_keep_the_head(aligner):
    from robogesture.dialogue.text_semantics import TextSemantics
    from robogesture.gestures.library import load_library

    lib = load_library()
    names = ["none", *lib.names[:4]]  # after_you, air_quotes, angry, apart
    ids = {n: i for i, n in enumerate(names) if i}
    steer = TextSteering(TextSemantics(lib, ids, 30.0, 30), "fused", ids, 0.8, 5)
    assert steer.add_event({"event": "end", "audio_utterance_id": "r"}) is None  # not a sentence: ignored
    for bad in (
        {"event": "start", "words": []},
        {"event": "start", "audio_utterance_id": "r", "words": "so angry"},
        {"event": "sentence", "audio_utterance_id": "r", "words": [["angry", "soon", 1.0]]},
    ):
        with pytest.raises((ValueError, TypeError)):
            steer.add_event(bad)
    words = [[w, T0 + 0.3 * i, T0 + 0.3 * i + 0.25] for i, w in enumerate("hmm hmm so angry hmm hmm".split())]
    # a reply spoken ahead of real time: its id carries its playout delay; the words key its base id
    utt, added = steer.add_event({"event": "start", "audio_utterance_id": "reply#1~ahead400", "words": words})
    assert utt == "reply#1" and [g.classes for g in added] == [("angry",)]
    out: list[ChunkOut] = []
    stream = AlignerStream(AlignerStage(aligner, 1, 5, runtime="torch"), out.append, SimClock(T0), steering=steer)
    codes = codes_of(aligner, 100)
    feed(stream, codes, "reply#1~ahead400~join0", T0)
    feed(stream, codes, "mic-1", T0 + 5.0)
    head = offline(aligner, codes)
    expected = [ids[c[0]] if (c := steer.text.chunk_classes("reply#1", T0 + k)) else 0 for k in range(2)]
    assert expected[0] == ids["angry"]  # the gesture starts 0.4 s before its keyword at 0.9 s
    steered = [o.features for o in out if o.utterance_id == "reply#1~ahead400~join0"]  # joined: still its words
    assert [f.class_id for f in steered] == expected and all(f.confidence >= 0.8 - 1e-6 for f in steered)
    assert [int(f.topk_ids[0]) for f in steered] == expected
    assert [o.features.class_id for o in out if o.utterance_id == "mic-1"] == [f.class_id for f in head]
    assert steer.stats == {"text_chunks": 2, "text_gesture_chunks": sum(1 for c in expected if c)}
    with pytest.raises(ValueError):
        TextSteering(steer.text, "audio", ids, 0.8, 5)


def test_the_setup_reads_the_checkpoint_and_says_what_it_runs_with(aligner, tmp_path):
    ckpt = tmp_path / "aligner"
    names = ["none", "a", "b", "c", "d"]
    save_aligner(ckpt, aligner, {"classes": {"names": names}, "tokenizer": "rvq_mel"})
    warned: list[str] = []
    setup = setup_aligner(AlignerParams(checkpoint=str(ckpt), threads=1, runtime="torch"), warned.append)
    c = aligner.cfg
    assert (setup.tokenizer, setup.labels, setup.labels_source) == ("rvq_mel", names, "checkpoint") and not warned
    assert setup.checkpoint == ckpt and setup.checkpoint_sha == file_sha256(ckpt / WEIGHTS)[:16]
    assert setup.steering is None and setup.lookahead_trained and setup.lookahead_warning() is None
    geometry = f"{c.num_codebooks} x {c.codebook_size} at 50 Hz"
    assert setup.summary().startswith(f"aligner: {ckpt} (sha256 {setup.checkpoint_sha}), tokenizer rvq_mel {geometry}")
    assert setup.summary().endswith("1 thread(s) on torch (set), semantics audio")
    info = setup.info()
    assert info["checkpoint"] == str(ckpt) and info["tokenizer_expected"] == "rvq_mel" and info["threads"] == 1
    assert info["lookahead_trained"] is True and info["labels_source"] == "checkpoint" and info["semantics"] == "audio"
    other = 0.0 if c.lookahead_s > 0 else 0.2
    off = setup_aligner(AlignerParams(checkpoint=str(ckpt), threads=1, runtime="torch", lookahead_s=other))
    assert not off.lookahead_trained and f"the aligner was trained with {c.lookahead_s:g}" in off.lookahead_warning()
    text = setup_aligner(AlignerParams(checkpoint=str(ckpt), threads=1, runtime="torch", semantics="fused"))
    assert text.steering is not None and text.steering.mode == "fused"
    with pytest.raises(ValueError, match="no aligner checkpoint"):
        setup_aligner(AlignerParams(checkpoint=str(tmp_path), threads=1))


def test_the_report_says_what_happened_since_the_last_one(aligner, tmp_path):
    ckpt = tmp_path / "aligner"
    save_aligner(ckpt, aligner, {"tokenizer": "rvq_mel"})
    setup = setup_aligner(AlignerParams(checkpoint=str(ckpt), threads=1, runtime="torch"))
    out: list[ChunkOut] = []
    clock = SimClock(T0 + 2.0)
    stream = AlignerStream(setup.stage, out.append, clock)
    report = AlignerDiagnostics(stream, setup)
    assert report.status()[:2] == (OK, "idle: waiting for /audio/tokens")
    feed(stream, codes_of(aligner, 60), "u", T0, skip={10}, eou_at=10**6)  # one frame lost, no end yet
    level, message, values = report.status()
    assert (level, message) == (WARN, "1 missing token frame(s) held since the last report")
    assert values["gap_frames"] == 1 and values["chunks_published"] == len(out) == 1 and values["utterance_id"] == "u"
    lag = (clock.t - out[0].waited_for) * 1e3  # published at T0 + 2 (the clock), for audio up to its end + lookahead
    assert values["audio_lag_ms_median"] == pytest.approx(lag) and lag == pytest.approx(
        1e3 - setup.stage.lookahead_s * 1e3
    )
    assert values["checkpoint"] == str(ckpt) and values["labels_source"] in ("gesture library", "ids")
    assert report.status()[:2] == (OK, "streaming u")
    text = report.reject("code_range", "codes outside [0, 64)", 61, "u")
    assert text == "seq 61 ('u'): code_range: codes outside [0, 64)"
    level, message, values = report.status()
    assert (level, message) == (ERROR, "1 AudioTokens ignored: tokenizer does not fit the aligner")
    assert values["rejected"] == 1 and values["rejected_by_reason"] == "code_range:1" and values["last_reject"] == text
    report.reject("out_of_order", "seq 3 after seq 59", 3, "u")
    report.reject("overlap", "starts before", 4, "u")
    assert report.status()[:2] == (WARN, "2 AudioTokens dropped since the last report")
    assert (
        report.processing_error(62, "u", RuntimeError("boom")) == "seq 62 ('u'): processing error: RuntimeError('boom')"
    )
    assert report.status()[:2] == (ERROR, "processing failed on AudioTokens (utterance restarted)")
    assert report.words_rejected(ValueError("no words")) == "/dialogue/speech words ignored: no words"
    level, _, values = report.status()
    assert (
        level == OK
        and values["words_rejected"] == 1
        and values["rejected_by_reason"] == "code_range:1,out_of_order:1,overlap:1"
    )
