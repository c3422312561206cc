"""robogesture bench --out FILE.json [--only filter,tokenizer] [--quick]"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser("bench", help="measure per-stage latency (median, p99), write JSON")
    p.add_argument("--out", type=Path, default=None, help="JSON output file (default: print)")
    p.add_argument("--only", default="", help="comma-separated components (default: all)")
    p.add_argument("--quick", action="store_true", help="fewer repetitions (smoke run)")
    p.add_argument(
        "--generators",
        default=None,
        metavar="NAME=DIR,...",
        help="generator component: also time these exported generators side by side (e.g. v1=...,v3=...)",
    )
    p.set_defaults(func=run)


def run(args) -> int:
    import os

    from robogesture import benchmarks

    names = [n.strip() for n in args.only.split(",") if n.strip()] or None
    if args.generators:
        os.environ["ROBOGESTURE_BENCH_GENERATORS"] = args.generators
    try:
        result = benchmarks.run(names, quick=args.quick)
    except ValueError as exc:
        print(f"robogesture bench: {exc}", file=sys.stderr)
        return 2
    text = json.dumps(result, indent=2)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")
        print(f"wrote {args.out}", file=sys.stderr)
    else:
        print(text)
    return 0
