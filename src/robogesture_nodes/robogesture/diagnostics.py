"""What a stage reports on /diagnostics, ROS-free: the levels, rejection counts, changes since the last report.

A node's diagnostics callback returns ``(level, message, values)``
(:class:`robogesture_nodes.common.DiagnosticsPublisher` publishes it). The stages' report classes
(the aligner's, generator's, tokenizer's, listener's and speaker's) build that tuple here, without
ROS: :data:`OK`, :data:`WARN`, :data:`ERROR` and :data:`STALE` are the numbers of
``diagnostic_msgs/DiagnosticStatus``'s levels (bytes there: common.py's constants are the same
numbers), so a report's level goes to the publisher as it is.

- :class:`Rejections`: messages a stage ignored, by reason, and the last one in words;
- :class:`SinceLastReport`: how much counters grew since the previous report (a report is WARN
  or ERROR for what happened since the last one, not forever after);
- :func:`by_key`: a counter dict as one value (``key:count`` pairs in key order).
"""

from __future__ import annotations

from collections.abc import Mapping

OK, WARN, ERROR, STALE = 0, 1, 2, 3
Status = tuple[int, str, dict[str, object]]


def by_key(counts: Mapping[str, object]) -> str:
    """``key:count`` pairs in key order, comma-separated ("" for none)."""
    return ",".join(f"{k}:{v}" for k, v in sorted(counts.items()))


class Rejections:
    """Messages a stage ignored: ``count`` in all, ``by_reason``, and ``last`` (what the last one was)."""

    def __init__(self) -> None:
        self.count = 0
        self.by_reason: dict[str, int] = {}
        self.last = ""

    def add(self, reason: str, what: str) -> str:
        """Count a message ignored for ``reason``; ``what`` says which and why (returned, kept as ``last``)."""
        self.count += 1
        self.by_reason[reason] = self.by_reason.get(reason, 0) + 1
        self.last = what
        return what

    def of(self, reasons: tuple[str, ...]) -> int:
        """How many were ignored for any of ``reasons``."""
        return sum(self.by_reason.get(r, 0) for r in reasons)

    def summary(self) -> str:
        return by_key(self.by_reason)


class SinceLastReport:
    """The growth of named counters between one report and the next (the first: since 0)."""

    def __init__(self, *names: str) -> None:
        self._prev = dict.fromkeys(names, 0)

    def update(self, counters: Mapping[str, int]) -> dict[str, int]:
        """``counters[name]`` minus its value at the previous call, for every name; remembers them."""
        grown = {k: counters[k] - v for k, v in self._prev.items()}
        self._prev = {k: counters[k] for k in self._prev}
        return grown
