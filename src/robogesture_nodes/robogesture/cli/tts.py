"""robogesture tts --text "..." --out x.wav [--engine piper|espeak] [--voice V] [prosody options]"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser(
        "tts",
        help="speak text to a wav file plus word times (<out>.words.json)",
        description="Text to speech with word-level times (Piper joe voice or espeak-ng). "
        "Writes OUT (16-bit wav) and OUT with suffix .words.json.",
    )
    p.add_argument("--text", required=True)
    p.add_argument("--out", type=Path, required=True, help="output .wav")
    p.add_argument("--engine", choices=("piper", "espeak"), default="piper")
    p.add_argument("--voice", default=None, help="espeak: en-us, en-gb+f3 ...; piper: path to a .onnx voice")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--rate", type=int, help="espeak words per minute (80..450)")
    p.add_argument("--pitch", type=int, help="espeak pitch 0..99")
    p.add_argument("--pitch-range", type=int, help="espeak pitch range 0..99")
    p.add_argument("--length-scale", type=float, help="piper: > 1 speaks slower")
    p.add_argument("--noise-scale", type=float, help="piper voice variation")
    p.add_argument("--noise-w", type=float, help="piper phoneme-duration variation")
    p.set_defaults(func=run)


def run(args) -> int:
    from robogesture.audio import tts

    names = {
        "espeak": ("rate", "pitch", "pitch_range"),
        "piper": ("length_scale", "noise_scale", "noise_w"),
    }
    prosody = {k: getattr(args, k) for k in names[args.engine] if getattr(args, k) is not None}
    other = [k for e, ks in names.items() if e != args.engine for k in ks if getattr(args, k) is not None]
    if other:
        print(f"robogesture tts: {', '.join(other)} do not apply to --engine {args.engine}", file=sys.stderr)
        return 2
    try:
        utt = tts.synthesize(args.text, engine=args.engine, voice=args.voice, seed=args.seed, **prosody)
    except (ValueError, RuntimeError) as exc:
        print(f"robogesture tts: {exc}", file=sys.stderr)
        return 1
    words_path = args.out.with_suffix(".words.json")
    utt.save(args.out, words_path)
    print(
        json.dumps(
            {
                "wav": str(args.out),
                "words": str(words_path),
                "duration_s": round(utt.duration, 3),
                "n_words": len(utt.words),
                "word_timing": utt.settings.get("word_timing"),
            }
        )
    )
    return 0
