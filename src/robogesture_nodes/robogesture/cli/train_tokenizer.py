"""robogesture train-tokenizer [--backend rvq_mel | whisper_rvq] --tts N | --corpus DIR --out DIR [--seed S]"""

from __future__ import annotations

import sys
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser(
        "train-tokenizer",
        help="train an embedded audio tokenizer (rvq_mel: residual k-means over causal log-mel; "
        "whisper_rvq: semantic codebooks over whisper-base encoder states)",
        description="Train the rvq_mel tokenizer from a folder of audio files and/or speech synthesised "
        "with Piper and espeak-ng (varied voices, prosody and augmentation). Writes model.safetensors, "
        "config.json and MODEL_CARD.md to --out.",
    )
    p.add_argument(
        "--backend",
        choices=("rvq_mel", "whisper_rvq"),
        default="rvq_mel",
        help="whisper_rvq fits only its semantic codebooks (--tts speech); the acoustic ones are rvq_mel's",
    )
    p.add_argument(
        "--acoustic",
        type=Path,
        default=None,
        help="whisper_rvq: the rvq_mel tokenizer folder (default: models/tokenizer_rvq)",
    )
    p.add_argument("--corpus", type=Path, default=None, help="folder searched recursively for wav/flac/ogg")
    p.add_argument("--tts", type=int, default=0, metavar="N", help="synthesise N utterances (both TTS engines)")
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default: models/tokenizer_rvq or models/tokenizer_whisper_rvq)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--iters", type=int, default=20, help="Lloyd iterations per k-means stage")
    p.add_argument("--codebooks", type=int, default=8, help="number of residual stages (>= 4)")
    p.add_argument("--codebook-size", type=int, default=256)
    p.add_argument("--n-mels", type=int, default=64)
    p.add_argument("--max-frames", type=int, default=200_000, help="training frames kept (random subset)")
    p.set_defaults(func=run)


def run(args) -> int:
    from robogesture import paths
    from robogesture.audio.tokenizer.rvq_mel import RvqMelConfig
    from robogesture.audio.tokenizer_training.rvq_mel import train

    if args.backend == "whisper_rvq":
        return run_whisper_rvq(args)
    if not args.corpus and args.tts <= 0:
        print("robogesture train-tokenizer: give --corpus DIR and/or --tts N", file=sys.stderr)
        return 2
    if args.corpus and not args.corpus.is_dir():
        print(f"robogesture train-tokenizer: corpus folder not found: {args.corpus}", file=sys.stderr)
        return 2
    if args.codebooks < 4:
        print("robogesture train-tokenizer: use at least 4 codebooks", file=sys.stderr)
        return 2
    out = args.out or paths.models_dir() / "tokenizer_rvq"
    cfg = RvqMelConfig(num_codebooks=args.codebooks, codebook_size=args.codebook_size, n_mels=args.n_mels)
    try:
        train(
            out,
            args.corpus,
            args.tts,
            args.seed,
            cfg,
            iters=args.iters,
            max_frames=args.max_frames,
        )
    except (FileNotFoundError, ValueError, RuntimeError) as exc:
        print(f"robogesture train-tokenizer: {exc}", file=sys.stderr)
        return 1
    return 0


def run_whisper_rvq(args) -> int:
    import os

    from robogesture import paths
    from robogesture.audio.tokenizer.whisper_rvq import WhisperRvqConfig
    from robogesture.audio.tokenizer_training.whisper_rvq import train_whisper_rvq

    if args.tts <= 0 or args.corpus:
        print("robogesture train-tokenizer --backend whisper_rvq: give --tts N (no --corpus)", file=sys.stderr)
        return 2
    out = args.out or paths.models_dir() / "tokenizer_whisper_rvq"
    acoustic = (args.acoustic or paths.models_dir() / "tokenizer_rvq").resolve()
    out.mkdir(parents=True, exist_ok=True)
    rel = os.path.relpath(acoustic, out.resolve())  # the shipped pair stays relocatable
    cfg = WhisperRvqConfig(codebook_size=args.codebook_size, acoustic_model_dir=rel)
    try:
        train_whisper_rvq(
            out,
            args.tts,
            args.seed,
            cfg,
            iters=args.iters,
            max_frames=args.max_frames,
        )
    except (FileNotFoundError, ValueError, RuntimeError) as exc:
        print(f"robogesture train-tokenizer: {exc}", file=sys.stderr)
        return 1
    return 0
