"""FGD / BC / DIV of inference variants on N seeded utterances of a split (reports/models_v3.md section 10).

    python scripts/diagnostics/fgd_probe.py [N] [SPLIT] [VARIANT,...]    (default: 120 val own)

Variants: ``own`` (the shipped models' inference; it also prints the splices of its motion with the
ground truth: speech / tail after the last word, body / hands), ``slot0`` (every gesture template in
its first handedness variant, onset at the chunk's first frame: the behaviour before 2026-12-21),
``gS`` (noise_scale S, e.g. g1.15), ``hF`` (the hands' low-pass at F Hz, h0 = off; shipped 6) and
``bB`` (template_blend B on the hands, b0 = off; shipped 1). Uses models/, models/fgd_encoder and
the standard semantic corpus (ROBOGESTURE_DATA/corpus/semantic); the aligner features of the subset
are cached in /tmp.
"""

from __future__ import annotations

import dataclasses
import pickle
import sys
import tempfile
from pathlib import Path

import numpy as np

from robogesture import paths
from robogesture.audio.onset import onset_times
from robogesture.data.corpus import Corpus
from robogesture.evaluation import motion_metrics as mm
from robogesture.evaluation.backend import ModelBackend
from robogesture.evaluation.motion_encoder import cut_clips, load_motion_encoder
from robogesture.models.inference import smoothing_kernels

BODY = 17  # config/robot.yaml order: 17 waist and arm joints, then 24 hand joints
STRIDE = 30  # FGD clip stride, as robogesture eval


def load_subset(corpus: Corpus, backend: ModelBackend, split: str, n: int) -> list[dict]:
    entries = corpus.split(split)
    pick = np.sort(np.random.default_rng(0).choice(len(entries), min(n, len(entries)), replace=False))
    cache = Path(tempfile.gettempdir()) / f"fgd_probe_{corpus.root.name}_{split}_{n}.pkl"
    if cache.is_file():
        return pickle.loads(cache.read_bytes())
    data = []
    for i in pick:
        e = entries[i]
        s = corpus.load(e["id"])
        data.append(
            {
                "gt": s.motion.astype(np.float64),
                "onsets": onset_times(s.audio, corpus.sample_rate),
                "features": backend.features(backend.codes(s.audio, corpus.sample_rate)),
                "speech_end": int(float(e["speech"][1]) * corpus.fps),
            }
        )
    cache.write_bytes(pickle.dumps(data))
    return data


def generate(backend: ModelBackend, data: list[dict]) -> list[np.ndarray]:
    g, out = backend.generator, []
    for i, d in enumerate(data):
        g.reset(None, 1000 + i)
        q = np.concatenate([g.step(f).positions for f in d["features"]])
        out.append(q[: len(d["gt"])].astype(np.float64))
    return out


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 120
    split = sys.argv[2] if len(sys.argv) > 2 else "val"
    variants = (sys.argv[3] if len(sys.argv) > 3 else "own").split(",")
    corpus = Corpus(paths.data_dir() / "corpus" / "semantic")
    backend = ModelBackend("models", num_threads=2)
    enc = load_motion_encoder("models/fgd_encoder")
    data = load_subset(corpus, backend, split, n)
    real = enc.features(cut_clips([d["gt"] for d in data], enc.cfg.clip_frames, STRIDE))

    def score(motions: list[np.ndarray], name: str) -> None:
        fgd = mm.fgd(real, enc.features(cut_clips(motions, enc.cfg.clip_frames, STRIDE)))
        bc = mm.BeatConsistency(fps=corpus.fps)
        for q, d in zip(motions, data):
            bc.add(q, d["onsets"])
        div = mm.diversity(cut_clips(motions, enc.cfg.clip_frames), num_samples=500, seed=0)
        hands = np.concatenate(motions)[:, BODY:].std(0).mean()
        print(f"  {name:26s} FGD {fgd:6.2f}  BC {bc.score:.4f}  DIV {div:.4f}  hand std {hands:.3f}", flush=True)

    print(f"{split}: {len(data)} utterances")
    score([d["gt"] for d in data], "ground truth")
    g, cfg0 = backend.generator, backend.generator.cfg
    for v in variants:
        tracker = g.templates
        if v == "slot0" and tracker is not None:
            tracker.variant, tracker.onset_frames = "first", 0
        elif v.startswith("g"):
            g.cfg = dataclasses.replace(cfg0, noise_scale=float(v[1:]))
        elif v.startswith("h"):
            g.cfg = dataclasses.replace(cfg0, smooth_hz_hands=float(v[1:]))
        elif v.startswith("b"):
            g.cfg = dataclasses.replace(cfg0, template_blend=float(v[1:]))
        elif v != "own":
            raise SystemExit(f"unknown variant {v!r}")
        g._smooth, g._smooth_radius = smoothing_kernels(g.cfg, g.joints, corpus.fps)
        g._smooth_matrices = {}
        gen = generate(backend, data)
        g.cfg = cfg0
        g._smooth, g._smooth_radius = smoothing_kernels(g.cfg, g.joints, corpus.fps)
        g._smooth_matrices = {}
        if tracker is not None:
            tracker.variant, tracker.onset_frames = cfg0.template_variant, cfg0.template_onset_frames
        score(gen, v)
        if v == "own":
            pairs = list(zip(data, gen))
            cut = [d["speech_end"] for d in data]
            score([np.concatenate([d["gt"][:k], q[k:]]) for (d, q), k in zip(pairs, cut)], "gt speech + gen tail")
            score([np.concatenate([q[:k], d["gt"][k:]]) for (d, q), k in zip(pairs, cut)], "gen speech + gt tail")
            score([np.concatenate([q[:, :BODY], d["gt"][:, BODY:]], 1) for d, q in pairs], "gen body + gt hands")
            score([np.concatenate([d["gt"][:, :BODY], q[:, BODY:]], 1) for d, q in pairs], "gt body + gen hands")


if __name__ == "__main__":
    main()
