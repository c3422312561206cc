"""Six frames of a semantic gesture from a pair of models (the README's picture).

    python scripts/diagnostics/gesture_frames.py [MODELS] [--text TEXT] [--word WORD] [--out PNG]

MODELS holds ``aligner/`` and ``generator/`` (default: models/, the shipped pair). The text is spoken
with Piper (seed 0), run offline through the tokenizer the aligner was trained on, the aligner and the
generator (the streaming stages ``robogesture eval`` uses, one utterance seed), and six frames spread
over ``--span`` seconds from the start of ``--word`` are rendered into a 2 x 3 sheet, each labelled
with its time and the word being spoken then. The output is the generator's own motion (before the
safety filter). Prints the sheet's path and the class the semantic head gave the word's chunk.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("models", nargs="?", default="models")
    ap.add_argument("--text", default="Hello everyone! It is so nice to see you all here today.")
    ap.add_argument("--word", default="hello", help="the word whose gesture the frames show")
    ap.add_argument("--span", type=float, default=2.0, help="seconds from the word's start the six frames cover")
    ap.add_argument("--seed", type=int, default=0, help="the utterance's noise seed")
    ap.add_argument("--out", default="docs/img/gesture_frames.png")
    ap.add_argument("--size", default="320x360", help="WIDTHxHEIGHT of one frame")
    args = ap.parse_args(argv)

    from robogesture.aligner_stream import class_names_from
    from robogesture.audio.tts import synthesize
    from robogesture.evaluation.backend import ModelBackend
    from robogesture.models.checkpoint import read_config
    from robogesture.sim.render import Renderer, save_png

    utt = synthesize(args.text, engine="piper", seed=0)
    words = [(str(w), float(a), float(b)) for w, a, b in utt.words]
    hit = [w for w in words if w[0].strip(".,!?").lower() == args.word.lower()]
    if not hit:
        print(
            f"gesture_frames: {args.word!r} is not among the spoken words {[w for w, _, _ in words]}", file=sys.stderr
        )
        return 2
    t_word = hit[0][1]
    backend = ModelBackend(args.models, num_threads=2)
    run = backend.utterance(utt.samples, utt.sample_rate, utterance_seed=args.seed)
    fps = float(backend.aligner.cfg.fps)
    chunk = int(t_word * fps) // backend.chunk_frames
    names = class_names_from(read_config(Path(args.models) / "aligner").get("meta") or {})
    top = int(np.argmax(run.probs[chunk])) if chunk < len(run.probs) else -1
    label = names[top] if names and 0 <= top < len(names) else f"class {top}"

    times = t_word + np.linspace(0.0, args.span, 6)
    idx = np.clip(np.round(times * fps).astype(int), 0, len(run.raw) - 1)

    def spoken(t: float) -> str:
        now = [w for w, a, b in words if a <= t < b]
        return f' "{now[0]}"' if now else ""

    w, h = (int(v) for v in args.size.split("x"))
    # the front view with head room for a raised hand (the MJCF's front camera cuts it off)
    camera = {"lookat": (0.0, 0.0, 1.1), "distance": 1.7, "azimuth": 180.0, "elevation": -6.0}
    renderer = Renderer(w, h, camera=camera, quality="pretty")
    frames = list(renderer.render_frames(run.raw[idx], [f"{t:.2f} s{spoken(t)}" for t in idx / fps]))
    sheet = np.concatenate([np.concatenate(frames[:3], axis=1), np.concatenate(frames[3:], axis=1)], axis=0)
    out = save_png(sheet, args.out)
    print(f"{out}: frames at {', '.join(f'{t:.2f}' for t in idx / fps)} s; {args.word!r} starts at {t_word:.2f} s;")
    print(f"semantic head on its chunk ({chunk}): {label}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
