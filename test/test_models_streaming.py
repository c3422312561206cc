"""Streaming inference stages: continuity across chunks, streaming == offline, checkpoints, diagnostics.

A tiny model is trained once per module (about 400 steps on a smooth sinusoidal synthetic task,
some seconds) so the continuity test judges a model that has learned to use its history.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from robogesture.models.aligner import Aligner
from robogesture.models.checkpoint import export_stages, load_gesture_model, save_gesture_model
from robogesture.models.config import Ablations, LossConfig, TrainConfig
from robogesture.models.dit import Generator
from robogesture.models.inference import AlignerStage, GeneratorStage, generate_clip
from robogesture.models.joints import JointSpace
from robogesture.models.model import GestureModel
from robogesture.models.synthetic import SyntheticGestureData, SyntheticTask, tiny_model_config
from robogesture.models.train import DataBundle, Trainer

pytestmark = pytest.mark.slow  # trains a small model first: ~1 min

torch.set_num_threads(1)
JOINTS = JointSpace.placeholder(4, 2)
FREQ = (0.37,)  # not commensurate with the 1-s chunk: a chunk never ends where it started
H = 60


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    cfg = tiny_model_config()
    data = SyntheticGestureData(
        cfg.aligner, JOINTS, utterances=48, seconds=6.0, batch_size=32, seed=0, frequencies=FREQ, semantic=False
    )
    mean, std = data.motion_statistics()
    train_cfg = TrainConfig(
        stage=2,
        max_steps=400,
        batch_size=32,
        lr=1e-2,
        warmup_steps=20,
        val_every=10**6,
        val_batches=0,
        ckpt_every=10**6,
        log_every=100,
        num_threads=1,
        freeze_aligner=True,
        losses=LossConfig(),
    )  # frozen aligner: only for speed
    trainer = Trainer(
        cfg,
        train_cfg,
        DataBundle(data, JOINTS, None, (mean, std, mean)),
        tmp_path_factory.mktemp("trained"),
        progress=False,
    )
    trainer.run()
    return cfg, trainer.model


@pytest.fixture(scope="module")
def utterance(trained):
    cfg, _ = trained
    return SyntheticTask(cfg.aligner, JOINTS, 0, FREQ, semantic=False).utterance(np.random.default_rng(99), 8.0)


def _stages(cfg, model, **inference):
    inf = dataclasses.replace(cfg.inference, **inference)
    return AlignerStage(model.aligner, num_threads=1), GeneratorStage(model.generator, JOINTS, inf)


def _join_ratio(positions: np.ndarray, last_history: np.ndarray, chunk: int, region: int) -> float:
    """Largest frame-to-frame step in the first ``region`` + 1 steps of every chunk (the joins), over
    the 95th percentile of the steps elsewhere inside the chunks."""
    steps = np.linalg.norm(np.diff(np.concatenate([last_history[None], positions]), axis=0), axis=1)
    join = np.zeros(len(steps), dtype=bool)
    for start in range(0, len(steps), chunk):
        join[start : start + region + 1] = True
    return float(steps[join].max() / np.percentile(steps[~join], 95))


def test_consecutive_chunks_join_without_jumps(trained, utterance):
    cfg, model = trained
    T = cfg.aligner.chunk_frames
    for blend in (0, cfg.inference.blend_frames):
        full = generate_clip(
            *_stages(cfg, model, guidance="history", history_scale=1.0, blend_frames=blend),
            utterance.codes,
            initial_pose=utterance.motion[:H],
        )
        # the same model without its history (history-free prediction): what a history-ignoring model does
        blind = generate_clip(
            *_stages(cfg, model, guidance="history", history_scale=0.0, blend_frames=blend),
            utterance.codes,
            initial_pose=utterance.motion[:H],
        )
        assert full.positions.shape == (8 * T, JOINTS.dim)
        r_full = _join_ratio(full.positions, utterance.motion[H - 1], T, blend)
        r_blind = _join_ratio(blind.positions, utterance.motion[H - 1], T, blend)
        bound = 3.5 if blend == 0 else 2.0
        assert r_full <= bound, f"blend {blend}: joins {r_full:.2f} x the in-chunk velocity"
        assert r_blind > bound, f"blend {blend}: a history-ignoring model passes ({r_blind:.2f})"
        # and the model really moves along the reference motion (not a still pose that joins trivially)
        gt = utterance.motion[H : H + len(full.positions)]
        assert np.mean((full.positions - gt) ** 2) < 0.3 * np.mean((gt - gt.mean(0)) ** 2)


@pytest.mark.parametrize("piece", [1, 7, 64])
def test_streaming_equals_offline(trained, utterance, piece):
    cfg, model = trained
    offline = generate_clip(*_stages(cfg, model), utterance.codes, initial_pose=utterance.motion[:H])
    a, g = _stages(cfg, model)
    a.reset()
    g.reset(utterance.motion[:H])
    out, chunks = [], []
    for start in range(0, len(utterance.codes), piece):
        for f in a.push(utterance.codes[start : start + piece]):
            chunks.append(f.chunk_index)
            out.append(g.step(f).positions)
    for f in a.flush():
        out.append(g.step(f).positions)
    assert chunks == list(range(len(chunks)))
    np.testing.assert_array_equal(np.concatenate(out), offline.positions)


def test_aligner_stage_cuts_windows_like_the_training_data(trained, utterance):
    cfg, model = trained
    task = SyntheticTask(cfg.aligner, JOINTS, 0, FREQ, semantic=False)
    windows = task.windows(utterance)
    a = AlignerStage(model.aligner, num_threads=1)
    feats = a.push(utterance.codes)
    assert len(feats) == len(windows)
    with torch.no_grad():
        for k in (0, 1, 2, 5):
            w = windows[k]
            ref = model.aligner(torch.as_tensor(w["codes"])[None], torch.as_tensor(w["code_pad"])[None])
            np.testing.assert_allclose(feats[k].deep, ref.deep[0].numpy(), rtol=1e-5, atol=1e-6)
            np.testing.assert_allclose(feats[k].beat, ref.beat[0].numpy(), rtol=1e-5, atol=1e-6)


def test_fractional_frame_rate_streams_like_offline():
    cfg = tiny_model_config(frame_rate=12.5)  # Mimi's rate: a chunk is 12.5 token frames
    torch.manual_seed(0)
    model = GestureModel(cfg.aligner, cfg.generator, JOINTS)
    codes = np.random.default_rng(0).integers(0, cfg.aligner.codebook_size, size=(63, cfg.aligner.num_codebooks))
    a, g = _stages(cfg, model)
    offline = generate_clip(a, g, codes, utterance_seed=3)
    assert len(offline.chunks) == 6  # 63 frames = 5.04 s: five full chunks and a padded last one
    assert offline.chunks[-1].end_of_utterance and offline.features[-1].end_of_utterance
    streamed = generate_clip(a, g, codes, piece=5, utterance_seed=3)
    np.testing.assert_array_equal(streamed.positions, offline.positions)
    assert all(np.isfinite(c.positions).all() for c in offline.chunks)


def test_generation_is_deterministic_for_a_seed(trained, utterance):
    cfg, model = trained
    one = generate_clip(*_stages(cfg, model, seed=5), utterance.codes)
    two = generate_clip(*_stages(cfg, model, seed=5), utterance.codes)
    other = generate_clip(*_stages(cfg, model, seed=6), utterance.codes)
    np.testing.assert_array_equal(one.positions, two.positions)
    assert not np.array_equal(one.positions, other.positions)


def test_each_utterance_draws_its_own_noise(trained, utterance):
    """seed_mode counter: the same stage run twice gives two different motions (v1 replayed one noise
    sequence for every utterance); an explicit utterance seed reproduces a run; fixed mode replays."""
    cfg, model = trained
    a, g = _stages(cfg, model, seed=5)
    first = generate_clip(a, g, utterance.codes)
    second = generate_clip(a, g, utterance.codes)
    assert not np.array_equal(first.positions, second.positions)
    again = generate_clip(*_stages(cfg, model, seed=5), utterance.codes, utterance_seed=g.utterance_seed - 1)
    np.testing.assert_array_equal(again.positions, first.positions)
    a, g = _stages(cfg, model, seed=5, seed_mode="fixed")
    np.testing.assert_array_equal(
        generate_clip(a, g, utterance.codes).positions, generate_clip(a, g, utterance.codes).positions
    )
    a, g = _stages(cfg, model, seed=5, seed_mode="entropy")
    assert not np.array_equal(
        generate_clip(a, g, utterance.codes).positions, generate_clip(a, g, utterance.codes).positions
    )


def test_checkpoints_round_trip(trained, utterance, tmp_path):
    cfg, model = trained
    a_dir, g_dir = export_stages(model, tmp_path, cfg.inference)
    a = AlignerStage.from_dir(a_dir, num_threads=1)
    g = GeneratorStage.from_dir(g_dir)
    assert g.joints == JOINTS and g.cfg == cfg.inference
    loaded = generate_clip(a, g, utterance.codes, initial_pose=utterance.motion[:H])
    direct = generate_clip(*_stages(cfg, model), utterance.codes, initial_pose=utterance.motion[:H])
    np.testing.assert_array_equal(loaded.positions, direct.positions)
    save_gesture_model(tmp_path / "both", model)
    again = load_gesture_model(tmp_path / "both")
    for k, v in model.state_dict().items():
        assert torch.equal(v, again.state_dict()[k]), k
    for d in (a_dir, g_dir):
        assert (d / "model.safetensors").stat().st_size < 50 * 2**20
        assert (d / "model.safetensors").stat().st_mode & 0o777 == 0o644
    with pytest.raises(ValueError, match="expected a 'aligner' checkpoint"):
        AlignerStage.from_dir(g_dir)


def test_conditioning_grad_norms(trained):
    cfg, model = trained
    data = SyntheticGestureData(
        cfg.aligner, JOINTS, utterances=4, seconds=5.0, batch_size=16, seed=3, frequencies=FREQ, semantic=False
    )
    batch = next(data(0))
    g = model.conditioning_grad_norms(batch, seed=1)
    assert g["G_hist"] > 0 and g["G_audio"] > 0
    assert g["ratio"] == pytest.approx(g["G_hist"] / g["G_audio"])
    assert g == model.conditioning_grad_norms(batch, seed=1)
    # the figures do not depend on the batch size (per-sample norms)
    half = model.conditioning_grad_norms(batch.select(slice(0, 8)), seed=1)
    assert 0.3 < half["G_hist"] / g["G_hist"] < 3.0
    only = GestureModel(cfg.aligner, cfg.generator.with_ablations(Ablations(only_dit=True)), JOINTS)
    for p in only.generator.modulation.parameters():
        torch.nn.init.normal_(p, std=0.05)
    with torch.no_grad():
        only.generator.out.weight.normal_(std=0.05)
    o = only.conditioning_grad_norms(batch)
    assert o["G_hist"] > 0 and math.isnan(o["G_audio"]) and math.isnan(o["ratio"])


def test_limits_are_reported_not_clamped(trained, utterance):
    cfg, model = trained
    tight = JointSpace.create(JOINTS.names, [-0.05] * 6, [0.05] * 6, JOINTS.hand)
    wide = GeneratorStage(model.generator, JOINTS, cfg.inference)
    narrow = GeneratorStage(model.generator, tight, cfg.inference)
    a = AlignerStage(model.aligner, num_threads=1)
    f = a.push(utterance.codes)[3]
    cw, cn = wide.step(f), narrow.step(f)
    np.testing.assert_array_equal(cw.positions, cn.positions)
    assert cw.limit_violations == 0
    assert cn.limit_violations == int(np.count_nonzero(np.abs(cn.positions) > 0.05)) > 0


def test_bad_input_gives_clear_errors_and_nan_never_leaks(trained, utterance):
    cfg, model = trained
    a, g = _stages(cfg, model)
    with pytest.raises(ValueError, match="shape"):
        a.push(np.zeros((3, 99), dtype=np.int64))
    with pytest.raises(ValueError, match="code values"):
        a.push(np.full((3, cfg.aligner.num_codebooks), 10**6))
    f = a.push(utterance.codes)[0]
    with pytest.raises(ValueError, match="deep"):
        g.step(dataclasses.replace(f, deep=f.deep[:10]))
    with pytest.raises(ValueError, match="NaN"):
        g.step(dataclasses.replace(f, shallow=np.full_like(f.shallow, np.nan)))
    with pytest.raises(ValueError, match="initial pose"):
        g.reset(np.zeros(3))
    broken = Generator(model.generator.cfg)
    broken.load_state_dict(model.generator.state_dict())
    with torch.no_grad():
        broken.out.bias.fill_(float("nan"))
    stage = GeneratorStage(broken, JOINTS, cfg.inference)
    stage.reset(utterance.motion[:H])
    chunk = stage.step(f)
    assert not chunk.valid and np.isfinite(chunk.positions).all()
    np.testing.assert_array_equal(chunk.positions, np.repeat(utterance.motion[H - 1 : H], 30, axis=0))


def test_aligner_stage_emits_semantic_outputs(trained, utterance):
    cfg, model = trained
    a = AlignerStage(model.aligner, num_threads=1, topk=3)
    f = a.push(utterance.codes)[2]
    assert f.topk_ids.shape == (3,) and f.topk_ids[0] == f.class_id
    assert f.probs.sum() == pytest.approx(1.0, abs=1e-5) and f.confidence == pytest.approx(f.probs.max())
    assert f.global_semantic.shape == (cfg.aligner.semantic_dim,)
    assert isinstance(Aligner(cfg.aligner), Aligner)


def test_oracle_class_override_and_class_probs_from_topk(trained, utterance):
    """AlignerStage.with_class: one-hot probabilities and top-k, and the global semantic vector
    recomputed from them (what the oracle diagnostic conditions on); class_probs rebuilds the class
    input from a message's top-k only."""
    cfg, model = trained
    a = AlignerStage(model.aligner, num_threads=1)
    f = a.push(utterance.codes)[2]
    C = cfg.aligner.num_outputs
    dense = f.class_probs(C)
    np.testing.assert_allclose(dense[f.topk_ids], f.topk_probs)
    assert np.count_nonzero(dense) <= len(f.topk_ids)
    o = a.with_class(f, 3)
    assert o.class_id == 3 and o.topk_ids[0] == 3 and o.topk_probs[0] == 1.0 and o.probs.argmax() == 3
    np.testing.assert_array_equal(o.class_probs(C), np.eye(C, dtype=np.float32)[3])
    with torch.no_grad():
        ref = model.aligner.global_semantic_of(torch.from_numpy(f.pooled)[None], torch.from_numpy(o.probs)[None])
    np.testing.assert_allclose(o.global_semantic, ref[0].numpy(), rtol=1e-6)
    assert not np.allclose(o.global_semantic, f.global_semantic)
    np.testing.assert_array_equal(o.deep, f.deep)  # the audio features are the head's own
    with pytest.raises(ValueError, match="class id"):
        a.with_class(f, C)
    bad = dataclasses.replace(f, topk_ids=np.array([C + 5], np.int32), topk_probs=np.array([1.0], np.float32))
    with pytest.raises(ValueError, match="malformed"):
        bad.class_probs(C)


def test_smoothing_removes_frame_jitter_and_keeps_the_motion(trained, utterance):
    """smooth_hz: a Gaussian low-pass over each chunk with the stage's past frames before it."""
    cfg, model = trained
    T, fps = cfg.aligner.chunk_frames, cfg.aligner.fps
    plain = generate_clip(*_stages(cfg, model), utterance.codes, initial_pose=utterance.motion[:H]).positions
    smooth = generate_clip(
        *_stages(cfg, model, smooth_hz=3.0, smooth_hz_hands=3.0), utterance.codes, initial_pose=utterance.motion[:H]
    ).positions

    def band(q: np.ndarray, lo: float, hi: float) -> float:
        spec = np.abs(np.fft.rfft(q - q.mean(0), axis=0)) ** 2
        f = np.fft.rfftfreq(len(q), 1 / fps)
        return float(spec[(f >= lo) & (f < hi)].sum())

    # jitter above 6 Hz: 3.9x less here (inside the chunks 4.4x; the joins, where a chunk starts
    # from frames already sent, keep more)
    assert band(smooth, 6, 15) < band(plain, 6, 15) / 3
    assert band(smooth, 0, 1) == pytest.approx(band(plain, 0, 1), rel=0.15)  # the gesture itself stays
    assert _join_ratio(smooth, utterance.motion[H - 1], T, cfg.inference.blend_frames) <= 2.0
    # a still pose stays exactly still; off (0 Hz) is the plain stage
    _, gen = _stages(cfg, model, smooth_hz=3.0, smooth_hz_hands=3.0)
    gen.reset(utterance.motion[:H])
    still = np.repeat(utterance.motion[H - 1 : H], T, axis=0)
    gen._history[:] = still[0]
    np.testing.assert_allclose(gen._smooth_chunk(still), still, atol=1e-6)
    # a steady movement (a linear ramp continuing the past frames) passes unchanged, up to the end
    ramp = utterance.motion[H - 1] + 0.01 * np.arange(1, H + T + 1)[:, None] * np.ones(JOINTS.dim)
    gen._history[:] = ramp[:H]
    np.testing.assert_allclose(gen._smooth_chunk(ramp[H:].astype(np.float32)), ramp[H:], atol=1e-5)
    assert _stages(cfg, model, smooth_hz=0.0)[1]._smooth is None
    with pytest.raises(ValueError, match="smooth_hz"):
        dataclasses.replace(cfg.inference, smooth_hz=-1.0)
