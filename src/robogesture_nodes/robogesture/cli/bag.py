"""robogesture bag recover DIR [--out OUT]: a bag whose recorder was killed, made whole again."""

from __future__ import annotations

import json
import sys
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser(
        "bag", help="rosbag2 tools (recover an unclosed bag)", description="rosbag2 tools for the recorder's bags."
    )
    tools = p.add_subparsers(dest="tool", metavar="<tool>")
    tools.required = True
    r = tools.add_parser(
        "recover",
        help="rewrite a killed recorder's bag (MCAP without summary, no metadata.yaml)",
        description="Reads DIR's MCAP file record by record, keeps every complete message and "
        "writes them into a new, closed bag (default: DIR_recovered). Prints a JSON summary.",
    )
    r.add_argument("bag", type=Path, help="the bag directory the recorder left")
    r.add_argument("--out", type=Path, help="the new bag directory (must not exist); default DIR_recovered")
    r.set_defaults(func=run_recover)


def run_recover(args) -> int:
    from robogesture.bag_recover import recover

    out = args.out or args.bag.with_name(args.bag.name + "_recovered")
    if not args.bag.is_dir():
        print(f"robogesture bag recover: {args.bag} is not a bag directory", file=sys.stderr)
        return 2
    if out.exists():
        print(f"robogesture bag recover: {out} exists; choose another --out", file=sys.stderr)
        return 2
    try:
        summary = recover(args.bag, out)
    except (FileNotFoundError, ValueError) as exc:
        print(f"robogesture bag recover: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(summary, indent=2))
    return 0
