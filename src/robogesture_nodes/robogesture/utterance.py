"""Utterances on a stream of messages (ROS-free): which one a message belongs to, order, gaps, the end.

Every stream message carries an ``utterance_id`` and a sequence number that starts at 0 with each
utterance (AudioChunk.seq from the speaker, AudioTokens.seq, AlignerFeatures.chunk_seq,
MotionChunk.seq). The aligner, generator and mpc_filter nodes judge each message they accept with
one :class:`UtteranceTracker`:

- **New utterance.** A message starts one when its id differs from the utterance in progress, or
  when that utterance has ended (an ``end_of_utterance`` message was accepted, or the node lost
  track of its state: :meth:`UtteranceTracker.end`).
- **Order and duplicates.** Within an utterance the sequence number must increase: a repeated
  one (a duplicate) or an earlier one is rejected as ``out_of_order``; the state does not change.
- **Gaps.** A sequence number more than one above the last accepted one (or above 0 at the start
  of an utterance) means messages were lost or rejected: :attr:`Arrival.missing` says how many.
  The aligner also measures gaps on the audio timeline (:class:`FrameTimeline`): its messages hold
  any number of token frames, so the stamps, not the sequence numbers, say how many frames are
  missing, and those are bridged by holding the last frame, up to a limit.
- **End of utterance.** An accepted ``end_of_utterance`` message ends it; the next message starts
  a new one even under the same id. An empty end marker (no frames, ``end_of_utterance``) ends the
  utterance in progress; one that would start an utterance ends nothing (:attr:`Arrival.new`: the
  generator drops it).

Judging and changing the state are separate steps: :meth:`UtteranceTracker.arrive` says where a
message falls without changing anything, :meth:`UtteranceTracker.check_order` rejects it if it is
out of order, and only once the node has handled it does :meth:`UtteranceTracker.accept` record it
(a message that fails on the way, e.g. in the safety filter, leaves the state as it was;
:meth:`UtteranceTracker.start` begins the utterance before the work where a node resets its stage
first).

**Joining an utterance in flight.** A stage restarted while an utterance is in flight (killed, or
hung and killed by the supervisor) first sees that utterance at a later seq, and numbers its own
output from 0 again: under the same id the nodes after it, which still hold the utterance's
earlier messages, would reject that output as out of order until the next utterance, and the robot
would wait for it (up to an utterance plus the playout delay). :class:`JoinNamer` gives the rest
of such an utterance the id ``<id>~join<seq>``, a new utterance for everyone downstream, so the
stream comes back with the restarted stage's first chunk. Only the first utterance a node sees is
ever renamed: later ones start at seq 0 unless their first message was lost, which is not a join.
:func:`base_id` strips the suffix where an id keys what was announced for the utterance (a reply's
style, its words).

**Known audio carries its playout delay.** The speaker releases a reply's audio ahead of real time
and gives the reply a playout delay of its own (what its first chunk needs, not the live path's):
its id is ``<id>~ahead<ms>`` (:func:`ahead_id`, :func:`ahead_delay_of`), which every party that
plays or times the utterance reads (robogesture.playout.PlayoutDelays.for_utterance); :func:`base_id`
strips it too.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

JOIN = "~join"
AHEAD = "~ahead"
MAX_AHEAD_DELAY_S = 10.0
_AHEAD_RE = re.compile(r"~ahead(\d{1,6})(?=~|$)")
_SUFFIX_RE = re.compile(r"~ahead\d{1,6}(?=~|$)|~join")


class InputRejected(ValueError):
    """A message a node refuses: ``reason`` is the short key counted on /diagnostics, the text says why."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(detail)
        self.reason = reason


def base_id(utterance_id: str) -> str:
    """The id an utterance was announced under: without its ``~ahead<ms>`` and ``~join<seq>`` suffixes."""
    return _SUFFIX_RE.split(utterance_id, 1)[0]


def ahead_id(utterance_id: str, delay_s: float) -> str:
    """``utterance_id`` tagged with its own playout delay (``<id>~ahead<ms>``): known audio, released
    ahead of real time (the speaker's replies). Every stage passes the id on unchanged, so each party
    that plays or times the utterance (tokenizer playback, generator deadlines, mpc_filter playout)
    reads the same delay from the id itself, with no race against another topic."""
    if not (math.isfinite(delay_s) and 0 <= delay_s <= MAX_AHEAD_DELAY_S):
        raise ValueError(f"an utterance's own playout delay must be in [0, {MAX_AHEAD_DELAY_S:g}] s, got {delay_s!r}")
    return f"{base_id(utterance_id)}{AHEAD}{int(round(delay_s * 1e3))}"


def ahead_delay_of(utterance_id: str) -> float | None:
    """The playout delay an id carries (:func:`ahead_id`), in s; None for an untagged id."""
    m = _AHEAD_RE.search(utterance_id or "")
    if m is None:
        return None
    d = int(m.group(1)) / 1e3
    return d if d <= MAX_AHEAD_DELAY_S else None


class JoinNamer:
    """Names the utterance a freshly started node meets in flight (see the module doc)."""

    def __init__(self) -> None:
        self._first: str | None = None  # the first utterance id seen
        self._name: str | None = None  # ... and the name it goes on under
        self.joins = 0

    def name(self, utterance_id: str, seq: int) -> str:
        if self._first is None:
            self._first = utterance_id
            self._name = utterance_id if int(seq) <= 0 else f"{utterance_id}{JOIN}{int(seq)}"
            self.joins += int(self._name != utterance_id)
        return self._name if utterance_id == self._first else utterance_id


@dataclass(frozen=True)
class Arrival:
    """Where one message falls (:meth:`UtteranceTracker.arrive`)."""

    utterance_id: str  # the id it goes on under (``<id>~join<seq>`` for the rest of one joined in flight)
    seq: int
    new: bool  # it starts a new utterance
    last_seq: int | None  # the last seq accepted in the utterance in progress (None: none, or new)
    missing: int  # sequence numbers skipped before it: lost or rejected messages

    @property
    def in_order(self) -> bool:
        return self.new or self.last_seq is None or self.seq > self.last_seq

    @property
    def duplicate(self) -> bool:
        return not self.new and self.seq == self.last_seq


class UtteranceTracker:
    """The utterance a node's input stream is in; new utterances, order, gaps, the end (module doc).

    ``join``: name the rest of an utterance met in flight ``<id>~join<seq>`` (:class:`JoinNamer`);
    the tokenizer, aligner and generator do, the mpc_filter (the last stage) does not need to.
    """

    def __init__(self, join: bool = True) -> None:
        self.joiner = JoinNamer() if join else None
        self.utterance_id: str | None = None
        self.ended = True  # no utterance in progress
        self.last_seq: int | None = None
        self.stats = {"utterances": 0, "out_of_order": 0, "duplicates": 0, "missing": 0}

    @property
    def joins(self) -> int:
        return self.joiner.joins if self.joiner is not None else 0

    def arrive(self, utterance_id: str, seq: int) -> Arrival:
        """Where a message with this id and seq falls; changes nothing but the join name."""
        seq = int(seq)
        name = self.joiner.name(str(utterance_id), seq) if self.joiner is not None else str(utterance_id)
        new = name != self.utterance_id or self.ended
        last = None if new else self.last_seq
        expected = 0 if last is None else last + 1
        return Arrival(name, seq, new, last, max(0, seq - expected))

    def check_order(self, arrival: Arrival) -> None:
        """Raise InputRejected("out_of_order") for a seq that does not increase within the utterance."""
        if not arrival.in_order:
            self.stats["out_of_order"] += 1
            self.stats["duplicates"] += int(arrival.duplicate)
            raise InputRejected("out_of_order", f"seq {arrival.seq} after seq {arrival.last_seq}")

    def start(self, arrival: Arrival) -> None:
        """Begin the utterance ``arrival`` starts (nothing accepted in it yet)."""
        self.utterance_id, self.ended, self.last_seq = arrival.utterance_id, False, None
        self.stats["utterances"] += 1

    def accept(self, arrival: Arrival, end_of_utterance: bool = False) -> None:
        """Record a handled message (starting its utterance if :meth:`start` was not called)."""
        if arrival.new and (self.ended or self.utterance_id != arrival.utterance_id):
            self.start(arrival)
        self.stats["missing"] += arrival.missing
        self.last_seq = arrival.seq
        self.ended = bool(end_of_utterance)

    def end(self) -> None:
        """The utterance in progress is over (or its state unknown): the next message starts afresh."""
        self.ended = True

    @property
    def in_progress(self) -> str | None:
        """The id of the utterance in progress, None when there is none."""
        return None if self.ended else self.utterance_id


class FrameTimeline:
    """One utterance's frames on the audio timeline: where the next one is due, and the gaps.

    The utterance starts at audio time ``t0`` (its first frame's stamp); after ``frames`` frames at
    ``frame_rate`` the next message is due at ``t0 + frames / frame_rate``. A message stamped later
    follows a gap of whole frames (:meth:`missing`); :meth:`append` bridges it by repeating the last
    frame, so later frames keep their audio time. A message stamped earlier overlaps frames already
    received (rejected: ``overlap``); a gap longer than ``max_gap_s`` is too long to bridge
    (:meth:`too_long`: the utterance ends and a new one starts from that message). A stamp of 0
    (unknown) never counts as a gap.
    """

    def __init__(self, frame_rate: float, max_gap_s: float) -> None:
        if not (math.isfinite(frame_rate) and frame_rate > 0):
            raise ValueError(f"frame_rate must be > 0, got {frame_rate!r}")
        if not max_gap_s >= 0:
            raise ValueError(f"max_gap_s must be >= 0, got {max_gap_s!r}")
        self.frame_rate = float(frame_rate)
        self.max_gap_s = float(max_gap_s)
        self.start(0.0)

    def start(self, t0: float) -> None:
        self.t0 = float(t0)  # audio time of the utterance's first frame
        self.frames = 0  # frames so far, held ones included
        self._last: np.ndarray | None = None

    def missing(self, stamp: float) -> int:
        """Frames missing before a message whose first frame has audio time ``stamp``; InputRejected
        ("overlap") when it starts before the end of the frames received."""
        if stamp <= 0:
            return 0
        n = int(round((stamp - (self.t0 + self.frames / self.frame_rate)) * self.frame_rate))
        if n < 0:
            raise InputRejected("overlap", f"starts {-n} frame(s) before the end of the frames received")
        return n

    def too_long(self, missing: int) -> bool:
        return missing / self.frame_rate > self.max_gap_s

    def append(self, frames: np.ndarray, missing: int = 0) -> tuple[np.ndarray, int]:
        """``frames`` (n, ...) after ``missing`` held copies of the last frame (none before the
        first frame); returns them and how many were held."""
        held = missing if missing > 0 and self._last is not None else 0
        if held:
            frames = np.concatenate([np.repeat(self._last[None], held, axis=0), frames])
        if len(frames):
            self.frames += len(frames)
            self._last = frames[-1].copy()
        return frames, held
