"""Does a trained generator move differently for speech than for silence? (shared/findings)

    python scripts/diagnostics/speech_vs_silence.py [MODEL_DIR] [UTTERANCES] [CORPUS]

For UTTERANCES (default 20) test utterances of CORPUS (default the semantic corpus under
$ROBOGESTURE_DATA, ~/.cache/robogesture), generates with MODEL_DIR's streaming stages (aligner/ +
generator/, default models/): the speech with two noise seeds, and silence of the same length.
Prints the mean arm and hand joint speed of each, and the mean |q| distances speech-silence and
seed-seed. A model that listens moves clearly differently for speech and silence: the
speech-silence distance is well above the seed-seed one. Diagnostics only; run after
`. scripts/env.sh`.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

from robogesture.data.corpus import Corpus
from robogesture.evaluation.backend import ModelBackend


def speed(q: np.ndarray, cols: np.ndarray, fps: float) -> float:
    return float(np.abs(np.diff(q, axis=0))[:, cols].mean() * fps)


def main(argv: list[str]) -> int:
    if argv and argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0
    data = Path(os.environ.get("ROBOGESTURE_DATA", Path.home() / ".cache" / "robogesture"))
    model = Path(argv[0]) if argv else Path("models")
    n = int(argv[1]) if len(argv) > 1 else 20
    corpus = Corpus(Path(argv[2]) if len(argv) > 2 else data / "corpus" / "semantic")
    backend = ModelBackend(model, num_threads=2)
    joints = backend.generator.joints
    hands = np.asarray(joints.hand)
    arms = ~hands & ~np.asarray([j.startswith("waist") for j in joints.names])
    rows = {"speech, seed a": [], "speech, seed b": [], "silence, seed a": []}
    d_sil, d_seed = [], []
    for e in corpus.split("test")[:n]:
        s = corpus.load(e["id"])
        a = backend.utterance(s.audio, corpus.sample_rate, utterance_seed=11).raw
        b = backend.utterance(s.audio, corpus.sample_rate, utterance_seed=22).raw
        z = backend.utterance(np.zeros_like(s.audio), corpus.sample_rate, utterance_seed=11).raw
        for name, q in zip(rows, (a, b, z)):
            rows[name].append((speed(q, arms, corpus.fps), speed(q, hands, corpus.fps)))
        d_sil.append(float(np.abs(a - z).mean()))
        d_seed.append(float(np.abs(a - b).mean()))
    print(f"{model}: {len(d_sil)} test utterances of {corpus.root}")
    for name, vals in rows.items():
        v = np.asarray(vals)
        print(f"  {name:16s} mean joint speed: arms {v[:, 0].mean():.3f} rad/s, hands {v[:, 1].mean():.3f} rad/s")
    print(
        f"  mean |q| difference: speech vs silence {np.mean(d_sil):.4f} rad, "
        f"seed a vs seed b {np.mean(d_seed):.4f} rad "
        f"(ratio {np.mean(d_sil) / max(np.mean(d_seed), 1e-12):.2f})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
