"""Where does a trained generator leave the joint limits? (docs/MODELS.md, "Joint limits")

    python scripts/diagnostics/limit_violations.py MODEL_DIR [UTTERANCES] [CORPUS]

Generates UTTERANCES (default 60) test utterances of CORPUS (default the semantic corpus under
$ROBOGESTURE_DATA, ~/.cache/robogesture) with the streaming stages of MODEL_DIR (aligner/ +
generator/, as `robogesture eval --models` takes it), before any filter, and prints the values
outside config/robot.yaml's limits: per joint, per frame of the chunk, the overshoot in radians,
and how much of the ground truth lies within 0.01 rad of a limit. Diagnostics only: nothing in
the package imports this. Run after `. scripts/env.sh`.
"""

from __future__ import annotations

import os
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from robogesture.data.corpus import Corpus
from robogesture.evaluation.backend import ModelBackend


def main(argv: list[str]) -> int:
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0 if argv else 2
    data = Path(os.environ.get("ROBOGESTURE_DATA", Path.home() / ".cache" / "robogesture"))
    count = int(argv[1]) if len(argv) > 1 else 60
    corpus = Corpus(argv[2] if len(argv) > 2 else data / "corpus" / "semantic")
    backend = ModelBackend(argv[0], num_threads=1)
    joints = backend.generator.joints
    lo, hi = np.array(joints.lower), np.array(joints.upper)
    T = backend.chunk_frames
    entries = corpus.split("test")
    pick = np.random.default_rng(0).choice(len(entries), min(count, len(entries)), replace=False)
    per_joint: Counter = Counter()
    per_frame: Counter = Counter()
    overshoot: list[float] = []
    values = gt_near = 0
    for k in pick:
        sample = corpus.load(entries[k]["id"])
        q = backend.utterance(sample.audio, corpus.sample_rate).raw
        values += q.size
        for f, d in zip(*np.nonzero((q < lo) | (q > hi))):
            per_joint[joints.names[d]] += 1
            per_frame[int(f % T)] += 1
            overshoot.append(float(max(lo[d] - q[f, d], q[f, d] - hi[d])))
        gt_near += int(np.count_nonzero((sample.motion < lo + 0.01) | (sample.motion > hi - 0.01)))
    print(f"{len(overshoot)} of {values} values outside the limits ({len(pick)} test utterances)")
    print("per joint:", ", ".join(f"{n} {c}" for n, c in per_joint.most_common()) or "-")
    print("per frame of the chunk:", ", ".join(f"{f}: {c}" for f, c in sorted(per_frame.items())) or "-")
    if overshoot:
        print(f"overshoot (rad): median {np.median(overshoot):.4f}, max {np.max(overshoot):.4f}")
    print(f"ground-truth values within 0.01 rad of a limit: {gt_near}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
