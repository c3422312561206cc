"""robogesture synth --corpus semantic|beat --hours H --out DIR --seed S [--workers N]
robogesture synth --corpus semantic --indices N --splits test,val --out DIR --seed S   (a full corpus' test + val)"""

from __future__ import annotations

import shlex
import sys
import time
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser("synth", help="synthesize a semi-synthetic audio-motion corpus (semantic- or beat-centric)")
    p.add_argument("--corpus", choices=("semantic", "beat"), required=True, help="semantic-centric or beat-centric")
    p.add_argument("--hours", type=float, default=None, help="target audio duration in hours")
    p.add_argument(
        "--indices",
        type=int,
        default=None,
        help="make samples 0..N-1 instead of an hours target (a full corpus' meta.json 'indices')",
    )
    p.add_argument(
        "--splits",
        default=None,
        help="comma-separated splits to make (e.g. test,val; needs --indices); others are skipped",
    )
    p.add_argument("--out", type=Path, required=True, help="output corpus folder (replaced)")
    p.add_argument("--seed", type=int, default=0, help="corpus seed (sample i depends only on seed, kind, i)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: config/synth.yaml, 2)")
    p.add_argument("--config", type=Path, default=None, help="pipeline config (default config/synth.yaml)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    from robogesture.data.pipeline import load_synth_config
    from robogesture.data.synth import synthesize_corpus

    try:
        cfg = load_synth_config(args.config)
    except (OSError, ValueError) as exc:
        print(f"robogesture synth: cannot read the config: {exc}", file=sys.stderr)
        return 2
    if args.indices is None and not (args.hours is not None and args.hours > 0):
        print("robogesture synth: --hours must be positive (or give --indices)", file=sys.stderr)
        return 2
    splits = None
    if args.splits:
        splits = tuple(x.strip() for x in args.splits.split(",") if x.strip())
        known = set(cfg["splits"]["ratios"])
        if not splits or not set(splits) <= known:
            print(f"robogesture synth: --splits must name splits of {sorted(known)}", file=sys.stderr)
            return 2
        if args.indices is None:
            print("robogesture synth: --splits needs --indices (the full corpus' index range)", file=sys.stderr)
            return 2
    command = "robogesture synth " + " ".join(shlex.quote(a) for a in sys.argv[2:]) if len(sys.argv) > 2 else ""
    if not command:
        command = f"robogesture synth --corpus {args.corpus} --hours {args.hours} --out {args.out} --seed {args.seed}"
    t0 = time.perf_counter()
    try:
        s = synthesize_corpus(
            args.corpus,
            args.hours,
            args.out,
            seed=args.seed,
            workers=args.workers,
            config=cfg,
            progress=not args.no_progress,
            command=command,
            indices=args.indices,
            only_splits=splits,
        )
    except (ValueError, RuntimeError) as exc:
        print(f"robogesture synth: {exc}", file=sys.stderr)
        return 1
    wall = time.perf_counter() - t0
    hist = s["class_histogram"]
    top = sorted(hist.items(), key=lambda kv: -kv[1])
    print(f"corpus {args.out} ({args.corpus}, seed {args.seed})")
    print(
        f"  audio {s['hours']:.3f} h (speech {s['speech_hours']:.3f} h) in {s['utterances']} utterances; "
        f"by split: "
        + ", ".join(f"{k} {v:.3f} h / {s['utterances_by_split'][k]}" for k, v in s["hours_by_split"].items())
    )
    print(
        f"  indices 0..{s['indices'] - 1}"
        + (f" ({s['skipped_other_splits']} of other splits skipped)" if splits else "")
    )
    print(
        f"  engines: {s['engines']}; rejected: {sum(s['failures'].values())} {s['failures']}; "
        f"dropped tags: {s['dropped_tags']}"
    )
    if args.corpus == "semantic":
        print(
            f"  gestures: {s['gestures']} over {s['classes_used']}/{len(hist)} classes; most: "
            + ", ".join(f"{n} {c}" for n, c in top[:5])
            + "; least: "
            + ", ".join(f"{n} {c}" for n, c in top[-5:])
        )
    print(
        f"  collision frames: before filter {s['collision_frames_before']} ({s['collision_pct_before']:.2f} %), "
        f"after {s['collision_frames_after']} ({s['collision_pct_after']:.2f} %) of {s['frames']} frames; "
        f"filter: {s['filter']}"
    )
    print(
        f"  wall {wall:.0f} s with {s['workers']} workers: "
        f"{s['audio_hours_per_wall_hour']:.2f} audio hours per wall hour "
        f"(1 h of audio in {60 / max(s['audio_hours_per_wall_hour'], 1e-9):.1f} min)"
    )
    return 0
