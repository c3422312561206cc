"""robogesture ship --stage1 RUN1 --stage2 RUN2 [--eval REPORT.json] [--out models]

Copies the stage-2 run's exported aligner/ and generator/ into the models folder and writes their
MODEL_CARD.md from the runs' records and the evaluation report (robogesture.models.ship). With
--eval, a pair that leaves the joint limits before the filter, collides after it or falls below
the ground truth's beat consistency is refused (exit 2, models/ untouched) unless --force.
"""

from __future__ import annotations

import sys
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser("ship", help="copy a trained aligner + generator into models/ and write their model cards")
    p.add_argument("--stage1", type=Path, required=True, help="the stage-1 run directory")
    p.add_argument("--stage2", type=Path, required=True, help="the stage-2 run directory (its export is shipped)")
    p.add_argument(
        "--eval",
        dest="eval_report",
        type=Path,
        default=None,
        help="evaluation report of the shipped pair (robogesture eval --out ...json)",
    )
    p.add_argument("--out", type=Path, default=None, help="models folder (default: the project's models/)")
    p.add_argument("--force", action="store_true", help="ship even if the report fails the shipping bars")
    p.add_argument("--reproduce", default="scripts/train_models.sh", help="the command the cards name")
    p.set_defaults(func=run)


def run(args) -> int:
    from robogesture import paths
    from robogesture.models.ship import write_cards

    try:
        out = write_cards(
            args.stage1, args.stage2, args.out or paths.models_dir(), args.eval_report, args.reproduce, args.force
        )
    except (FileNotFoundError, ValueError, KeyError) as exc:
        print(f"robogesture ship: {exc}", file=sys.stderr)
        return 2
    for d in out:
        print(f"wrote {d} (+ MODEL_CARD.md)", file=sys.stderr)
    return 0
