"""Where a model's raw motion leaves the joint limits, and which inference step puts it there.

    python scripts/experiments/limit_overshoots.py MODELS_DIR CORPUS [--utterances 60] [--seed 0]

Generates a fixed random subset of the corpus' test split (the evaluation's per-utterance seeds) with
the model as exported, then with its inference smoothing off and with the chunk blend off, and
prints, per variant, the values beyond the 0.05 rad tolerance (per joint) and the largest
overshoot, as JSON. The network's own output (no smoothing, no blend) against the shipped
inference tells whether the model or the post-processing overshoots.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from tqdm import tqdm

from robogesture.data.corpus import Corpus
from robogesture.evaluation.backend import ModelBackend
from robogesture.evaluation.harness import EvalConfig
from robogesture.models.inference import GeneratorStage

TOL = 0.05


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("models")
    p.add_argument("corpus")
    p.add_argument("--utterances", type=int, default=60)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1)
    a = p.parse_args()
    corp = Corpus(a.corpus)
    entries = corp.split("test")
    pick = np.sort(np.random.default_rng(a.seed).choice(len(entries), min(a.utterances, len(entries)), replace=False))
    entries = [entries[i] for i in pick]
    backend = ModelBackend(a.models, num_threads=a.threads)
    variants = {
        "as exported": {},
        "no smoothing": {"smooth_hz": 0.0, "smooth_hz_hands": 0.0},
        "no smoothing, no blend": {"smooth_hz": 0.0, "smooth_hz_hands": 0.0, "blend_frames": 0},
    }
    ecfg = EvalConfig()
    joints = backend.generator.joints
    out = {}
    for name, changes in variants.items():
        backend.generator = GeneratorStage.from_dir(Path(a.models) / "generator", {"num_threads": a.threads, **changes})
        over = []
        for e in tqdm(entries, desc=name, leave=False):
            s = corp.load(e["id"])
            run = backend.utterance(s.audio, corp.sample_rate, utterance_seed=ecfg.utterance_seed(e["id"]))
            over.append(joints.overshoot(run.raw[: len(s.motion)]))
        o = np.concatenate(over)
        beyond = (o > TOL).sum(axis=0)
        out[name] = {
            "frames": len(o),
            "beyond_tolerance": int(beyond.sum()),
            "max_overshoot_rad": round(float(o.max()), 4),
            "by_joint": {n: int(c) for n, c in sorted(zip(joints.names, beyond), key=lambda x: -x[1]) if c},
        }
        print(name, json.dumps(out[name]), flush=True)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
