"""What a ROS-free stage hands its node besides data: diagnostic levels and log notes.

A stage that decides a node's /diagnostics status returns ``(level, message, values)`` with the
levels here, the integers of ``diagnostic_msgs/DiagnosticStatus.level`` (``robogesture_nodes.common``'s
OK / WARN / ERROR are the same values; test_bridge_runner checks). What the node should log comes
back as :class:`Note` records (``drain_notes()``), which the node writes to its ROS logger: the
library itself never logs on the node's behalf, so the node's log keeps its lines and severities.
"""

from __future__ import annotations

from dataclasses import dataclass

OK, WARN, ERROR = 0, 1, 2
NOTE_LEVELS = ("info", "warn", "error")


@dataclass(frozen=True)
class Note:
    """One line for the node's log: ``level`` one of :data:`NOTE_LEVELS`."""

    level: str
    text: str

    def __post_init__(self) -> None:
        if self.level not in NOTE_LEVELS:
            raise ValueError(f"note level must be one of {NOTE_LEVELS}, got {self.level!r}")


class Notes:
    """A queue of :class:`Note`: ``add`` in the stage, ``drain`` in the node (oldest first)."""

    def __init__(self) -> None:
        self._queue: list[Note] = []

    def add(self, level: str, text: str) -> None:
        self._queue.append(Note(level, text))

    def drain(self) -> list[Note]:
        out, self._queue = self._queue, []
        return out
