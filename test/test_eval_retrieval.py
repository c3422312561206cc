"""The retrieval baseline (motion matching on audio features) and the ablation comparison table.

The corpus is written here with the real CorpusWriter: click-track audio whose rhythm differs per
utterance and smooth motion whose phases differ per utterance, so chunks of different utterances do
not line up at the seams. The index is built with the shipped rvq_mel tokenizer; the harness runs
the real safety filter. The FGD encoder and the motion classifier have random weights (their
figures only need to exist here).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from robogesture.data.corpus import Corpus, CorpusWriter, Sample, audio_to_int16
from robogesture.evaluation.retrieval import NO_SEMANTIC_HEAD, RetrievalBackend, RetrievalConfig
from robogesture.robot import RobotConfig

torch.set_num_threads(1)
FPS, SR, CHUNK = 30, 16000, 30
NAMES = ["none", "wave_hello", "wave_big", "point_left"]
FAMILIES = [0, 1, 1, 2]
MOVING = ("right_shoulder_pitch", "right_elbow", "left_elbow", "left_shoulder_roll", "right_index_proximal")


def _utterance(i: int, split: str, seconds: float, cfg: RobotConfig) -> Sample:
    rng = np.random.default_rng(100 + i)
    n = int(seconds * FPS)
    t = np.arange(n) / FPS
    Q = np.repeat(cfg.rest[None], n, axis=0)
    for name in MOVING:
        Q[:, cfg.index(name)] += 0.25 * np.sin(2 * np.pi * rng.uniform(0.3, 0.9) * t + rng.uniform(0, 2 * np.pi))
    Q = cfg.clip(Q)
    audio = 0.002 * rng.standard_normal(int(seconds * SR))
    step = rng.uniform(0.25, 0.7)
    for onset in np.arange(rng.uniform(0.05, 0.3), seconds - 0.1, step):
        k = int(onset * SR)
        audio[k : k + 400] += (
            rng.uniform(0.2, 0.8)
            * rng.standard_normal(400)[: len(audio) - k]
            * np.exp(-np.arange(min(400, len(audio) - k)) / 90)
        )
    cls = 1 + i % 3
    labels = np.zeros(n, np.int16)
    labels[30:75] = cls
    chunk_labels = [int(np.bincount(labels[k : k + CHUNK]).argmax()) for k in range(0, n, CHUNK)]
    meta = {
        "split": split,
        "kind": "semantic",
        "text": f"utterance {i}",
        "chunk_labels": chunk_labels,
        "semantic": [{"class": NAMES[cls], "class_id": cls, "keyword_start": 1.4, "start": 1.0, "end": 2.5}],
    }
    return Sample(f"u{i}", audio_to_int16(audio), Q.astype(np.float32), labels, meta)


@pytest.fixture(scope="module")
def corpus_dir(tmp_path_factory):
    from robogesture.evaluation.motion_classifier import ClassifierConfig, MotionClassifier, save_classifier
    from robogesture.evaluation.motion_encoder import MotionAutoencoder, MotionEncoderConfig, save_motion_encoder

    root = tmp_path_factory.mktemp("retrieval")
    cfg = RobotConfig.load()
    w = CorpusWriter(
        root / "corpus",
        {
            "kind": "semantic",
            "fps": FPS,
            "chunk": CHUNK,
            "sample_rate": SR,
            "joint_names": list(cfg.joint_names),
            "classes": {"names": NAMES, "family_ids": FAMILIES, "num_classes": len(NAMES) - 1},
            "command": "written by test_eval_retrieval",
        },
        shard_size=4,
    )
    for i in range(2):
        w.add(_utterance(i, "test", 5.0, cfg))
    for i in range(2, 5):
        w.add(_utterance(i, "val", 5.0, cfg))
    for i in range(5, 13):
        w.add(_utterance(i, "train", 4.0, cfg))
    w.close()
    enc = MotionAutoencoder(MotionEncoderConfig(clip_frames=60, channels=(8, 16), latent_dim=6))
    enc.set_statistics(cfg.rest, np.full(cfg.dim, 0.1))
    save_motion_encoder(root / "fgd", enc)
    clf = MotionClassifier(
        ClassifierConfig(num_outputs=len(NAMES), channels=(8, 8, 8), hidden=8, names=NAMES, family_ids=FAMILIES)
    )
    clf.set_statistics(cfg.rest, np.full(cfg.dim, 0.1), np.full(cfg.dim, 0.01))
    save_classifier(root / "clf", clf)
    return root


def rvq_mel():
    """rvq_mel: frame-causal codes, so one chunk's audio alone has the codes it has in its utterance
    (whisper_rvq's semantic codes depend on up to 3 s of context)."""
    from robogesture.audio.tokenizer import make_tokenizer

    return make_tokenizer({"backend": "rvq_mel"})


@pytest.fixture(scope="module")
def backend(corpus_dir):
    return RetrievalBackend.build([corpus_dir / "corpus"], progress=False, tokenizer=rvq_mel())


def test_index_and_shapes(backend, corpus_dir):
    corp = Corpus(corpus_dir / "corpus")
    assert len(backend.index) == 8 * 4 and backend.info["utterances"] == 8
    assert np.isfinite(backend.index.features).all()
    test = corp.load(corp.split("test")[0]["id"])
    run = backend.utterance(test.audio, corp.sample_rate)
    assert run.raw.shape == (150, 41) and run.probs is None and len(run.features) == 5
    assert np.isfinite(run.raw).all() and backend.joints.limit_violations(run.raw) == 0
    # a partial last second still gets a whole chunk; other sample rates are resampled
    part = backend.utterance(test.audio[: int(2.5 * SR)], SR)
    assert part.raw.shape == (90, 41)
    assert backend.utterance(test.audio[::2], SR // 2).raw.shape == (150, 41)
    hist = np.stack([corp.load(e["id"]).motion[:60] for e in corp.split("val")])
    out = backend.generate_chunks(hist, run.features[:3])
    assert out.shape == (3, 30, 41) and np.isfinite(out).all()
    with pytest.raises(NotImplementedError):
        backend.grad_norms([])
    with pytest.raises(ValueError, match="NaN"):
        backend.utterance(np.full(SR, np.nan, np.float32), SR)


def test_deterministic(backend, corpus_dir):
    corp = Corpus(corpus_dir / "corpus")
    test = corp.load(corp.split("test")[1]["id"])
    a = backend.utterance(test.audio, SR)
    matches = list(backend.last_matches)
    again = RetrievalBackend.build([corpus_dir / "corpus"], progress=False, tokenizer=rvq_mel())
    b = again.utterance(test.audio, SR)
    assert np.array_equal(a.raw, b.raw) and again.last_matches == matches


def test_exact_training_audio_retrieves_its_own_chunks(backend, corpus_dir):
    corp = Corpus(corpus_dir / "corpus")
    entry = corp.split("train")[3]
    s = corp.load(entry["id"])
    run = backend.utterance(s.audio, SR)
    assert [backend.index.source[m] for m in backend.last_matches] == [(entry["id"], k) for k in range(4)]
    # after the first seam's blend (from the rest pose) the motion is the training motion itself
    blend = backend.cfg.blend_frames
    assert np.array_equal(run.raw[blend:].astype(np.float32), s.motion[blend:])
    # one chunk's audio alone (context-free features) finds that chunk
    feats = backend.features(backend.codes(s.audio[2 * SR : 3 * SR], SR))
    motion, m = backend.retrieve(np.stack(feats), s.motion[59], s.motion[59] - s.motion[58])
    assert backend.index.source[m[0]] == (entry["id"], 2)


def test_seams_are_continuous(backend, corpus_dir):
    corp = Corpus(corpus_dir / "corpus")
    T = backend.chunk_frames
    seam_steps, inner_steps, naive_steps, jumps = [], [], [], 0
    for e in corp.split("test") + corp.split("val"):
        run = backend.utterance(corp.load(e["id"]).audio, SR)
        m = backend.last_matches
        step = np.linalg.norm(np.diff(run.raw, axis=0), axis=1)  # step i: frame i -> i + 1
        seams = np.arange(T - 1, len(run.raw) - 1, T)
        inner = np.setdiff1d(np.arange(len(step)), seams)
        for j, s in enumerate(seams):
            if backend.index.successor[m[j]] != m[j + 1]:  # a real cut between two training takes
                jumps += 1
                seam_steps.append(step[s])
                naive_steps.append(np.linalg.norm(backend.index.motion[m[j + 1]][0] - backend.index.motion[m[j]][-1]))
        inner_steps.extend(step[inner])
    assert jumps >= 3, "the test data must produce cuts between different takes"
    inner_steps = np.asarray(inner_steps)
    # a cut continues with the last velocity: no larger than the motion's own frame-to-frame steps
    assert max(seam_steps) <= inner_steps.max()
    assert np.median(seam_steps) <= 1.25 * np.median(inner_steps)
    # without the blend the same cuts would jump far beyond anything inside a chunk
    assert max(naive_steps) > 4.0 * inner_steps.max() and np.median(naive_steps) > 2.0 * max(seam_steps)
    # and the blend keeps the inside of the chunks smooth too (no step beyond 2x the training motion's)
    train_steps = np.linalg.norm(np.diff(backend.index.motion, axis=1), axis=2)
    assert inner_steps.max() <= 2.0 * train_steps.max()


def test_config_validation():
    with pytest.raises(ValueError):
        RetrievalConfig(blend_frames=0)
    with pytest.raises(ValueError):
        RetrievalConfig(continuity=1.0)


def _cli_eval(corpus_dir, out, *extra):
    from robogesture.cli import main

    return main(
        [
            "eval",
            "--baseline",
            "retrieval",
            "--corpus",
            str(corpus_dir / "corpus"),
            "--fgd-encoder",
            str(corpus_dir / "fgd"),
            "--classifier",
            str(corpus_dir / "clf"),
            "--out",
            str(out),
            "--eclipse-samples",
            "4",
            "--shuffle-samples",
            "9",
            "--no-plots",
            "--no-progress",
            "--threads",
            "1",
            *extra,
        ]
    )


def test_cli_retrieval_baseline_and_compare(corpus_dir, tmp_path):
    from robogesture.cli import main

    out = tmp_path / "ablations" / "retrieval.json"
    assert _cli_eval(corpus_dir, out, "--retrieval-max-utterances", "6") == 0
    rep = json.loads(out.read_text())
    for k in ("fgd", "bc", "bc_gt", "div", "mse", "col_raw", "col_filtered", "semantic_hit_rate"):
        assert isinstance(rep[k], float), (k, rep[k])
    assert all(v == "unavailable: " + NO_SEMANTIC_HEAD for v in rep["semantic"].values())
    ecl = rep["eclipse"]
    for k in ("audio_swap_mse", "history_swap_mse", "ratio", "normal_fgd", "shuffle_fgd"):
        assert isinstance(ecl[k], float), (k, ecl[k])
    assert ecl["grad_hist"].startswith("unavailable: ") and "not differentiable" in ecl["grad_audio"]
    assert rep["details"]["eclipse"]["noise_floor_mse"] == 0.0
    assert rep["meta"]["baseline"] == "retrieval" and rep["details"]["retrieval"]["utterances"] == 6
    assert "--baseline retrieval" in rep["meta"]["command"]

    # a second report with a semantic head, and one that is broken: the table still comes out
    other = dict(
        rep,
        bc=rep["bc"] + 0.1,
        fgd=rep["fgd"] * 2,
        semantic={"top1": 0.5, "top5": 0.75},
        meta={**rep["meta"], "command": "robogesture eval (full)"},
    )
    del other["eclipse"]
    (tmp_path / "ablations" / "full.json").write_text(json.dumps(other))
    (tmp_path / "ablations" / "broken.json").write_text("{not json")
    md = tmp_path / "ablations.md"
    reports = [tmp_path / "ablations" / n for n in ("full.json", "retrieval.json", "broken.json", "missing.json")]
    assert main(["eval", "--compare", *map(str, reports), "--out", str(md)]) == 0
    text = md.read_text()
    table = {
        line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]]
        for line in text.splitlines()
        if line.startswith("| ") and not line.startswith("| run")
    }
    assert set(table) == {"full", "retrieval", "broken", "missing", "paper: Full (BEAT)"}
    cols = [h for h in text.splitlines() if h.startswith("| run")][0].split("|")[2:-1]
    cols = [c.strip() for c in cols]
    assert table["full"][cols.index("top-1")] == "50.00 %" and table["retrieval"][cols.index("top-1")] == "n/a"
    assert table["full"][cols.index("eclipse ratio")] == "n/a"  # no eclipse block in that report
    delta = ecl["shuffle_fgd"] - ecl["normal_fgd"]
    assert table["retrieval"][cols.index("shuffle delta")] == f"{delta:.4g}"
    assert table["retrieval"][cols.index("FGD")] == f"{rep['fgd']:.4g}"
    assert set(table["broken"]) == {"n/a"} and set(table["missing"]) == {"n/a"}
    assert table["paper: Full (BEAT)"][cols.index("shuffle delta")] == "8.527"
    assert f"{rep['bc_gt']:.4g}" in text and "FGD ranking (best first): retrieval < full" in text
    assert "ranks 2 of 2" in text and "--baseline retrieval" in text and "could not read" in text
    data = json.loads(md.with_suffix(".json").read_text())
    assert data["fgd_ranking"] == ["retrieval", "full"] and len(data["rows"]) == 4
    assert data["rows"][1]["values"]["semantic.top1"] == "unavailable: " + NO_SEMANTIC_HEAD
    # nothing readable: a clear error, exit code 2
    assert main(["eval", "--compare", str(reports[-1]), "--out", str(md)]) == 2


def test_eval_md_states_beats_or_trails_the_paper():
    from robogesture.evaluation.report import markdown, paper_summary

    report = {
        "fgd": 0.5,
        "col_filtered": 0.0005,
        "semantic": {"top1": 0.5},
        "eclipse": {"ratio": 3.0, "normal_fgd": 1.0, "shuffle_fgd": 12.0},
    }
    lines = paper_summary(report)
    text = "\n".join(lines)
    assert "Col 0.13 % after the filter (SemanticBEAT; 0.88 % on BEAT): ours 0.05 %: beats" in text
    assert "top-1 64.71 %: ours 0.5: trails" in text
    assert "eclipse ratio 2.04 (history-swap / audio-swap MSE): ours 3: trails" in text
    assert "delta +8.53 (0.624 -> 9.151): ours 11: beats" in text
    assert "ours 12 x, paper 14.7 x: trails" in text  # 12 / 1 against 9.151 / 0.624
    assert "ranking" in lines[0]
    assert "| eclipse.shuffle_delta | 11 | 8.527 (higher better) | beats |" in markdown(report)
    missing = "\n".join(paper_summary({"eclipse": {"ratio": "unavailable: no val split"}}))
    assert "eclipse ratio 2.04 (history-swap / audio-swap MSE): ours n/a (not computed" in missing


def test_compare_ranking_shows_ties():
    from robogesture.evaluation.compare import markdown

    def row(name, fgd):
        return {"name": name, "error": None, "values": {"fgd": fgd}, "bc_gt": None}

    text = markdown([row("full", 5.0), row("full_no_filter", 5.0), row("only_dit", 6.0), row("retrieval", 3.0)])
    assert "FGD ranking (best first): retrieval < full = full_no_filter < only_dit." in text
    assert "ranks 2 of 4" in text
