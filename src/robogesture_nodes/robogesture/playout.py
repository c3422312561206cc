"""Timed playout of safe motion chunks on the audio timeline (ROS-free; used by the mpc_filter node).

A motion chunk is stamped with the audio time ``a`` of its frame 0; frame ``k`` is commanded at its
*playout time* ``a + k / fps + playout_delay``, so speech played with the same delay stays in sync.
:class:`PlayoutScheduler` queues the frames of each (already safety-filtered) chunk and hands out
the frames whose playout time has come (:meth:`PlayoutScheduler.pop_due`), given ``now`` on the same
clock. It never moves a frame in time:

- **Late chunks.** A chunk whose frame 0 playout time is already past when it is pushed is *late*:
  it is counted and its lateness (``now`` minus that time) reported. ``late_policy``
  ``drop_late_frames`` (default) skips the frames that are more than ``max_lag`` past and plays the
  rest at their own times; ``drop_chunk`` drops the whole chunk when its frame 0 is more than
  ``max_lag`` past. Either way no stamp is ever shifted.
- **Gaps.** When no frame is due (the next chunk has not come), nothing is emitted: no held or
  extrapolated frames. The robot side (the g1_bridge watchdog) decides what a gap means.
- **Monotonic stamps.** Emitted stamps strictly increase, at least ``0.5 / fps`` apart: frames of a
  chunk that fall at or before the last queued (or emitted) frame are dropped as ``overlap``.
- **Utterances.** A chunk of a new utterance (other ``utterance_id``, or after an
  ``end_of_utterance`` chunk) preempts the queued frames of the previous one from its own frame 0
  on (``preempted``); earlier queued frames still play.
- **Stale frames.** A due frame is emitted however late the caller polls (scheduling jitter is not
  lateness: the frame keeps its stamp), unless it is more than ``stale_after`` past (the caller
  stalled; a consumer would discard so old a command): then it is dropped as ``stale``.

Velocities of emitted frames are backward differences to the previously emitted frame of the same
utterance when that frame is at most 1.5 frame periods earlier (the velocity of the segment a
linearly interpolating consumer follows towards this frame), else zero.

The class is not thread-safe; a node that pushes from one thread and pops from another holds a lock.

Adaptive playout (:class:`DelayAdapter`, :class:`PlayoutDelays`): the delay each chunk needs is
the time from its frame 0's audio time until its safe frames are ready (the chunk's own second of
audio, any lookahead, tokenizer + aligner + generator + filter). The adapter proposes the p99 of
that over the recent chunks plus a margin, within [minimum, maximum], once enough chunks have been
measured and when it differs from the current delay by at least ``step``; a stall (a hung or
restarted node: needs far above the usual, for a few seconds) is held aside and not learned unless
it lasts or keeps coming back. A new delay is
published with the audio time it takes effect from, and every party (the filter's scheduler, the
speaker playback, the generator's deadlines) applies it from the first utterance that starts
after that time: within an utterance the delay never changes, so speech and motion stay in sync.
An utterance of known audio (the speaker's replies, released ahead of real time) carries its own
delay in its id (robogesture.utterance.ahead_id): that delay wins, and its chunks are not learned
by the adapter of the live path (their need says nothing about live audio's).
"""

from __future__ import annotations

import math
import threading
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from .timing import RollingStats
from .utterance import ahead_delay_of

LATE_POLICIES = ("drop_late_frames", "drop_chunk")


@dataclass(frozen=True)
class PlayoutFrame:
    """One frame to command at ``stamp`` (its playout time)."""

    stamp: float
    q: np.ndarray
    dq: np.ndarray | None  # filled in by pop_due
    utterance_id: str
    chunk_seq: int
    index: int  # frame index within its chunk
    end_of_utterance: bool = False


@dataclass(frozen=True)
class PushResult:
    """What :meth:`PlayoutScheduler.push` did with one chunk."""

    chunk_seq: int
    utterance_id: str
    frames: int
    first_stamp: float  # playout time of the first frame given (frame `skipped`; nan for an empty chunk)
    lateness: float  # s: now - first_stamp (<= 0: on time)
    queued: int
    late_frames: int
    overlap_frames: int
    preempted_frames: int
    new_utterance: bool

    @property
    def late(self) -> bool:
        return self.frames > 0 and self.lateness > 0.0

    @property
    def dropped(self) -> bool:
        return self.frames > 0 and self.queued == 0


OVERLAP_TOL = 1e-4  # s: frames one frame apart (to float rounding) do not overlap


class PlayoutScheduler:
    """Queue of playout frames; see the module docstring for the timing rules.

    Parameters
    ----------
    fps:
        Motion frame rate (frames per second).
    playout_delay:
        Seconds added to the audio time of each frame (>= 0).
    late_policy:
        ``drop_late_frames`` or ``drop_chunk``.
    max_lag:
        Seconds past its playout time a frame of a pushed chunk may be and still be queued (default
        one frame period); older frames of a late chunk are dropped, never shifted.
    stale_after:
        Seconds past its playout time a due frame may be and still be emitted by :meth:`pop_due`
        (default 0.2 s, the g1_bridge's command timeout).
    """

    def __init__(
        self,
        fps: float,
        playout_delay: float,
        late_policy: str = "drop_late_frames",
        max_lag: float | None = None,
        stale_after: float = 0.2,
    ) -> None:
        if not (math.isfinite(fps) and fps > 0):
            raise ValueError(f"fps must be positive, got {fps!r}")
        if not (math.isfinite(playout_delay) and playout_delay >= 0):
            raise ValueError(f"playout_delay must be >= 0 s, got {playout_delay!r}")
        if late_policy not in LATE_POLICIES:
            raise ValueError(f"late_policy must be one of {LATE_POLICIES}, got {late_policy!r}")
        max_lag = 1.0 / fps if max_lag is None else float(max_lag)
        if not (math.isfinite(max_lag) and max_lag >= 0):
            raise ValueError(f"max_lag must be >= 0 s, got {max_lag!r}")
        if not (math.isfinite(stale_after) and stale_after >= 0):
            raise ValueError(f"stale_after must be >= 0 s, got {stale_after!r}")
        self.fps = float(fps)
        self.dt = 1.0 / self.fps
        self.playout_delay = float(playout_delay)
        self.late_policy = late_policy
        self.max_lag = max_lag
        self.stale_after = float(stale_after)
        self._queue: deque[PlayoutFrame] = deque()
        self._utterance: str | None = None
        self._open = False  # an utterance is in progress (no end_of_utterance seen yet)
        self._last_queued: float = -math.inf
        self._last_emitted: PlayoutFrame | None = None
        self.lateness_ms = RollingStats(200)  # lateness of the late chunks
        self.stats: dict[str, float] = {
            "chunks": 0,
            "frames_in": 0,
            "frames_queued": 0,
            "frames_emitted": 0,
            "late_chunks": 0,
            "late_frames": 0,
            "dropped_chunks": 0,
            "overlap_frames": 0,
            "preempted_frames": 0,
            "stale_frames": 0,
            "utterances": 0,
            "max_lateness_ms": 0.0,
            "last_lateness_ms": 0.0,
        }

    # ------------------------------------------------------------------ time
    def playout_time(self, audio_stamp: float, k: int | np.ndarray = 0):
        """Playout time of frame ``k`` of a chunk whose frame 0 has audio time ``audio_stamp``."""
        return audio_stamp + k * self.dt + self.playout_delay

    def is_new_utterance(self, utterance_id: str) -> bool:
        """Whether a chunk with this id starts a new utterance (the filter resets then)."""
        return not self._open or utterance_id != self._utterance

    # ------------------------------------------------------------------ input
    def push(
        self,
        audio_stamp: float,
        frames: np.ndarray,
        now: float,
        utterance_id: str = "",
        seq: int = 0,
        end_of_utterance: bool = False,
        delay: float | None = None,
        skipped: int = 0,
    ) -> PushResult:
        """Queue the frames ``(T, D)`` of one chunk whose frame 0 has audio time ``audio_stamp``.

        ``delay``: the playout delay from this chunk on if it starts a new utterance (else ignored).
        ``skipped``: the chunk's first frames left out (``leading_overlap``: they would overlap what
        plays before); ``frames`` are then its frames ``skipped`` on.

        ``T`` may be 0 for a bare end-of-utterance marker. Raises ``ValueError`` for a non-finite
        stamp or frames that are not a finite 2-D array (the caller validates first).
        """
        Q = np.asarray(frames, dtype=np.float64)
        if Q.ndim != 2:
            raise ValueError(f"frames must be (T, D), got shape {Q.shape}")
        if not (math.isfinite(audio_stamp) and math.isfinite(now)):
            raise ValueError("audio_stamp and now must be finite")
        if Q.size and not np.all(np.isfinite(Q)):
            raise ValueError("frames contain NaN/Inf")
        n = Q.shape[0]
        s = self.stats
        s["chunks"] += 1
        s["frames_in"] += n
        new = self.is_new_utterance(utterance_id)
        if new and delay is not None:  # adaptive playout: a new delay takes effect at an utterance's start
            if not (math.isfinite(delay) and delay >= 0):
                raise ValueError(f"playout delay must be >= 0 s, got {delay!r}")
            self.playout_delay = float(delay)
        first = self.playout_time(audio_stamp, 0) if n else math.nan
        preempted = 0
        if new:
            s["utterances"] += 1
            self._utterance, self._open = utterance_id, True
            if n:
                preempted = self._preempt(first)
        stamps = self.playout_time(audio_stamp, np.arange(skipped, skipped + n)) if n else np.zeros(0)
        first = stamps[0] if n else first
        lateness = now - first if n else 0.0
        keep = np.ones(n, dtype=bool)
        late_frames = overlap = 0
        if n:
            is_overlap = stamps < self._floor() + self.dt - OVERLAP_TOL
            overlap = int(is_overlap.sum())
            keep &= ~is_overlap
            too_late = stamps < now - self.max_lag
            if self.late_policy == "drop_chunk" and lateness > self.max_lag:
                too_late[:] = True
            late_frames = int((too_late & keep).sum())
            keep &= ~too_late
            if lateness > 0:
                s["late_chunks"] += 1
                ms = lateness * 1e3
                self.lateness_ms.add(ms)
                s["last_lateness_ms"] = ms
                s["max_lateness_ms"] = max(s["max_lateness_ms"], ms)
        idx = np.flatnonzero(keep)
        for j, k in enumerate(idx):
            last = end_of_utterance and j == idx.size - 1
            self._queue.append(PlayoutFrame(float(stamps[k]), Q[k].copy(), None, utterance_id, int(seq), int(k), last))
        if idx.size:
            self._last_queued = float(stamps[idx[-1]])
        if end_of_utterance:
            self._open = False
        s["frames_queued"] += idx.size
        s["late_frames"] += late_frames
        s["overlap_frames"] += overlap
        if n and not idx.size:
            s["dropped_chunks"] += 1
        return PushResult(
            int(seq), utterance_id, n, first, lateness, int(idx.size), late_frames, overlap, preempted, new
        )

    def _floor(self, preempt_at: float | None = None) -> float:
        """The last stamp queued or emitted (as it will be once a new utterance preempted the queue
        from ``preempt_at``): a new frame plays a frame after it."""
        last_queued = self._last_queued
        if preempt_at is not None:
            kept = [f.stamp for f in self._queue if f.stamp < preempt_at]
            if len(kept) < len(self._queue):  # _preempt drops frames: the last kept one counts
                last_queued = kept[-1] if kept else -math.inf
        return max(last_queued, self._last_emitted.stamp if self._last_emitted else -math.inf)

    def leading_overlap(self, audio_stamp: float, n: int, utterance_id: str, delay: float | None = None) -> int:
        """How many of a chunk's first frames ``push`` would drop for coming less than a frame after
        what is queued or played (a new utterance: after its preemption), so that the filter can
        start from the frame before (``_start_pose``) and go on to the first frame that plays."""
        if n <= 0:
            return 0
        offset = delay if delay is not None and self.is_new_utterance(utterance_id) else self.playout_delay
        stamps = audio_stamp + np.arange(n) * self.dt + offset
        floor = self._floor(stamps[0] if self.is_new_utterance(utterance_id) else None)
        return int(np.sum(stamps < floor + self.dt - OVERLAP_TOL))

    def _preempt(self, from_stamp: float) -> int:
        """Drop queued frames at or after ``from_stamp`` (a new utterance takes over from there)."""
        kept = [f for f in self._queue if f.stamp < from_stamp]
        dropped = len(self._queue) - len(kept)
        if dropped:
            self._queue = deque(kept)
            self._last_queued = kept[-1].stamp if kept else -math.inf
            self.stats["preempted_frames"] += dropped
        return dropped

    # ------------------------------------------------------------------ output
    def next_due(self) -> float | None:
        """Playout time of the next queued frame (None when nothing is queued)."""
        return self._queue[0].stamp if self._queue else None

    def pop_due(self, now: float) -> list[PlayoutFrame]:
        """The frames whose playout time is <= ``now``, in order, with velocities filled in."""
        out: list[PlayoutFrame] = []
        while self._queue and self._queue[0].stamp <= now:
            f = self._queue.popleft()
            if f.stamp < now - self.stale_after:
                self.stats["stale_frames"] += 1
                continue
            prev = self._last_emitted
            gap = f.stamp - prev.stamp if prev is not None else math.inf
            if prev is not None and prev.utterance_id == f.utterance_id and 0 < gap <= 1.5 * self.dt:
                # stamps near the epoch carry ~0.2 us of rounding: one frame apart means exactly dt
                dq = (f.q - prev.q) / (self.dt if abs(gap - self.dt) < 1e-6 else gap)
            else:
                dq = np.zeros_like(f.q)
            f = replace(f, dq=dq)
            self._last_emitted = f
            out.append(f)
        self.stats["frames_emitted"] += len(out)
        return out

    # ------------------------------------------------------------------ state
    @property
    def pending(self) -> int:
        """Frames queued and not yet emitted."""
        return len(self._queue)

    @property
    def pending_until(self) -> float | None:
        """Playout time of the last queued frame."""
        return self._queue[-1].stamp if self._queue else None

    @property
    def last_emitted(self) -> PlayoutFrame | None:
        return self._last_emitted

    def frame_before(self, t: float) -> PlayoutFrame | None:
        """The frame that will have been commanded last before playout time ``t``: the last queued
        frame stamped before ``t``, else the last emitted one (a new utterance starting at ``t``
        continues from it: what the robot is doing then, not what it is doing now)."""
        before = [f for f in self._queue if f.stamp < t]
        return before[-1] if before else self._last_emitted

    def clear(self) -> int:
        """Drop every queued frame (e.g. on shutdown); returns how many."""
        n = len(self._queue)
        self._queue.clear()
        self._last_queued = -math.inf
        self._open = False
        return n

    def diagnostics(self) -> dict[str, float]:
        d = dict(self.stats)
        lat = self.lateness_ms.summary()
        d.update(lateness_ms_median=lat["median"], lateness_ms_p99=lat["p99"], pending_frames=self.pending)
        return d


class PlayoutDelays:
    """Playout delays by the audio time they take effect from (newest last; thread-safe)."""

    def __init__(self, initial: float, keep: int = 16) -> None:
        if not (math.isfinite(initial) and initial >= 0):
            raise ValueError(f"playout delay must be >= 0 s, got {initial!r}")
        self._entries: deque[tuple[float, float]] = deque([(-math.inf, float(initial))], maxlen=keep)
        self._lock = threading.Lock()

    def set(self, delay: float, effective_from: float) -> bool:
        """Add a delay from audio time ``effective_from`` on; False (ignored) if it is not a finite
        delay >= 0 or not newer than the newest entry."""
        if not (math.isfinite(delay) and delay >= 0 and math.isfinite(effective_from)):
            return False
        with self._lock:
            if effective_from <= self._entries[-1][0]:
                return False
            self._entries.append((float(effective_from), float(delay)))
        return True

    def for_utterance(self, start_stamp: float, utterance_id: str = "") -> float:
        """The delay of an utterance whose first audio time is ``start_stamp``: the one its id
        carries (known audio, :func:`robogesture.utterance.ahead_id`), else the one in effect then."""
        own = ahead_delay_of(utterance_id)
        if own is not None:
            return own
        with self._lock:
            return next((d for t, d in reversed(self._entries) if t <= start_stamp), self._entries[0][1])

    @property
    def latest(self) -> float:
        with self._lock:
            return self._entries[-1][1]


class DelayAdapter:
    """Proposes the playout delay from the measured per-chunk need (ready time - audio time of frame 0).

    A stall is not the chain's need: a chunk whose need is more than ``stall_s`` above the median of
    the window (before ``min_chunks`` are measured: above ``reference``, the initial delay, if
    given) opens a stall episode, held aside. The episode is dropped (``stalls_ignored``) when a
    normal need follows within ``stall_persist_s`` of audio time (a hung or restarted node, a
    one-off hiccup: learning it would raise every later utterance's latency for the next ``window``
    chunks); it is learned (added to the window, ``stalls_learned``) when it lasts longer, or when it
    is the ``stall_recur``-th episode within ``stall_recur_s`` of audio time (stalls that keep coming
    back are the chain's need).

    Fast attack, slow release: a higher target is proposed at once; a lower one only after it has
    been the target for ``release`` chunks in a row, and then the highest target of that stretch. A
    p99 over ``window`` chunks forgets a rare slow chunk within minutes, and a delay that follows it
    down is late at the next one (the 30-minute soak: 2 late chunks of 1565, each after the delay had
    come down); ``release = 0`` follows the target both ways.
    """

    def __init__(
        self,
        margin: float = 0.2,
        minimum: float = 1.0,
        maximum: float = 5.0,
        min_chunks: int = 5,
        window: int = 100,
        step: float = 0.05,
        stall_s: float = 1.0,
        stall_persist_s: float = 10.0,
        stall_recur: int = 3,
        stall_recur_s: float = 60.0,
        reference: float | None = None,
        release: int = 0,
    ) -> None:
        if not (0 <= margin and 0 <= minimum <= maximum and min_chunks >= 1 and window >= min_chunks and step >= 0):
            raise ValueError("DelayAdapter: margin >= 0, 0 <= minimum <= maximum, 1 <= min_chunks <= window, step >= 0")
        if not (stall_s > 0 and stall_persist_s >= 0 and stall_recur >= 1 and stall_recur_s >= 0):
            raise ValueError("DelayAdapter: stall_s > 0, stall_persist_s >= 0, stall_recur >= 1, stall_recur_s >= 0")
        if not (isinstance(release, int) and release >= 0):
            raise ValueError(f"DelayAdapter: release must be an integer >= 0 (chunks), got {release!r}")
        self.release = release
        self._lower: list[float] = []  # targets below the current delay, in a row
        self.margin, self.minimum, self.maximum = float(margin), float(minimum), float(maximum)
        self.min_chunks, self.step = int(min_chunks), float(step)
        self.stall_s, self.stall_persist_s = float(stall_s), float(stall_persist_s)
        self.stall_recur, self.stall_recur_s = int(stall_recur), float(stall_recur_s)
        self.reference = None if reference is None else float(reference)
        self.need: deque[float] = deque(maxlen=int(window))
        self._episode: list[tuple[float, float]] = []  # (audio time, need) of the stall in progress
        self._ignored_at: deque[float] = deque(maxlen=max(1, self.stall_recur))  # audio times of ignored episodes
        self._learning = False  # inside a stall that is being learned
        self.stats = {"stalls_ignored": 0, "stalls_learned": 0, "stall_chunks_ignored": 0}

    def add(self, need_s: float, audio_t: float | None = None) -> None:
        """One chunk's need; ``audio_t`` (the audio time of its frame 0) enables the stall rule."""
        if not math.isfinite(need_s):
            return
        need_s = float(need_s)
        usual = float(np.median(np.asarray(self.need))) if len(self.need) >= self.min_chunks else self.reference
        if audio_t is None or not math.isfinite(audio_t) or usual is None:
            self.need.append(need_s)
            return
        audio_t = float(audio_t)
        if need_s > usual + self.stall_s:
            if self._learning:  # a stall already judged to be the chain's need
                self.need.append(need_s)
                return
            self._episode.append((audio_t, need_s))
            recurring = len(self._episode) == 1 and self._recurs(audio_t)
            if recurring or audio_t - self._episode[0][0] > self.stall_persist_s:
                self._learn_episode()
            return
        self._learning = False
        if self._episode:  # the stall ended soon enough: a fault, not the chain's need
            self.stats["stalls_ignored"] += 1
            self.stats["stall_chunks_ignored"] += len(self._episode)
            self._ignored_at.append(self._episode[0][0])
            self._episode = []
        self.need.append(need_s)

    def _recurs(self, audio_t: float) -> bool:
        """True if ``stall_recur - 1`` ignored episodes began within ``stall_recur_s`` before ``audio_t``."""
        recent = [t for t in self._ignored_at if audio_t - t <= self.stall_recur_s]
        return len(recent) >= self.stall_recur - 1

    def _learn_episode(self) -> None:
        self.stats["stalls_learned"] += 1
        self.need.extend(n for _, n in self._episode)
        self._episode, self._learning = [], True

    @property
    def need_p99(self) -> float | None:
        return float(np.percentile(np.asarray(self.need), 99)) if self.need else None

    def target(self) -> float | None:
        """p99 need + margin, rounded up to 10 ms, within [minimum, maximum] (None: too few chunks)."""
        if len(self.need) < self.min_chunks:
            return None
        t = math.ceil((self.need_p99 + self.margin) * 100.0 - 1e-9) / 100.0
        return min(max(t, self.minimum), self.maximum)

    def propose(self, current: float) -> float | None:
        """A new delay if the target differs from ``current`` by at least ``step``, else None; a lower
        one only once it has been so for ``release`` calls in a row (call once per chunk)."""
        t = self.target()
        if t is None or abs(t - current) < self.step - 1e-9:
            self._lower.clear()
            return None
        if t > current or self.release == 0:
            self._lower.clear()
            return t
        self._lower.append(t)
        if len(self._lower) < self.release:
            return None
        lower = max(self._lower)
        self._lower.clear()
        return lower
