"""robogesture.generator_stream: the generator node's stream logic, ROS-free, on a simulated clock.

A small aligner + generator with random weights (the robot's 41 joints) run in the real stages;
features chunks are fed as the node gets them, and the motion compared with the stage run offline
(reset with the utterance's seed, stepped chunk by chunk).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from robogesture.audio.source_runner import SourceClock
from robogesture.diagnostics import ERROR, OK, WARN
from robogesture.dialogue.speech import SentenceStreamer, SpokenSentence
from robogesture.dialogue.style import GestureStyle
from robogesture.generator_stream import (
    FEATURE_ARRAYS,
    GeneratorDiagnostics,
    GeneratorStream,
    degrade_levels,
    setup_generator,
    stage_features,
)
from robogesture.models.aligner import Aligner
from robogesture.models.checkpoint import save_generator
from robogesture.models.config import InferenceConfig
from robogesture.models.degrade import Degrader
from robogesture.models.dit import Generator
from robogesture.models.inference import AlignerStage, GeneratorStage, utterance_seed_of
from robogesture.models.joints import JointSpace
from robogesture.models.synthetic import tiny_model_config
from robogesture.node_params import GeneratorParams
from robogesture.robot import RobotConfig
from robogesture.utterance import InputRejected

torch.set_num_threads(1)
T0 = 1_700_000_000.25


class SimClock:
    def __init__(self, t: float) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


@pytest.fixture(scope="module")
def model():
    robot = RobotConfig.load()
    tiny = tiny_model_config(41, 50.0, 64, 4)
    torch.manual_seed(0)
    aligner = Aligner(tiny.aligner).eval()
    gen = Generator(
        dataclasses.replace(tiny.generator, audio_dim=tiny.aligner.d_model, semantic_dim=tiny.aligner.semantic_dim)
    )
    g = torch.Generator().manual_seed(0)
    with torch.no_grad():
        for p in gen.parameters():
            p.copy_(torch.randn(p.shape, generator=g) * 0.06)
        gen.rest_pose.copy_(torch.tensor(np.array(robot.rest, np.float32)))
    codes = np.random.default_rng(0).integers(0, 64, (250, 4))
    feats = AlignerStage(aligner, 1, runtime="torch").push(codes)  # 5 chunks of features
    inference = InferenceConfig(steps=2, num_threads=1, guidance="history", runtime="torch")
    return {
        "robot": robot,
        "aligner": aligner,
        "gen": gen,
        "joints": JointSpace.from_robot(robot),
        "inference": inference,
        "feats": feats,
    }


def stage_of(model) -> GeneratorStage:
    return GeneratorStage(model["gen"], model["joints"], model["inference"])


def make(model, clock=None, delays=None, **kw) -> GeneratorStream:
    stage = stage_of(model)
    playout_delay = kw.pop("playout_delay", 0.0)
    return GeneratorStream(
        stage,
        model["robot"],
        Degrader(degrade_levels(stage, "steps,passes", 2, playout_delay)),
        clock or SimClock(T0),
        delays or (lambda stamp, uid="": playout_delay),
        playout_delay,
        **kw,
    )


def feature(model, k: int, end: bool = False):
    return dataclasses.replace(model["feats"][k % len(model["feats"])], chunk_index=k, end_of_utterance=end)


def step(stream, utt, k, stamp=None, end=False, feats=None, model=None):
    """One features message (``feats`` None with ``model`` None: the empty end marker)."""
    a = stream.arrive(utt, k)
    f = feats if feats is not None else (feature(model, k, end) if model is not None else None)
    return stream.step(a, f, T0 + k if stamp is None else stamp, end)


def offline(model, utt: str, ks, initial=None) -> list[np.ndarray]:
    stage = stage_of(model)
    stage.reset(initial, utterance_seed_of(utt))
    return [stage.step(feature(model, k)).positions for k in ks]


def test_features_messages_are_checked(model):
    f = model["feats"][0]
    T = len(f.beat)
    arrays = {n: (getattr(f, n).ravel(), getattr(f, n).shape) for n in FEATURE_ARRAYS}
    args = dict(
        T=T,
        chunk_seq=3,
        frames=T,
        arrays=arrays,
        beat=f.beat.ravel(),
        global_semantic=f.global_semantic,
        class_id=2,
        confidence=0.5,
        topk_ids=[2, 0],
        topk_probs=[0.5, 0.2],
        end_of_utterance=True,
    )
    out = stage_features(**args)
    assert out.chunk_index == 3 and out.end_of_utterance and out.class_id == 2
    np.testing.assert_array_equal(out.deep, f.deep)
    nan_beat = f.beat.ravel().copy()
    nan_beat[3] = np.nan
    for change, reason in (
        ({"frames": T - 1}, "frames"),
        ({"arrays": {**arrays, "deep": (f.deep.ravel()[:-1], f.deep.shape)}}, "shape"),
        ({"beat": f.beat.ravel()[:-2]}, "shape"),
        ({"beat": nan_beat}, "nonfinite"),
        ({"global_semantic": np.full_like(f.global_semantic, np.inf)}, "nonfinite"),
    ):
        with pytest.raises(InputRejected) as exc:
            stage_features(**{**args, **change})
        assert exc.value.reason == reason


def test_an_utterance_is_generated_as_offline_and_a_new_one_starts_from_rest(model):
    s = make(model)
    got = [step(s, "u", k, model=model, end=k == 2).positions for k in range(3)]
    for q, ref in zip(got, offline(model, "u", range(3)), strict=True):
        np.testing.assert_allclose(q, ref, rtol=1e-5, atol=1e-6)
    assert s.generating is None  # ended
    again = [step(s, "u", k, model=model).positions for k in range(2)]  # the same id after its end: new
    for q, ref in zip(again, offline(model, "u", range(2)), strict=True):
        np.testing.assert_allclose(q, ref, rtol=1e-5, atol=1e-6)
    other = step(s, "v", 0, model=model).positions  # another id: new (its own noise, the rest pose)
    np.testing.assert_allclose(other, offline(model, "v", [0])[0], rtol=1e-5, atol=1e-6)
    assert s.stats["utterances"] == 3 and s.stats["chunks_published"] == 6 and s.generating == "v"


def test_repeats_are_rejected_and_skipped_chunks_counted(model):
    s = make(model)
    step(s, "u", 0, model=model)
    step(s, "u", 1, model=model)
    with pytest.raises(InputRejected) as exc:
        step(s, "u", 1, model=model)  # a duplicate
    assert exc.value.reason == "out_of_order" and s.tracker.stats["duplicates"] == 1
    with pytest.raises(InputRejected):
        step(s, "u", 0, model=model)
    step(s, "u", 3, model=model)  # chunk 2 lost: generation goes on from the history it has
    assert s.stats["missing_chunks"] == 1 and s.stats["chunks_published"] == 3
    ref = stage_of(model)
    ref.reset(None, utterance_seed_of("u"))
    for k in (0, 1):
        ref.step(feature(model, k))
    ref.step(feature(model, 3))
    np.testing.assert_allclose(s.stage.history, ref.history, atol=1e-6)


def test_the_end_marker_ends_the_utterance_in_progress_and_a_marker_of_nothing_is_dropped(model):
    s = make(model)
    step(s, "u", 0, model=model)
    out = step(s, "u", 1)  # the aligner's empty end marker
    assert out is not None and out.positions is None and s.generating is None
    assert step(s, "u", 2) is None  # a second one names no utterance in progress: dropped
    assert step(s, "w", 0) is None  # nor does a marker of an utterance never started
    assert s.stats["markers_published"] == 1 and s.stats["utterances"] == 1


def test_a_stream_joining_mid_utterance_draws_the_noise_of_the_joined_name(model):
    s = make(model)
    q = step(s, "reply#3", 4, model=model).positions
    assert s.tracker.utterance_id == "reply#3~join4" and s.tracker.joins == 1
    assert s.stats["missing_chunks"] == 4  # chunks 0..3 were before this node started
    np.testing.assert_allclose(q, offline(model, "reply#3~join4", [4])[0], rtol=1e-5, atol=1e-6)


def test_reset_pose_last_holds_the_last_produced_pose(model):
    s = make(model, reset_pose="last")
    step(s, "u", 0, model=model, end=True)
    last = s.stage.history[-1].copy()
    q = step(s, "v", 0, model=model).positions
    np.testing.assert_allclose(q, offline(model, "v", [0], initial=last)[0], rtol=1e-5, atol=1e-6)


def test_the_reply_style_and_the_amplitude_scale_the_upper_body_about_rest(model):
    r = model["robot"]
    body = r.upper_body_indices
    s = make(model)
    s.styles.add("reply#1", GestureStyle("calm", 0.001))
    q = step(s, "reply#1", 2, model=model).positions  # joined mid-utterance: the joined id keeps its reply's style
    assert s.tracker.utterance_id == "reply#1~join2" and s.style_announced and s.stats["styled_utterances"] == 1
    assert np.abs(q[:, body] - r.rest[body]).max() < 0.01
    free = offline(model, "reply#1~join2", [2])[0]
    assert np.abs(free[:, body] - r.rest[body]).max() > 0.05  # the model does move
    hands = np.setdiff1d(np.arange(r.dim), body)
    np.testing.assert_allclose(q[:, hands], free[:, hands], atol=1e-6)  # hands unscaled
    s.amplitude = 0.0  # the run-time parameter: from the next chunk
    s.styles.add("reply#2", GestureStyle("chat", 1.0))
    q = step(s, "reply#2", 0, model=model).positions
    np.testing.assert_allclose(q[:, body], np.repeat(r.rest[None, body], len(q), 0), atol=1e-6)


def test_deadlines_use_the_utterances_playout_delay_and_degrade_when_short(model):
    clock = SimClock(T0)
    delay = {"d": 1.5}
    s = make(model, clock=clock, delays=lambda stamp, uid="": delay["d"], playout_delay=1.5, deadline_margin=0.25)
    assert [lv.steps for lv in s.degrader.levels] == [2, 2] and [lv.passes for lv in s.degrader.levels] == [2, 1]
    clock.t = T0 + 1.1  # chunk 0 (audio T0 .. T0 + 1) ready 1.1 s after its start
    step(s, "u", 0, stamp=T0, model=model)
    assert s.time_left_ms == pytest.approx(150.0, abs=1e-3) and s.degrader.level == 0
    delay["d"] = 3.0  # a new delay comes in: not within this utterance
    s.degrader.ms_per_unit = 1000.0  # this machine is slow now: a full chunk would take 5 s
    clock.t = T0 + 2.1
    step(s, "u", 1, stamp=T0 + 1, model=model)
    assert s.time_left_ms == pytest.approx(150.0, abs=1e-3) and s.degrader.level == 1  # one guidance pass
    assert s.utt_delay == 1.5
    step(s, "u", 2, stamp=T0 + 2, model=model, end=True)
    clock.t = T0 + 5.1
    step(s, "v", 0, stamp=T0 + 4, model=model)  # the next utterance plays with the new delay
    assert s.utt_delay == 3.0 and s.time_left_ms == pytest.approx(1650.0, abs=1e-3)
    off = make(model, playout_delay=0.0)  # no playout delay: no deadlines, full quality only
    step(off, "u", 0, model=model)
    assert off.time_left_ms is None and len(off.degrader.levels) == 1


def test_features_that_do_not_fit_the_network_are_rejected_and_an_abort_starts_afresh(model):
    s = make(model)
    f = feature(model, 0)
    bad = dataclasses.replace(f, deep=f.deep[:, :-1])  # one feature dimension short
    with pytest.raises(InputRejected) as exc:
        step(s, "u", 0, feats=bad)
    assert exc.value.reason == "shape" and s.stats["chunks_published"] == 0
    step(s, "u", 0, model=model)  # the utterance started with the rejected chunk (nothing accepted yet): in order
    assert s.stats["utterances"] == 1
    s.abort()  # a processing error: the state is unknown
    assert step(s, "u", 1, model=model) is not None and s.stats["utterances"] == 2


def test_the_setup_loads_the_checkpoint_and_warns_when_a_chunk_cannot_keep_time(model, tmp_path):
    ckpt = tmp_path / "generator"
    inference = dataclasses.replace(model["inference"], template_blend=0.5)
    save_generator(ckpt, model["gen"], model["joints"], inference, aligner_sha256="0123456789abcdef0123")
    p = GeneratorParams(checkpoint=str(ckpt), threads=1, runtime="torch", playout_delay=1.5)
    setup = setup_generator(p)
    assert setup.checkpoint == ckpt and setup.aligner_sha == "0123456789abcdef"
    inf = model["inference"]
    assert setup.checkpoint_guidance == {
        "guidance": inf.guidance,
        "history_scale": inf.history_scale,
        "audio_scale": inf.audio_scale,
    }
    chunk_s = setup.stage.model.cfg.chunk_frames / setup.robot.fps
    assert setup.budget_ms == pytest.approx((1.5 - chunk_s - 0.25) * 1e3)
    assert [f"{lv.steps}x{lv.passes}" for lv in setup.degrader.levels] == ["2x2", "2x1"]
    assert setup.budget_warning(p) is None  # threads set: nothing measured
    assert setup.summary(p).startswith(
        f"generator: {ckpt}, 41 joints, chunk {setup.stage.model.cfg.chunk_frames} frames"
    )
    assert setup.summary(p).endswith("1 thread(s) on torch (set), reset to rest")
    setup.threads_measured_ms = {1: 400.0, 2: 180.0}  # as threads 0 would measure: 180 x 1.25 fits 250 ms
    assert setup.budget_warning(p) is None
    setup.threads_measured_ms = {1: 400.0, 2: 300.0}
    assert setup.budget_warning(p) == (
        f"a full-quality chunk takes 300 ms here, over the {setup.budget_ms:.0f} ms a chunk has after its audio "
        f"(playout_delay 1.5 s - {chunk_s:g} s chunk - margin 0.25 s) with a 1.25 safety factor: chunks will be "
        "degraded (2 steps x 1 pass(es) at worst)"
    )
    assert setup.budget_warning(dataclasses.replace(p, playout_delay=0.0)) is None  # no deadlines
    assert setup.stage.cfg.template_blend == 0.5  # unset (-1): the checkpoint's
    off = setup_generator(dataclasses.replace(p, template_blend=0.0))
    assert off.stage.cfg.template_blend == 0.0 and GeneratorParams().inference_overrides().keys() == {"num_threads"}
    with pytest.raises(ValueError, match="no generator checkpoint"):
        setup_generator(GeneratorParams(checkpoint=str(tmp_path)))


def test_the_report_says_what_happened_since_the_last_one(model, tmp_path):
    ckpt = tmp_path / "generator"
    save_generator(ckpt, model["gen"], model["joints"], model["inference"])
    setup = setup_generator(GeneratorParams(checkpoint=str(ckpt), threads=1, runtime="torch"))
    s = GeneratorStream(setup.stage, setup.robot, setup.degrader, SimClock(T0), lambda stamp, uid="": 1.5, 1.5)
    report = GeneratorDiagnostics(s, setup)
    assert report.status(0, 0, 0)[:2] == (OK, "idle: no /gesture/features publisher matched yet")
    assert report.status(0, 1, 1)[:2] == (OK, "idle: waiting for /gesture/features")
    step(s, "u", 0, model=model)
    report.audio_lag_ms.add(12.0)
    level, message, values = report.status(3, 1, 2)
    assert (level, message) == (OK, "generating u")
    assert values["chunks_published"] == 1 and values["generation_ms_n"] == 1 and values["audio_lag_ms_median"] == 12.0
    assert (values["parameter_changes"], values["features_publishers"], values["motion_subscribers"]) == (3, 1, 2)
    assert (
        values["checkpoint"] == str(ckpt)
        and values["aligner_sha256_expected"] == ""
        and values["threads_choice"] == "set"
    )
    assert values["chunk_budget_ms"] == round(setup.budget_ms, 1) and values["degrade_levels"] == "2x2,2x1"
    text = report.reject("shape", "deep: 3 values for shape [2, 2]", 1, "u")
    assert text == "chunk_seq 1 ('u'): shape: deep: 3 values for shape [2, 2]"
    level, message, values = report.status(3, 1, 2)
    assert (level, message) == (WARN, "1 AlignerFeatures ignored since the last report")
    assert values["rejected"] == 1 and values["rejected_by_reason"] == "shape:1" and values["last_reject"] == text
    s.stats["generation_errors"] += 1  # (the node counts a message it failed on)
    assert report.status(3, 1, 2)[:2] == (ERROR, "generation failed or produced NaN/Inf since the last report")
    assert report.style_rejected("x" * 100, ValueError("no tag")) == f"style {'x' * 80!r}: no tag"
    level, _, values = report.status(3, 1, 2)
    assert level == OK and values["styles_rejected"] == 1 and values["last_reject"].endswith(": no tag")


# ---------------------------------------------------------------------------------------------- known audio
class SpeakerClock(SourceClock):
    """The speaker's simulated clock: waiting advances it; nothing else does (compute takes no time)."""

    def __init__(self, t: float) -> None:
        super().__init__()
        self.t = t

    def now(self) -> float:
        return self.t

    def monotonic(self) -> float:
        return self.t - T0

    def wait(self, stop, seconds: float) -> bool:
        self.t += seconds
        return stop.is_set()


class KnownReply:
    """A reply's sentences, all synthesized already (what SentenceStreamer hands out)."""

    WAITING = SentenceStreamer.WAITING

    def __init__(self, seconds: list[float], sr: int = 16000) -> None:
        self.sentences = [f"sentence {i}" for i in range(len(seconds))]
        t = [np.arange(int(s * sr)) / sr for s in seconds]
        self._items = [
            SpokenSentence(
                i,
                self.sentences[i],
                (0.3 * np.sin(2 * np.pi * (180 + 40 * i) * x) * (1.2 + np.sin(7 * x))).astype(np.float32),
                sr,
                0.0,
                0.0,
                i == len(seconds) - 1,
            )
            for i, x in enumerate(t)
        ]
        self.errors: list[str] = []

    def get(self, timeout: float = 0.1):
        return self._items.pop(0) if self._items else None

    def close(self) -> None:
        pass


def speak_through_the_chain(model, ahead_delay: float, seconds: list[float]):
    """A reply spoken by the speaker stream on a simulated clock, its blocks through the real
    tokenizer, aligner and generator streams as they come: (sim time each motion chunk was made,
    its stamp, its utterance id), the first block's stamp, and the delay every party resolves."""
    from robogesture.aligner_stream import AlignerStream
    from robogesture.audio.frontend import AudioFrontEnd
    from robogesture.audio.tokenizer import make_tokenizer
    from robogesture.dialogue.speaker_stream import ReplySpeaker
    from robogesture.playout import PlayoutDelays
    from robogesture.tokenizer_stream import TokenizerStream

    clock = SpeakerClock(T0)
    delays = PlayoutDelays(1.5)  # the live path's delay
    made: list[tuple[float, float, str]] = []
    gen = GeneratorStream(
        stage_of(model),
        model["robot"],
        Degrader(degrade_levels(stage_of(model), "off", 2, 1.5)),
        clock.now,
        delays.for_utterance,
        1.5,
    )

    def to_generator(out) -> None:
        a = gen.arrive(out.utterance_id, out.chunk_seq)
        if gen.step(a, out.features, out.stamp, out.end_of_utterance) is not None and out.features is not None:
            made.append((clock.t, out.stamp, out.utterance_id))

    aligner = AlignerStream(AlignerStage(model["aligner"], 1, runtime="torch"), to_generator, clock.now)
    cb = model["aligner"].cfg

    def to_aligner(tf, wall) -> None:
        if len(tf.codes) or tf.frame.end_of_utterance:
            codes = np.asarray(tf.codes)[:, : cb.num_codebooks] % cb.codebook_size
            aligner.push(tf.frame.utterance_id, tf.codes_seq, tf.codes_stamp, codes, tf.frame.end_of_utterance)

    tok = TokenizerStream(AudioFrontEnd(make_tokenizer({"backend": "rvq_mel"}), {}), "topic", to_aligner, clock.now)
    blocks = []

    def publish(b) -> None:
        blocks.append(b)
        tok.process(b, clock.t)

    speaker = ReplySpeaker(
        publish,
        lambda e: None,
        clock,
        delays.for_utterance,
        engine="espeak",
        ahead_delay=ahead_delay,
        sentences=lambda *a, **k: KnownReply(seconds),
    )
    speaker.speak({"reply_id": "reply#1", "text": "known"}, 0.0, clock.t)
    uid = blocks[0].utterance_id
    return made, blocks[0].t0, delays.for_utterance(blocks[0].t0, uid), uid


def test_a_known_reply_is_generated_in_full_before_its_first_frame_plays(model):
    """Ahead of real time (#17 item 1): on a simulated clock (compute takes no time) the whole reply
    (two sentences, 1.2 s and 2.2 s; ahead, the first one is followed by the 0.9 s pause that
    completes the first chunk's 2.1 s: 4.3 s, 5 chunks) is tokenized, aligned and generated at its
    first audio time, before its first frame plays (its own 0.4 s delay later); at real-time pace
    (3.35 s: 4 chunks) the last chunk waits for its audio, seconds later, and plays with the live
    delay."""
    made, t0, delay, uid = speak_through_the_chain(model, 0.4, [1.2, 2.2])
    assert uid == "reply#1~ahead400" and delay == pytest.approx(0.4)
    assert len(made) == 5 and [m[2] for m in made] == [uid] * 5
    np.testing.assert_allclose([m[1] for m in made], t0 + np.arange(5) * 1.0, atol=1e-6)
    assert max(m[0] for m in made) <= t0 + 1e-6 < t0 + delay  # all made before frame 0 plays

    made, t0, delay, uid = speak_through_the_chain(model, 0.0, [1.2, 2.2])
    assert uid == "reply#1" and delay == pytest.approx(1.5)
    assert len(made) == 4 and max(m[0] for m in made) >= t0 + 3.0  # the last chunk waited for its audio
