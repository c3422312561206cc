"""The sample pipeline and the corpus: determinism, word times, timing, format, loader, bad input."""

from __future__ import annotations

import copy
import json
import logging
import os

import numpy as np
import pytest

from robogesture.data.corpus import Corpus, WindowDataset
from robogesture.data.pipeline import SampleError, SamplePipeline, load_synth_config
from robogesture.data.scripts import Script, Tag
from robogesture.data.synth import synthesize_corpus

pytestmark = [pytest.mark.timeout(600), pytest.mark.slow]  # synthesizes corpus samples (TTS, IK, the filter): ~1.5 min


@pytest.fixture(scope="module", autouse=True)
def private_out(tmp_path_factory):
    """Keep the IK cache and other outputs of these tests out of the repository's out/."""
    old = os.environ.get("ROBOGESTURE_OUT")
    os.environ["ROBOGESTURE_OUT"] = str(tmp_path_factory.mktemp("out"))
    yield
    if old is None:
        os.environ.pop("ROBOGESTURE_OUT", None)
    else:
        os.environ["ROBOGESTURE_OUT"] = old


@pytest.fixture(scope="module")
def cfg():
    c = copy.deepcopy(load_synth_config())
    c["gestures"]["samples_per_variant"] = 1  # keep the lazily solved IK small in tests
    return c


@pytest.fixture(scope="module")
def pipe(cfg):
    return SamplePipeline("semantic", seed=11, config=cfg)


@pytest.fixture(scope="module")
def corpus_dir(tmp_path_factory, cfg):
    out = tmp_path_factory.mktemp("corpus") / "sem"
    stats = synthesize_corpus("semantic", 0.004, out, seed=5, workers=1, config=cfg, progress=False)
    assert stats["utterances"] >= 2
    return out


def _check_sample(s, robot, sr=16000):
    m = s.meta
    fps = robot.fps
    n = len(s.motion)
    assert n % robot.chunk == 0 and len(s.audio) == n // fps * sr
    assert s.motion.shape == (n, robot.dim) and s.labels.shape == (n,)
    # word times: monotonic and inside the audio
    starts = [w[1] for w in m["words"]]
    assert starts == sorted(starts) and all(0 <= a <= b <= m["duration"] for _, a, b in m["words"])
    assert m["speech"][0] <= starts[0] and m["words"][-1][2] <= m["speech"][1] + 0.05
    # joint and velocity limits
    assert np.all(s.motion >= robot.lower - 1e-5) and np.all(s.motion <= robot.upper + 1e-5)
    assert np.all(np.abs(np.diff(s.motion.astype(np.float64), axis=0)) * fps <= robot.vel_limit * 1.001)
    # semantic intervals: onset 0.4 s before the keyword (within one frame), labels over [start, end)
    for g in m["semantic"]:
        assert abs(g["start"] - (g["keyword_start"] - 0.4)) <= 1.0 / fps
        assert np.all(s.labels[g["start_frame"] : g["end_frame"]] == g["class_id"])
    assert int((s.labels > 0).sum()) == sum(g["end_frame"] - g["start_frame"] for g in m["semantic"])
    assert m["collision_frames_after"] == 0


def test_sample_is_valid_and_deterministic(pipe, cfg):
    a = pipe.make(0)
    _check_sample(a, pipe.robot)
    assert a.meta["kind"] == "semantic" and a.meta["semantic"]
    other = SamplePipeline("semantic", seed=11, config=cfg, generator=pipe.gen)
    b = other.make(0)
    assert a.id == b.id and np.array_equal(a.audio, b.audio) and np.array_equal(a.motion, b.motion)
    assert json.dumps(a.meta, sort_keys=True) == json.dumps(b.meta, sort_keys=True)
    c = SamplePipeline("semantic", seed=12, config=cfg, generator=pipe.gen).make(0)
    assert c.meta["text"] != a.meta["text"] or not np.array_equal(c.motion, a.motion)


def test_piper_and_espeak_samples(pipe, monkeypatch):
    seen = set()
    for i in range(1, 40):
        s = pipe.make(i)
        _check_sample(s, pipe.robot)
        seen.add(s.meta["voice"]["engine"])
        assert pipe.grid.split_of[s.meta["voice"]["setting"]] == s.meta["split"]
        if len(seen) == 2:
            break
    assert seen == {"piper", "espeak"}


def test_beat_corpus_sample_has_no_semantic_gesture(cfg, pipe):
    s = SamplePipeline("beat", seed=3, config=cfg, generator=pipe.gen).make(0)
    _check_sample(s, pipe.robot)
    assert s.meta["semantic"] == [] and not s.labels.any() and set(s.meta["chunk_labels"]) == {0}


def test_bad_input_is_reported_per_sample(pipe, cfg, monkeypatch):
    class BadScripts:
        def semantic(self, rng, max_gestures=2):
            return Script("Hello there, my friend.", "neutral", tags=[Tag("moonwalk", 0)])

    p = SamplePipeline("semantic", seed=11, config=cfg, generator=pipe.gen)
    p.scripts = BadScripts()
    with pytest.raises(SampleError) as err:
        p.make(0)
    assert err.value.stage == "tagging" and "moonwalk" in err.value.message
    # a TTS failure (a voice espeak-ng does not have) rejects the sample at the tts stage
    from robogesture.data.splits import Setting

    p2 = SamplePipeline("semantic", seed=11, config=cfg, generator=pipe.gen)
    monkeypatch.setattr(
        p2.grid, "draw", lambda split, rng: (Setting("espeak", "xx-nonexistent"), {"voice": "xx-nonexistent"})
    )
    with pytest.raises(SampleError) as err:
        p2.make(0)
    assert err.value.stage == "tts"


def test_corpus_format_and_loader(corpus_dir):
    c = Corpus(corpus_dir)
    meta = c.meta
    assert meta["kind"] == "semantic" and meta["fps"] == 30 and meta["sample_rate"] == 16000
    assert len(meta["joint_names"]) == 41 and meta["classes"]["names"][0] == "none"
    assert (corpus_dir / "shards" / "shard_00000.safetensors").is_file()
    for key in (
        "id",
        "split",
        "shard",
        "text",
        "words",
        "emotion",
        "voice",
        "seed",
        "semantic",
        "chunk_labels",
        "collision_frames_before",
        "collision_frames_after",
        "augment",
    ):
        assert key in c.entries[0]
    for e in c.entries:
        assert meta["settings_split"][e["voice"]["setting"]] == e["split"]
        s = c.load(e["id"])
        assert (
            s.audio.dtype == np.float32 and len(s.audio) == e["num_samples"] and s.motion.shape == (e["num_frames"], 41)
        )
    ds = WindowDataset(c, split=None)
    assert len(ds) == sum(e["num_frames"] // 30 for e in c.entries)
    for i in (0, 1, 2, len(ds) - 1):
        w = ds[i]
        assert w["audio"].shape == (48000,) and w["motion"].shape == (90, 41) and w["labels"].shape == (90,)
        assert w["valid"].shape == (90,) and w["chunk_labels"].shape == (3,)
    # window 2 of the first utterance is chunks 0..2 exactly, window 0 is padded history
    e0 = c.entries[0]
    w = ds[2]
    assert w["history_valid"] and np.array_equal(w["audio"], c.audio(e0, 0, 48000))
    assert np.array_equal(w["motion"], c.motion(e0, 0, 90)) and w["chunk_label"] == e0["chunk_labels"][2]
    w0 = ds[0]
    assert not w0["history_valid"] and not w0["valid"][:60].any() and w0["valid"][60:].all()
    assert np.array_equal(w0["audio"][32000:], c.audio(e0, 0, 16000)) and not w0["audio"][:32000].any()
    train_only = WindowDataset(c, split="train")
    assert all(c.entry(train_only.entries[k]["id"])["split"] == "train" for k in range(len(train_only.entries)))


def test_render_sample(corpus_dir, tmp_path):
    import imageio.v3 as iio

    from robogesture.cli import main

    c = Corpus(corpus_dir)
    e = min(c.entries, key=lambda e: e["num_frames"])
    out = tmp_path / "sample.mp4"
    assert main(["render", "--sample", f"{corpus_dir}/{e['id']}", "--out", str(out), "--size", "160x128"]) == 0
    assert len(iio.imread(out)) == e["num_frames"]
    assert main(["render", "--sample", f"{corpus_dir}/no-such-id", "--out", str(out)]) == 2


def test_rejected_samples_are_logged_not_written(tmp_path, cfg, monkeypatch):
    real = SamplePipeline.make

    def flaky(self, index):
        if index % 2 == 1:
            raise SampleError("tts", f"synthetic failure of sample {index}")
        return real(self, index)

    monkeypatch.setattr(SamplePipeline, "make", flaky)
    out = tmp_path / "c"
    stats = synthesize_corpus("beat", 0.002, out, seed=1, workers=1, config=cfg, progress=False)
    fails = [json.loads(line) for line in open(out / "failures.jsonl")]
    c = Corpus(out)
    assert fails and all(f["index"] % 2 == 1 and f["stage"] == "tts" for f in fails)
    assert all(e["index"] % 2 == 0 for e in c.entries)
    assert stats["failures"] == {"tts": len(fails)} and stats["utterances"] == len(c.entries)


def test_eval_subset_equals_the_full_corpus_test_and_val(tmp_path, cfg):
    """`robogesture eval`'s default corpus: only the test + val samples over the full corpus' index
    range are made, and they are the full corpus' own utterances, byte for byte."""
    c = copy.deepcopy(cfg)
    c["splits"]["ratios"] = {"train": 0.4, "val": 0.3, "test": 0.3}  # held-out utterances in a tiny corpus
    full_dir, sub_dir = tmp_path / "full", tmp_path / "sub"
    stats = synthesize_corpus("semantic", 0.006, full_dir, seed=5, workers=1, config=c, progress=False)
    full = Corpus(full_dir)
    held = [e for e in full.entries if e["split"] in ("test", "val")]
    assert held and len(held) < len(full.entries), "the tiny corpus needs both held-out and training utterances"
    sub_stats = synthesize_corpus(
        "semantic",
        None,
        sub_dir,
        seed=5,
        workers=1,
        config=c,
        progress=False,
        indices=stats["indices"],
        only_splits=("test", "val"),
    )
    sub = Corpus(sub_dir)
    assert [e["id"] for e in sub.entries] == [e["id"] for e in held]
    assert sub_stats["skipped_other_splits"] == stats["indices"] - len(held) - sum(stats["failures"].values())
    assert sub.meta["only_splits"] == ["test", "val"] and sub.meta["target_indices"] == stats["indices"]
    for e in held:
        a, b = full.load(e["id"]), sub.load(e["id"])
        assert np.array_equal(a.audio, b.audio) and np.array_equal(a.motion, b.motion)
        assert np.array_equal(a.labels, b.labels)
    with pytest.raises(ValueError, match="index range"):
        synthesize_corpus("semantic", None, tmp_path / "x", seed=5, config=c, only_splits=("test",))


def test_eval_corpus_choice_full_then_cached_subset(tmp_path, caplog):
    """ensure_eval_corpus uses the standard corpus when it is on disk, else a cached test+val subset of
    the same seed and index range (made by synthesize_corpus, tested above); a foreign corpus is not used."""
    from robogesture.data.eval_corpus import ensure_eval_corpus, standard_corpus

    spec = standard_corpus("semantic")
    assert spec["seed"] == 1 and spec["hours"] == 10.0 and spec["indices"] > 0
    root = tmp_path / "data"

    def fake(folder: str, **meta) -> None:
        d = root / "corpus" / folder
        d.mkdir(parents=True)
        (d / "index.jsonl").write_text("")
        (d / "meta.json").write_text(json.dumps({"kind": "semantic", **meta}))

    fake(
        "semantic_eval",
        seed=spec["seed"],
        target_hours=None,
        target_indices=spec["indices"],
        only_splits=["test", "val"],
    )
    fake("semantic", seed=7, target_hours=10.0)  # another seed: not the standard corpus
    caplog.set_level(logging.INFO, logger="robogesture.data.eval_corpus")
    assert ensure_eval_corpus(data_root=root) == root / "corpus" / "semantic_eval"
    assert "cached test + val" in caplog.messages[-1]
    (root / "corpus" / "semantic" / "meta.json").write_text(
        json.dumps({"kind": "semantic", "seed": 1, "target_hours": 10.0})
    )
    assert ensure_eval_corpus(data_root=root) == root / "corpus" / "semantic"
