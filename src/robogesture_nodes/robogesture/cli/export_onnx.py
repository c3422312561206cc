"""robogesture export-onnx [--models DIR] [--check]: the ONNX graphs of a trained aligner + generator.

The stages export their graphs on first use and cache them (out/cache/onnx/<fingerprint>/); this
command does it ahead of time (e.g. while building a robot image) and, with --check, runs one
utterance of random codes through both runtimes and prints the largest difference.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser(
        "export-onnx",
        help="export the ONNX Runtime graphs of a trained aligner + generator (cached)",
        description="Export (or find in the cache) the ONNX graphs the onnx runtime runs for DIR/aligner "
        "and DIR/generator; prints their folders as JSON.",
    )
    p.add_argument("--models", type=Path, default=None, help="folder with aligner/ and generator/ (default: models/)")
    p.add_argument("--check", action="store_true", help="compare both runtimes on 6 s of random codes")
    p.set_defaults(func=run)


def run(args) -> int:
    import numpy as np

    from robogesture.models.inference import AlignerStage, GeneratorStage
    from robogesture.paths import models_dir

    root = args.models or models_dir()
    for part in ("aligner", "generator"):
        if not (root / part / "model.safetensors").is_file():
            print(f"export-onnx: no trained {part} in {root / part}", file=sys.stderr)
            return 2
    aligner = AlignerStage.from_dir(root / "aligner", num_threads=1, runtime="onnx")
    generator = GeneratorStage.from_dir(root / "generator", {"runtime": "onnx", "num_threads": 1})
    out = {"aligner": str(aligner._net.directory), "generator": str(generator._onnx.directory)}
    if args.check:
        cfg = aligner.cfg
        codes = np.random.default_rng(0).integers(
            0, cfg.codebook_size, size=(int(6 * cfg.frame_rate), cfg.num_codebooks)
        )
        torch_a = AlignerStage.from_dir(root / "aligner", num_threads=1, runtime="torch")
        torch_g = GeneratorStage.from_dir(root / "generator", {"runtime": "torch", "num_threads": 1})
        chunks = {}
        for name, (a, g) in {"onnx": (aligner, generator), "torch": (torch_a, torch_g)}.items():
            g.reset(utterance_seed=1)
            chunks[name] = np.stack([g.step(f).positions for f in a.push(codes) + a.flush()])
        out["check"] = {
            "chunks": len(chunks["onnx"]),
            "max_abs_diff_rad": float(np.abs(chunks["onnx"] - chunks["torch"]).max()),
        }
    print(json.dumps(out, indent=1))
    return 0
