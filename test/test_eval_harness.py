"""The evaluation harness and ``robogesture eval`` end to end, on a corpus written here.

The corpus (real CorpusWriter shards: click-track audio, smooth collision-free motion, one tagged
keyword per utterance) is tiny; the gesture model is a random-weight tiny model in the real
checkpoint layout, run by the real streaming stages with the shipped audio tokenizer, and its
output goes through the real safety filter. Random weights say nothing about quality: these tests
check that every figure is computed, lands under exactly the agreed key, is finite, and that
missing parts are reported as "unavailable: <reason>".
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import torch

from robogesture.data.corpus import CorpusWriter, Sample, audio_to_int16
from robogesture.evaluation.harness import ECLIPSE_KEYS, METRIC_KEYS, SEMANTIC_KEYS, EvalConfig, evaluate
from robogesture.evaluation.motion_classifier import ClassifierConfig, MotionClassifier, save_classifier
from robogesture.evaluation.motion_encoder import MotionAutoencoder, MotionEncoderConfig, save_motion_encoder
from robogesture.evaluation.report import markdown, write_report
from robogesture.robot import RobotConfig

torch.set_num_threads(1)
FPS, SR, CHUNK = 30, 16000, 30
NAMES = ["none", "wave_hello", "wave_big", "point_left"]
FAMILIES = [0, 1, 1, 2]


def _utterance(i: int, split: str, seconds: float, cfg: RobotConfig) -> Sample:
    rng = np.random.default_rng(i)
    n = int(seconds * FPS)
    t = np.arange(n) / FPS
    Q = np.repeat(cfg.rest[None], n, axis=0)
    for j, name in enumerate(("right_shoulder_pitch", "right_elbow", "left_elbow", "right_index_proximal")):
        Q[:, cfg.index(name)] += 0.15 * np.sin(2 * np.pi * rng.uniform(0.4, 1.2) * t + j)
    Q = cfg.clip(Q)
    audio = 0.002 * rng.standard_normal(int(seconds * SR))
    for onset in np.arange(0.3, seconds - 0.2, 0.45):
        k = int(onset * SR)
        audio[k : k + 400] += 0.6 * rng.standard_normal(400) * np.exp(-np.arange(400) / 90)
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
def setup(tmp_path_factory):
    from robogesture.audio.tokenizer import make_tokenizer
    from robogesture.models.checkpoint import export_stages
    from robogesture.models.joints import JointSpace
    from robogesture.models.model import GestureModel
    from robogesture.models.synthetic import tiny_model_config

    root = tmp_path_factory.mktemp("eval")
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
            "command": "written by test_eval_harness",
        },
        shard_size=4,
    )
    for i in range(3):
        w.add(_utterance(i, "test", 4.0, cfg))
    for i in range(3, 7):
        w.add(_utterance(i, "val", 5.0, cfg))
    for i in range(7, 9):
        w.add(_utterance(i, "train", 3.0, cfg))
    w.close()

    tok = make_tokenizer()
    mc = tiny_model_config(
        num_joints=cfg.dim,
        frame_rate=tok.frame_rate,
        codebook_size=tok.codebook_size,
        num_codebooks=tok.num_codebooks,
        num_classes=len(NAMES) - 1,
    )
    torch.manual_seed(0)
    model = GestureModel(mc.aligner, mc.generator, JointSpace.from_robot(cfg))
    with torch.no_grad():  # random but non-zero weights, motion statistics around the rest pose
        for p in model.parameters():
            p.add_(0.05 * torch.randn_like(p))
        rest = torch.tensor(cfg.rest, dtype=torch.float32)
        model.generator.set_normalization(rest, torch.full_like(rest, 0.05), rest)
    export_stages(model, root / "models", mc.inference)

    enc = MotionAutoencoder(MotionEncoderConfig(clip_frames=60, channels=(8, 16), latent_dim=6))
    enc.set_statistics(cfg.rest, np.full(cfg.dim, 0.1))
    save_motion_encoder(root / "fgd", enc)
    clf = MotionClassifier(
        ClassifierConfig(num_outputs=len(NAMES), channels=(8, 8, 8), hidden=8, names=NAMES, family_ids=FAMILIES)
    )
    clf.set_statistics(cfg.rest, np.full(cfg.dim, 0.1), np.full(cfg.dim, 0.01))
    save_classifier(root / "clf", clf)
    return root


def _numbers_everywhere(report: dict) -> list[str]:
    bad = [k for k in METRIC_KEYS if k not in ("semantic", "eclipse") and not isinstance(report[k], float)]
    bad += [f"semantic.{k}" for k in SEMANTIC_KEYS if k != "classes" and not isinstance(report["semantic"][k], float)]
    bad += [f"eclipse.{k}" for k in ECLIPSE_KEYS if not isinstance(report["eclipse"][k], float)]
    return bad


@pytest.mark.slow  # trains the eval models
def test_full_evaluation_fills_every_key(setup, tmp_path):
    root = setup
    cfg = EvalConfig(eclipse_samples=4, shuffle_samples=9, div_samples=10, grad_batch_size=2, num_threads=1)
    report = evaluate(
        root / "corpus",
        root / "models",
        root / "fgd",
        root / "clf",
        cfg,
        progress=False,
        command="robogesture eval (test)",
    )
    assert set(report) == set(METRIC_KEYS) | {"details", "meta"}
    assert set(report["semantic"]) == set(SEMANTIC_KEYS)
    assert set(report["eclipse"]) == set(ECLIPSE_KEYS)
    assert _numbers_everywhere(report) == [], {k: report.get(k) for k in _numbers_everywhere(report)}
    assert all(math.isfinite(report[k]) for k in ("fgd", "bc", "bc_gt", "div", "mse", "col_raw", "col_filtered"))
    assert 0.0 <= report["col_filtered"] <= report["col_raw"] <= 1.0
    assert 0.0 <= report["bc"] <= 1.0 and 0.0 <= report["semantic_hit_rate"] <= 1.0
    assert report["eclipse"]["audio_swap_mse"] > 0 and report["eclipse"]["history_swap_mse"] > 0
    assert report["eclipse"]["ratio"] == pytest.approx(
        report["eclipse"]["history_swap_mse"] / report["eclipse"]["audio_swap_mse"]
    )
    d = report["details"]
    assert d["utterances"] == 3 and d["frames"] == 360
    assert d["eclipse"]["samples"] == 4 and d["eclipse"]["shuffle_samples"] == 9
    assert d["eclipse"]["noise_floor_mse"] == 0.0  # the swaps compare like with like
    assert d["semantic"]["chunks"] == 12
    assert d["semantic_hit_rate"]["keywords"] == 3 and "chance_rate" in d["semantic_hit_rate"]
    assert d["semantic_hit_rate_gt"]["keywords"] == 3
    # generator diagnostics: the oracle pass over the same keywords, energy per chunk index, DIV within
    assert d["semantic_hit_rate_oracle"]["keywords"] == 3 and 0.0 <= report["semantic_hit_rate_oracle"] <= 1.0
    e = d["energy"]
    assert e["chunk_index"] == [0, 1, 2, 3] and e["gt_history_utterances"] == 3
    assert all(len(e[k]) == 4 for k in ("arms_generated", "arms_gt", "arms_gt_history", "hands_generated"))
    assert d["energy_ratio"] == pytest.approx(e["arms_mean"]["generated"] / e["arms_mean"]["gt"], rel=1e-3)
    assert d["div_within"] > 0 and d["div_within_utterances"] == 3  # different seeds, the same audio
    assert d["limit_violations"]["raw_beyond_tolerance"] <= d["limit_violations"]["raw"]
    fixed = evaluate(
        root / "corpus",
        root / "models",
        root / "fgd",
        root / "clf",
        dataclasses.replace(cfg, seed_per_utterance=False, oracle=False),
        progress=False,
    )
    assert fixed["semantic_hit_rate_oracle"].startswith("unavailable: switched off")
    assert fixed["details"]["div_within"].startswith("unavailable: seed_per_utterance is off")
    json.dumps(report, allow_nan=False)
    written = write_report(report, tmp_path / "reports" / "eval.json", ["robogesture eval (test)"])
    assert {p.name for p in written} == {"eval.json", "eval.md", "eval_metrics.png", "eval_eclipse.png"}
    md = (tmp_path / "reports" / "eval.md").read_text()
    assert "robogesture eval (test)" in md and "| fgd |" in md and ("beats" in md or "trails" in md)
    assert report["meta"]["made_by"] == {"corpus": "written by test_eval_harness"}
    assert "written by test_eval_harness" in md


def test_missing_parts_are_reported_not_invented(setup):
    root = setup
    empty = evaluate(progress=False)
    assert set(empty) == set(METRIC_KEYS) | {"details", "meta"}
    flat = [k for k in METRIC_KEYS if k not in ("semantic", "eclipse")]
    assert all(str(empty[k]).startswith("unavailable: no corpus") for k in flat)
    assert all(v.startswith("unavailable: ") for v in empty["eclipse"].values())
    gt_only = evaluate(root / "corpus", root / "no_model_here", None, None, EvalConfig(div_samples=10), progress=False)
    assert isinstance(gt_only["bc_gt"], float) and isinstance(gt_only["details"]["div_gt"], float)
    for k in ("fgd", "bc", "div", "mse", "col_raw", "col_filtered"):
        assert gt_only[k].startswith("unavailable: no trained gesture model"), gt_only[k]
    assert "no motion classifier" in gt_only["semantic_hit_rate"]
    assert "Not computed" in markdown(gt_only)
    json.dumps(gt_only, allow_nan=False)


def test_cli_eval_and_encoder_training(setup, tmp_path):
    from robogesture.cli import main

    root = setup
    out = tmp_path / "r" / "eval.json"
    assert (
        main(
            [
                "eval",
                "--corpus",
                str(root / "corpus"),
                "--models",
                str(tmp_path / "none"),
                "--out",
                str(out),
                "--no-progress",
                "--threads",
                "1",
            ]
        )
        == 0
    )
    rep = json.loads(out.read_text())
    assert isinstance(rep["bc_gt"], float) and rep["fgd"].startswith("unavailable")
    assert out.with_suffix(".md").is_file()
    enc_dir = tmp_path / "enc"
    assert (
        main(
            [
                "eval",
                "--train-fgd-encoder",
                "--corpus",
                str(root / "corpus"),
                "--out",
                str(enc_dir),
                "--steps",
                "3",
                "--clip-frames",
                "40",
                "--batch-size",
                "8",
                "--no-progress",
                "--threads",
                "1",
            ]
        )
        == 0
    )
    card = (enc_dir / "MODEL_CARD.md").read_text()
    assert "Reproduce" in card and "--train-fgd-encoder" in card
    cfg = json.loads((enc_dir / "config.json").read_text())
    assert cfg["kind"] == "fgd_motion_encoder" and cfg["meta"]["log"]["steps"] == 3
    # no corpus given: a clear error, exit code 2
    assert main(["eval", "--train-fgd-encoder", "--out", str(enc_dir)]) == 2
