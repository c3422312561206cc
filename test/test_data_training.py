"""The corpus training adapter (robogesture.data.training:gesture_data) on tiny corpora made here.

The corpora are written with the pipeline's own CorpusWriter: audio = quiet noise + noise bursts at
known times (real onsets), motion = the robot's rest pose + slow sway + strokes (known speed
peaks), semantic intervals with per-frame labels. Codes come from the shipped tokenizer.
"""

from __future__ import annotations

import dataclasses
import json
import types
from pathlib import Path

import numpy as np
import pytest
import torch

from robogesture.audio.tokenizer import make_tokenizer
from robogesture.data.blending import chunk_labels
from robogesture.data.corpus import CorpusWriter, Sample, audio_to_int16
from robogesture.data.training import gesture_data
from robogesture.models.aligner import Aligner, chunk_code_window
from robogesture.models.config import TrainConfig, load_model_config
from robogesture.models.inference import AlignerStage
from robogesture.models.train import train
from robogesture.robot import RobotConfig

torch.set_num_threads(1)
pytestmark = pytest.mark.timeout(300)

SR, FPS, CHUNK = 16000, 30, 30
CLASS_NAMES = ["none", "wave", "point", "thumbs_up", "shrug", "clap"]
# train seconds are equal for both corpora (24 windows each) so the mixture counts are exactly 1:3
SEM_UTTERANCES = [
    (3, "train"),
    (4, "train"),
    (5, "train"),
    (4, "train"),
    (3, "train"),
    (5, "train"),
    (4, "val"),
    (3, "val"),
]
BEAT_UTTERANCES = [(4, "train")] * 6 + [(3, "val")]


def _utterance(rng: np.random.Generator, robot: RobotConfig, seconds: int, semantic: bool):
    n, ns = seconds * FPS, seconds * SR
    t = np.arange(n) / FPS
    D = robot.dim
    motion = robot.rest + 0.05 * np.sin(2 * np.pi * 0.3 * t[:, None] + rng.uniform(0, 6.3, D))
    strokes = np.sort(rng.uniform(0.3, seconds - 0.3, size=2 * seconds))
    for s in strokes:  # a smooth stroke: a sigmoid step in a random direction (speed peak at s)
        motion += rng.normal(0, 0.08, D) * (1.0 / (1.0 + np.exp(-(t[:, None] - s) / 0.05)))
    motion = robot.clip(motion).astype(np.float32)
    audio = rng.normal(0, 0.002, ns)
    clicks = np.sort(rng.choice(np.arange(8, seconds * 10 - 2), size=2 * seconds, replace=False) / 10.0)
    clicks = clicks[np.concatenate([[True], np.diff(clicks) > 0.25])]
    for c in clicks:  # 30 ms decaying noise bursts
        i = int(c * SR)
        m = min(480, ns - i)
        audio[i : i + m] += 0.5 * rng.normal(0, 1, m) * np.exp(-np.arange(m) / 120.0)
    labels = np.zeros(n, np.int16)
    intervals = []
    if semantic:
        length = int(rng.integers(20, 45))
        start = int(rng.integers(5, n - length - 5))
        cid = int(rng.integers(1, len(CLASS_NAMES)))
        labels[start : start + length] = cid
        kw = (start + 12) / FPS  # the trigger word 0.4 s after the gesture onset, 0.3 s long
        intervals.append(
            {
                "class": CLASS_NAMES[cid],
                "class_id": cid,
                "start_frame": start,
                "end_frame": start + length,
                "keyword_start": kw,
                "keyword_end": kw + 0.3,
            }
        )
    return audio_to_int16(audio), motion, labels, intervals, clicks


def write_corpus(root: Path, kind: str, layout, seed: int, robot: RobotConfig, joint_perm=None) -> dict:
    """A corpus in the on-disk format; returns the per-utterance truth (motion in config order, labels, clicks).

    ``joint_perm``: store the joints in this order (``joint_names`` says so) instead of config order.
    """
    perm = np.arange(robot.dim) if joint_perm is None else np.asarray(joint_perm)
    meta = {
        "kind": kind,
        "seed": seed,
        "fps": FPS,
        "chunk": CHUNK,
        "sample_rate": SR,
        "joint_names": [robot.joint_names[i] for i in perm],
        "classes": {"names": CLASS_NAMES, "num_classes": len(CLASS_NAMES) - 1},
    }
    writer = CorpusWriter(root, meta, shard_size=5)
    rng = np.random.default_rng(seed)
    truth = {}
    for i, (seconds, split) in enumerate(layout):
        audio, motion, labels, intervals, clicks = _utterance(rng, robot, seconds, kind == "semantic")
        uid = f"{kind[:3]}{seed:03d}-{i:07d}"
        entry = {
            "index": i,
            "kind": kind,
            "split": split,
            "duration": float(seconds),
            "semantic": intervals,
            "chunk_labels": chunk_labels(labels, CHUNK),
            "beat_events": clicks.tolist(),
        }
        writer.add(Sample(uid, audio, np.ascontiguousarray(motion[:, perm]), labels, entry))
        truth[uid] = {
            "motion": motion,
            "labels": labels.astype(np.int64),
            "clicks": clicks,
            "audio": audio.astype(np.float32) / 32767.0,
            "split": split,
            "intervals": intervals,
        }
    writer.close()
    return truth


@pytest.fixture(scope="module")
def robot():
    return RobotConfig.load()


@pytest.fixture(scope="module")
def model_cfg(repo_root):
    return load_model_config(repo_root / "config" / "model.yaml", root=repo_root, require_tokenizer=True)


@pytest.fixture(scope="module")
def corpora(tmp_path_factory, robot):
    root = tmp_path_factory.mktemp("corpora")
    sem = write_corpus(root / "semantic", "semantic", SEM_UTTERANCES, 3, robot)
    beat = write_corpus(root / "beat", "beat", BEAT_UTTERANCES, 4, robot)
    return {"root": root, "semantic": sem, "beat": beat, "cache": root / "cache"}


def _options(made, **kw) -> dict:
    opts = {
        "corpora": {"semantic": str(made["root"] / "semantic"), "beat": str(made["root"] / "beat")},
        "cache_dir": str(made["cache"]),
        "progress": False,
    }
    opts.update(kw)
    return opts


def _tcfg(stage: int = 1, seed: int = 0, **kw) -> TrainConfig:
    sources = {"semantic": 1.0} if stage == 1 else {"semantic": 1.0, "beat": 3.0}
    return TrainConfig(stage=stage, seed=seed, batch_size=4, sources=sources, **kw)


@pytest.fixture(scope="module")
def bundle1(corpora, model_cfg):
    return gesture_data(_options(corpora), model_cfg, _tcfg(1))


@pytest.fixture(scope="module")
def bundle2(corpora, model_cfg, bundle1):
    return gesture_data(_options(corpora), model_cfg, _tcfg(2))


def _source(bundle, name: str, split: str = "train"):
    mixture = bundle.train if split == "train" else bundle.val
    return mixture.sources[name]


def test_batches_fit_the_contract(bundle1, model_cfg, corpora):
    batches = list(bundle1.train(0))
    assert len(batches) == len(bundle1.train) == 24 // 4
    for b in batches:
        b.validate(model_cfg.aligner, 41)
        assert b.size == 4 and b.codes.dtype == torch.int64 and b.motion.dtype == torch.float32
        assert b.history_valid is None and b.code_pad.dtype == torch.bool and b.source_names == ("semantic",)
        assert tuple(b.codes.shape) == (4, model_cfg.aligner.window_frames, model_cfg.aligner.num_codebooks)
    val = list(bundle1.val(0))
    assert sum(b.size for b in val) == 7  # 4 s + 3 s of val utterances, every window once
    assert bundle1.info["sources"]["semantic"]["cache_status"] in ("built", "cached")
    mean, std, rest = bundle1.normalization
    assert mean.shape == std.shape == rest.shape == (41,)


class _Recorder(AlignerStage):
    """The streaming stage's windows, not its features."""

    def process_window(self, codes, code_pad=None, chunk_index=0, resample=None):
        return types.SimpleNamespace(
            chunk_index=chunk_index, codes=codes.copy(), pad=code_pad.copy(), resample=resample
        )


def _streamed_windows(stage: AlignerStage, corpora):
    """(utterance id, truth, whole-utterance codes, the stage's windows) of every training utterance,
    its codes streamed in pieces of 7 code frames."""
    tok = make_tokenizer()
    for uid, truth in corpora["semantic"].items():
        if truth["split"] != "train":
            continue
        whole = tok.encode(truth["audio"], pad_end=True)
        stage.reset()
        windows = [w for start in range(0, len(whole), 7) for w in stage.push(whole[start : start + 7])]
        windows += stage.flush()
        assert [w.chunk_index for w in windows] == list(range(len(truth["labels"]) // CHUNK))
        yield uid, truth, whole, windows


def test_code_windows_equal_the_streaming_stage(bundle1, model_cfg, corpora):
    """Codes of the whole utterance (tokenized once) cut exactly as AlignerStage cuts them."""
    cfg = dataclasses.replace(model_cfg.aligner, d_model=16, num_heads=2, num_layers=2, semantic_dim=4)
    src = _source(bundle1, "semantic")
    L, H = model_cfg.aligner.window_frames, model_cfg.aligner.history_frames
    checked = 0
    for uid, truth, _, windows in _streamed_windows(_Recorder(Aligner(cfg), num_threads=1), corpora):
        for w in windows:
            k = w.chunk_index
            a = src.arrays(np.array([src.window_index(uid, k)]))
            assert np.array_equal(a["codes"][0], w.codes) and np.array_equal(a["code_pad"][0], w.pad)
            # padding = exactly the code frames before the utterance start
            expected_pad = max(0, L - (k + 1) * int(model_cfg.aligner.frame_rate))
            assert int(a["code_pad"][0].sum()) == expected_pad and not a["code_pad"][0][expected_pad:].any()
            # the motion window: history padded with the first frame, then the chunk
            m = truth["motion"]
            want = np.concatenate(
                [np.repeat(m[:1], max(0, H - k * CHUNK), 0), m[max(0, k * CHUNK - H) : (k + 1) * CHUNK]]
            )
            assert np.array_equal(a["motion"][0], want)
            checked += 1
    assert checked == 24


def test_code_windows_with_a_trained_lookahead_equal_the_streaming_stage(model_cfg, corpora):
    """aligner.lookahead_s = 0.5: training windows end 0.5 s after the chunk, as the stage's windows do."""
    la = dataclasses.replace(model_cfg.aligner, lookahead_s=0.5, d_model=16, num_heads=2, num_layers=2, semantic_dim=4)
    src = _source(gesture_data(_options(corpora), dataclasses.replace(model_cfg, aligner=la), _tcfg(1)), "semantic")
    stage = _Recorder(Aligner(la), num_threads=1)  # lookahead: the model's
    assert stage.lookahead_s == 0.5 and stage.shift == 0
    L, fr = la.window_frames, int(la.frame_rate)
    checked = 0
    for uid, _, whole, windows in _streamed_windows(stage, corpora):
        for w in windows:
            assert w.resample is None  # the model's own matrix: the one it was trained with
            a = src.arrays(np.array([src.window_index(uid, w.chunk_index)]))
            assert np.array_equal(a["codes"][0], w.codes) and np.array_equal(a["code_pad"][0], w.pad)
            # the window: code frames [end - L, end), end = the chunk's end + 0.5 s; outside the utterance: padding
            end = (w.chunk_index + 1) * fr + fr // 2
            idx = np.arange(end - L, end)
            inside = (idx >= 0) & (idx < len(whole))
            assert np.array_equal(~a["code_pad"][0], inside)
            assert np.array_equal(a["codes"][0][inside], whole[idx[inside]])
            checked += 1
    assert checked == 24


def test_beat_target_in_unit_range_speed_and_onsets(bundle1, corpora):
    src = _source(bundle1, "semantic")
    for uid, truth in corpora["semantic"].items():
        if truth["split"] != "train":
            continue
        n_chunks = len(truth["labels"]) // CHUNK
        a = src.arrays(np.array([src.window_index(uid, k) for k in range(n_chunks)]))
        beat = a["beat"].reshape(-1, 2)
        assert beat.dtype == np.float32 and beat.min() >= 0.0 and beat.max() <= 1.0
        assert beat[:, 0].max() == 1.0 and beat[:, 1].max() == 1.0  # robust scaling saturates the top 5 %
        # speed channel follows the motion's own joint speed (computed here with backward differences)
        m = truth["motion"].astype(np.float64)
        speed = np.r_[0.0, np.linalg.norm(np.diff(m, axis=0), axis=1)]
        assert np.corrcoef(beat[1:, 0], speed[1:])[0, 1] > 0.9
        # onset channel peaks at the noise bursts and stays low away from them
        click_frames = np.rint(truth["clicks"] * FPS).astype(int)
        for f in click_frames:
            assert beat[max(f - 1, 0) : f + 2, 1].max() > 0.9
        near = np.zeros(len(beat), bool)
        for f in click_frames:
            near[max(f - 3, 0) : f + 4] = True
        assert np.median(beat[~near, 1]) < 0.3 and np.mean(beat[~near, 1] < 0.5) > 0.9


def test_labels_follow_the_intervals(bundle1, corpora):
    src = _source(bundle1, "semantic")
    seen_classes = set()
    for uid, truth in corpora["semantic"].items():
        if truth["split"] != "train":
            continue
        lab = truth["labels"]
        for k in range(len(lab) // CHUNK):
            a = src.arrays(np.array([src.window_index(uid, k)]))
            seg = lab[k * CHUNK : (k + 1) * CHUNK]
            assert np.array_equal(a["frame_class"][0], seg)
            assert np.array_equal(a["semantic_mask"][0], seg > 0)
            nz = seg[seg > 0]
            majority = int(np.bincount(nz).argmax()) if nz.size and np.bincount(nz).max() >= CHUNK // 3 else 0
            assert int(a["label"][0]) == majority
            seen_classes.add(majority)
    assert len(seen_classes - {0}) >= 2  # the check saw real labels, not only "none"


def test_keyword_targets_mark_the_trigger_word_code_frames(bundle1, corpora, model_cfg):
    src = _source(bundle1, "semantic")
    fr = model_cfg.aligner.frame_rate
    marked = 0
    for uid, truth in corpora["semantic"].items():
        if truth["split"] != "train":
            continue
        (g,) = truth["intervals"]
        for k in range(len(truth["labels"]) // CHUNK):
            a = src.arrays(np.array([src.window_index(uid, k)]))
            i0, _, _ = chunk_code_window(model_cfg.aligner, k)
            frame = i0 + np.arange(model_cfg.aligner.window_frames)  # utterance code frame of each column
            t0, t1 = frame / fr, (frame + 1) / fr
            inside = (t1 > g["keyword_start"]) & (t0 < g["keyword_end"])
            kw = a["keyword"][0]
            assert np.all(kw[frame < 0] == -1)  # padding before the utterance start is ignored
            assert np.all(kw[inside & (frame >= 0)] == g["class_id"]) and np.all(kw[~inside & (frame >= 0)] <= 0)
            marked += int(inside.sum())
    assert marked > 0


def test_deterministic_for_a_seed(corpora, model_cfg, bundle1):
    again = gesture_data(_options(corpora), model_cfg, _tcfg(1))
    assert again.info["sources"]["semantic"]["cache_status"] == "cached"
    for epoch in (0, 1):
        for a, b in zip(bundle1.train(epoch), again.train(epoch), strict=True):
            assert torch.equal(a.codes, b.codes) and torch.equal(a.motion, b.motion) and torch.equal(a.beat, b.beat)
    first = [b.motion for b in bundle1.train(0)]
    other_epoch = [b.motion for b in bundle1.train(1)]
    other_seed = [b.motion for b in gesture_data(_options(corpora), model_cfg, _tcfg(1, seed=5)).train(0)]
    assert not all(torch.equal(x, y) for x, y in zip(first, other_epoch))
    assert not all(torch.equal(x, y) for x, y in zip(first, other_seed))
    # validation: the same batches in the same order at every call
    v1, v2 = list(bundle1.val(0)), list(bundle1.val(0))
    assert all(torch.equal(x.codes, y.codes) and torch.equal(x.motion, y.motion) for x, y in zip(v1, v2, strict=True))


def test_stage2_mixture_upsamples_beat_3x(bundle2, model_cfg, corpora):
    counts = {0: 0, 1: 0}
    samples = {0: 0, 1: 0}
    for b in bundle2.train(0):
        b.validate(model_cfg.aligner, 41)
        s = b.source.unique()
        assert len(s) == 1  # a batch comes from one corpus
        counts[int(s)] += 1
        samples[int(s)] += b.size
    names = bundle2.train.sources["semantic"].source_names
    assert names == ("semantic", "beat")
    assert counts == {0: 6, 1: 18} and samples[1] == 3 * samples[0]
    # beat windows carry no semantic label; the normalisation weights the beat corpus 3x
    assert all(int(b.label.max()) == 0 for b in bundle2.train(0) if int(b.source[0]) == 1)
    mean, std, rest = bundle2.normalization
    sem = np.concatenate([t["motion"] for t in corpora["semantic"].values() if t["split"] == "train"]).astype(
        np.float64
    )
    beat = np.concatenate([t["motion"] for t in corpora["beat"].values() if t["split"] == "train"]).astype(np.float64)
    both = np.concatenate([sem, beat, beat, beat])
    np.testing.assert_allclose(mean, both.mean(0), atol=1e-5)
    np.testing.assert_allclose(std, np.maximum(both.std(0), 0.02), rtol=1e-4, atol=1e-6)
    assert std.min() >= 0.02 and np.array_equal(rest, RobotConfig.load().rest.astype(np.float32))
    # validation covers both corpora's val splits, every window once
    val_sources = [int(b.source[0]) for b in bundle2.val(0)]
    assert set(val_sources) == {0, 1} and sum(b.size for b in bundle2.val(0)) == 7 + 3


def test_stale_cache_is_rebuilt(tmp_path, model_cfg, robot):
    write_corpus(tmp_path / "semantic", "semantic", SEM_UTTERANCES[:3], 21, robot)
    opts = {
        "corpora": {"semantic": str(tmp_path / "semantic")},
        "cache_dir": str(tmp_path / "cache"),
        "progress": False,
        "split_val": None,
    }
    a = gesture_data(opts, model_cfg, _tcfg(1))
    assert a.info["sources"]["semantic"]["cache_status"] == "built" and a.val is None
    assert gesture_data(opts, model_cfg, _tcfg(1)).info["sources"]["semantic"]["cache_status"] == "cached"
    write_corpus(tmp_path / "semantic", "semantic", SEM_UTTERANCES[:3], 22, robot)  # re-synthesized
    b = gesture_data(opts, model_cfg, _tcfg(1))
    assert b.info["sources"]["semantic"]["cache_status"] == "rebuilt"
    src = b.train.sources["semantic"]
    tok = make_tokenizer()
    e = src.entries[0]
    audio = np.asarray(src.codes[: src.n_codes[0]])
    from robogesture.data.corpus import Corpus

    whole = tok.encode(Corpus(tmp_path / "semantic").audio(e), pad_end=True)
    assert np.array_equal(audio, whole)


def test_an_interrupted_cache_build_resumes_where_it_stopped(tmp_path, model_cfg, robot, monkeypatch):
    from robogesture.data import target_cache as tr
    from robogesture.data.corpus import Corpus

    write_corpus(tmp_path / "semantic", "semantic", SEM_UTTERANCES, 23, robot)
    corpus = Corpus(tmp_path / "semantic")
    tok_cfg, beat_cfg = (
        {"backend": "rvq_mel", "rvq_mel": {"model_dir": "models/tokenizer_rvq"}},
        {"speed_floor": 0.1, "onset_floor": 0.05, "percentile": 95.0},
    )
    clean, _, _ = tr.load_targets(corpus, tok_cfg, tmp_path / "clean", beat_cfg, progress=False)
    monkeypatch.setattr(tr, "PARTIAL_EVERY", 3)
    real, calls = make_tokenizer(tok_cfg), []

    class Dies:  # the build is killed while encoding the 6th utterance
        name, sample_rate, num_codebooks, codebook_size = (
            real.name,
            real.sample_rate,
            real.num_codebooks,
            real.codebook_size,
        )

        def encode(self, x, pad_end=True):
            calls.append(1)
            if len(calls) == 6:
                raise KeyboardInterrupt
            return real.encode(x, pad_end=pad_end)

    with pytest.raises(KeyboardInterrupt):
        tr.load_targets(corpus, tok_cfg, tmp_path / "cache", beat_cfg, progress=False, tokenizer=Dies)
    partial = list((tmp_path / "cache").glob("*.partial.npz"))
    assert len(partial) == 1 and not list((tmp_path / "cache").glob("*.safetensors"))
    calls.clear()
    again, path, status = tr.load_targets(corpus, tok_cfg, tmp_path / "cache", beat_cfg, progress=False, tokenizer=Dies)
    assert status == "built" and len(calls) == len(SEM_UTTERANCES) - 3  # the first 3 came from the partial file
    assert not partial[0].exists() and path.is_file()
    for name in ("codes", "code_offsets", "beat", "frame_offsets"):
        assert np.array_equal(getattr(again, name), getattr(clean, name)), name
    assert again.ids == clean.ids


def test_corpus_joint_order_is_mapped_to_the_config_order(tmp_path, model_cfg, robot):
    perm = np.random.default_rng(0).permutation(robot.dim)
    truth = write_corpus(tmp_path / "semantic", "semantic", SEM_UTTERANCES[:2], 31, robot, joint_perm=perm)
    opts = {
        "corpora": {"semantic": str(tmp_path / "semantic")},
        "cache_dir": str(tmp_path / "cache"),
        "progress": False,
        "split_val": None,
    }
    src = gesture_data(opts, model_cfg, _tcfg(1)).train.sources["semantic"]
    H = model_cfg.aligner.history_frames
    for uid, t in truth.items():
        k = len(t["labels"]) // CHUNK - 1
        a = src.arrays(np.array([src.window_index(uid, k)]))
        np.testing.assert_array_equal(a["motion"][0, H:], t["motion"][k * CHUNK : (k + 1) * CHUNK])


def test_clear_errors(tmp_path, corpora, model_cfg):
    with pytest.raises(ValueError, match="robogesture synth --corpus semantic"):
        gesture_data(_options(corpora, corpora={"semantic": str(tmp_path / "nothing")}), model_cfg, _tcfg(1))
    # a corpus still being written (the writer has not closed it: no meta.json yet)
    writer = CorpusWriter(tmp_path / "partial", {"kind": "semantic"})
    with pytest.raises(ValueError, match="synthesis still running.*robogesture synth"):
        gesture_data(_options(corpora, corpora={"semantic": str(tmp_path / "partial")}), model_cfg, _tcfg(1))
    writer.close()
    with pytest.raises(ValueError, match="no 'test' utterances.*robogesture synth"):
        gesture_data(_options(corpora, split_train="test"), model_cfg, _tcfg(1))
    with pytest.raises(ValueError, match="no 'test' windows"):
        gesture_data(_options(corpora, split_val="test"), model_cfg, _tcfg(1))
    wrong = dataclasses.replace(model_cfg, aligner=dataclasses.replace(model_cfg.aligner, codebook_size=1024))
    with pytest.raises(ValueError, match="does not fit the aligner"):
        gesture_data(_options(corpora), wrong, _tcfg(1))
    with pytest.raises(ValueError, match="unknown key"):
        gesture_data(_options(corpora, corpus="x"), model_cfg, _tcfg(1))
    with pytest.raises(ValueError, match="points at a 'semantic' corpus"):
        sem = str(corpora["root"] / "semantic")
        gesture_data(_options(corpora, corpora={"semantic": sem, "beat": sem}), model_cfg, _tcfg(2))


def test_real_trainer_runs_on_the_adapter(bundle2, model_cfg, tmp_path):
    """Stage 2 of the real training loop (small networks) on the corpus batches, with validation."""
    small = dataclasses.replace(
        model_cfg,
        aligner=dataclasses.replace(model_cfg.aligner, d_model=16, num_heads=2, num_layers=2, semantic_dim=8),
        generator=dataclasses.replace(model_cfg.generator, d_model=32, num_blocks=2, num_heads=2, time_freq_dim=32),
    )
    small.sync()
    cfg = _tcfg(2, max_steps=4, val_every=4, val_batches=2, ckpt_every=4, log_every=2, num_threads=1, warmup_steps=1)
    result = train(small, cfg, bundle2, tmp_path / "run", progress=False)
    assert result.step == 4 and np.isfinite(result.last_val["loss"])
    log = json.loads((tmp_path / "run" / "train_log.json").read_text())
    assert log["data"]["mixture_batches"] == {"semantic": 6, "beat": 18}
    assert (tmp_path / "run" / "generator" / "model.safetensors").is_file()
