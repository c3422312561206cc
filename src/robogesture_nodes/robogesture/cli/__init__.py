"""The offline ``robogesture`` command line: ``robogesture <subcommand> [options]``.

Each subcommand is a module in this package exposing ``add_parser(subparsers)`` (which registers its
parser and sets ``func``) and is listed in ``SUBCOMMANDS``. Modules are imported lazily so that
``robogesture --help`` stays fast and one broken optional dependency does not break every command.

What a subcommand reports is its output (print); what the library says while it works (``logging``
under ``robogesture``, INFO and up) goes to stderr as plain lines, set up by :func:`main`.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

# subcommand name -> module (relative to this package) defining add_parser(subparsers)
SUBCOMMANDS: dict[str, str] = {
    "bag": ".bag",
    "bench": ".bench",
    "eval": ".eval",
    "export-onnx": ".export_onnx",
    "gestures": ".gestures",
    "render": ".render",
    "ship": ".ship",
    "synth": ".synth",
    "train": ".train",
    "train-tokenizer": ".train_tokenizer",
    "tts": ".tts",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="robogesture", description="RoboGesture offline tools (synth, train, eval, bench, render, ...)"
    )
    sub = parser.add_subparsers(dest="command", metavar="<subcommand>")
    sub.required = True
    for name, module in SUBCOMMANDS.items():
        try:
            importlib.import_module(module, __name__).add_parser(sub)
        except ImportError as exc:  # keep the other subcommands usable
            p = sub.add_parser(name, help=f"(unavailable: {exc})")
            p.set_defaults(func=lambda args, _e=exc: _unavailable(_e))
    return parser


def _unavailable(exc: Exception) -> int:
    print(f"robogesture: this subcommand cannot run: {exc}", file=sys.stderr)
    return 2


class _StderrHandler(logging.StreamHandler):
    """Writes to ``sys.stderr`` as it is when a record comes (a redirect or a test's capture included)."""

    def emit(self, record: logging.LogRecord) -> None:
        self.stream = sys.stderr
        super().emit(record)


def log_to_stderr() -> None:
    """The library's log records (``robogesture.*``, INFO and up) on stderr, one plain line each.

    Only the ``robogesture`` logger gets the handler, so other packages' INFO chatter stays off; calling
    this again (the CLI run twice in one process) adds no second handler.
    """
    logger = logging.getLogger("robogesture")
    logger.setLevel(logging.INFO)
    if not any(isinstance(h, _StderrHandler) for h in logger.handlers):
        handler = _StderrHandler()
        handler.setFormatter(logging.Formatter("%(message)s"))
        logger.addHandler(handler)


def main(argv: list[str] | None = None) -> int:
    log_to_stderr()
    args = build_parser().parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # the command line, for the records
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
