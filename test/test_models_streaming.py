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
        log=lambda m: None,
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
    offline = generate_clip(a, g, codes)
    assert len(offline.chunks) == 6  # 63 frames = 5.04 s: five full chunks and a padded last one
    assert offline.chunks[-1].end_of_utterance and offline.features[-1].end_of_utterance
    streamed = generate_clip(a, g, codes, piece=5)
    np.testing.assert_array_equal(streamed.positions, offline.positions)
    assert all(np.isfinite(c.positions).all() for c in offline.chunks)


def test_generation_is_deterministic_for_a_seed(trained, utterance):
    cfg, model = trained
    one = generate_clip(*_stages(cfg, model, seed=5), utterance.codes)
    two = generate_clip(*_stages(cfg, model, seed=5), utterance.codes)
    other = generate_clip(*_stages(cfg, model, seed=6), utterance.codes)
    np.testing.assert_array_equal(one.positions, two.positions)
    assert not np.array_equal(one.positions, other.positions)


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
