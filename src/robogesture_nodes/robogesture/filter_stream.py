"""The mpc_filter node's stream logic (ROS-free): motion chunks -> safety filter -> timed playout.

:class:`FilterStream` takes each MotionChunk's content from the node:

1. **Input checks** (:meth:`FilterStream.frames_of`): fps, joint names (mapped onto the config
   order), shape, finite values, a stamp, and frame 0 at most ``max_lead`` s ahead; a bad chunk is
   rejected with its reason, nothing else changes.
2. **Utterances** (:class:`robogesture.utterance.UtteranceTracker`, without join names: nothing
   follows this stage): a chunk of a new utterance (another id, or after an ``end_of_utterance``)
   resets the filter to its start pose (:func:`choose_start_pose`); within an utterance a seq
   that does not increase is rejected (``out_of_order``). A new utterance whose first frames would
   play less than a frame after the previous one's skips them before the filter
   (``PlayoutScheduler.leading_overlap``): the filter goes from the frame before to the first
   frame that plays.
3. **Filter and playout**: the frames are filtered in one streaming ``filter_chunk`` call,
   continuing from the previous chunk's last safe frame, and queued on the
   :class:`robogesture.playout.PlayoutScheduler` (frame k at audio time + k / fps + the
   utterance's playout delay; late chunks reported, never shifted). A filter failure rejects the
   chunk (``filter_error``) and resets the filter.
4. **Adaptive playout** (:class:`robogesture.playout.DelayAdapter`): each chunk's need (ready time
   - audio time of frame 0) is measured; with ``adaptive_playout`` a new delay applies from the
   next utterance that starts after it was proposed (the node publishes it). A reply ahead of real
   time (its own delay in its id) is not learned there: a second adapter learns the need of each
   such reply's first chunk (and of any of its chunks that was late) and proposes the delay for
   the next replies (``on_ahead_delay``; the node publishes it on /pipeline/ahead_delay for the
   speaker).

:class:`PlayoutThread` publishes each due frame the moment its time comes, in a thread of its own
that does not wait for the executor, so filtering the next chunk (tens of ms) does not delay the
current one. ``clock()`` is the stamps' clock (the ROS clock in the node), passed in everywhere.
"""

from __future__ import annotations

import dataclasses
import math
import os
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from robogesture.collision import CollisionModel
from robogesture.node_params import MpcFilterParams
from robogesture.playout import DelayAdapter, PlayoutDelays, PlayoutFrame, PlayoutScheduler, PushResult
from robogesture.robot import JointOrder, RobotConfig
from robogesture.safety import FilterConfig, SafetyFilter, collision_frames
from robogesture.safety.filter import FALLBACK_TAGS
from robogesture.timing import RollingStats, summarize_ms
from robogesture.utterance import InputRejected, UtteranceTracker, ahead_delay_of

MARGINS = ("dist_th", "activation_margin")


def _ignore(_: str) -> None:
    pass


def choose_start_pose(
    ahead: PlayoutFrame | None,
    last_emitted: PlayoutFrame | None,
    t0: float,
    continue_within: float,
    measured: np.ndarray | None,
    rest: np.ndarray,
) -> np.ndarray:
    """Where the filter starts a new utterance whose frame 0 plays at ``t0`` (reset_pose measured).

    ``ahead``: the frame commanded last before ``t0`` (``PlayoutScheduler.frame_before``). It is the
    start when it is still to come, or played at most ``continue_within`` (the bridge's command
    timeout) before ``t0``: back-to-back replies, the robot still follows that motion and the pose
    measured now lags it, so starting there would jump. Else the measured pose (``measured``: a
    fresh /joint_states, or None), else the last commanded frame, else the rest pose."""
    if ahead is not None and (ahead is not last_emitted or t0 - ahead.stamp <= continue_within):
        return ahead.q
    if measured is not None:
        return measured
    if ahead is not None:
        return ahead.q
    return rest


def filter_config_of(p: MpcFilterParams, cfg: RobotConfig) -> tuple[FilterConfig, FilterConfig]:
    """(filter.yaml's config, the config the node runs: robot.yaml's velocity caps and the margin
    parameters on top); ValueError naming the parameters when the margins do not fit."""
    base = FilterConfig.load(p.filter_config or None)
    config = dataclasses.replace(base, velocity_caps=True) if p.velocity_caps else base
    if p.filter_overrides():
        try:
            config = config.with_overrides(**p.filter_overrides())
            config.check_against(cfg)
        except ValueError as exc:
            raise ValueError(f"parameters dist_th / activation_margin: {exc}") from None
    return base, config


@dataclass(frozen=True)
class Filtered:
    """What :meth:`FilterStream.push` did with one chunk."""

    playout: PushResult
    new_delay: float | None  # adaptive playout: a new delay from the next utterance on (to publish)


class FilterStream:
    """Validation, utterances, filter and playout queue of the mpc_filter node (module doc).

    ``clock()``: the stamps' clock (s); ``wall()``: wall time, for the processing latency against
    ``arrival(audio_time)``, the wall time the tokenizer had the audio up to then (or None).
    ``lock`` guards the scheduler: the playout thread pops from it while chunks are pushed.
    """

    def __init__(
        self,
        p: MpcFilterParams,
        cfg: RobotConfig,
        clock: Callable[[], float],
        wall: Callable[[], float] = time.time,
        arrival: Callable[[float], float | None] = lambda t: None,
    ) -> None:
        self.p, self.cfg, self.clock, self.wall, self.arrival = p, cfg, clock, wall, arrival
        self.filter_yaml, filter_config = filter_config_of(p, cfg)  # filter.yaml's: what margins < 0 go back to
        self.collision = CollisionModel(cfg)
        self.filter = SafetyFilter(filter_config, self.collision)
        self.sched = PlayoutScheduler(cfg.fps, p.playout_delay, p.late_policy, p.max_lag, p.stale_after)
        self.delays = PlayoutDelays(p.playout_delay)
        self.adapter = DelayAdapter(
            p.playout_margin,
            p.playout_min,
            p.playout_max,
            p.adapt_after,
            stall_s=p.playout_stall_s,
            reference=p.playout_delay,
            release=p.playout_release,
        )
        # replies ahead of real time (their delay in their id): what their first chunk needs, proposed to
        # the speaker (the first chunk of each, and any later one that was late, are learned)
        self.ahead_adapter = DelayAdapter(
            p.ahead_margin, p.ahead_min, p.playout_max, p.ahead_adapt_after, window=50, release=p.ahead_release
        )
        self.ahead_proposed: float | None = None
        self.on_ahead_delay: Callable[[float], None] = lambda d: None  # a new delay for replies ahead
        self.continue_within = p.stale_after  # s: a new utterance this close after the last frame continues it
        self.tracker = UtteranceTracker(join=False)
        self.order = JointOrder(cfg.joint_names)  # /gesture/motion_raw: the model's joint names
        self.lock = threading.Lock()
        self.on_queued: Callable[[], None] = lambda: None  # frames were queued (wakes the playout thread)
        self.on_delay: Callable[[float, float], None] = lambda d, t: None  # a new delay d from audio time t on
        self.q_meas: np.ndarray | None = None
        self.meas_at: float | None = None
        self.delay_changes = 0
        self.stats: dict[str, float] = {
            "chunks_accepted": 0,
            "filter_frames": 0,
            "raw_collision_frames": 0,
            "collision_frames_prevented": 0,
            "collision_frames_after": 0,
            "filter_errors": 0,
            "resets": 0,
            "ahead_late_chunks": 0,  # known audio (its own delay): chunks late all the same
        }
        self.fallbacks: dict[str, int] = {}
        self.filter_status: dict[str, int] = {}
        self.filter_ms = RollingStats(900)  # per frame
        self.chunk_ms = RollingStats(100)  # whole chunk
        self.latency_ms = RollingStats(100)  # tokenizer receipt of the chunk's last audio -> safe frames ready
        self.audio_lag_ms = RollingStats(100)  # ready - audio time of the chunk's end
        self.ahead_need_ms = RollingStats(100)  # known audio: safe frames ready - audio time of frame 0
        self.headroom_ms: deque[float] = deque(maxlen=100)  # playout time of frame 0 - ready

    # ------------------------------------------------------------------ parameters
    def set_margins(self, p: MpcFilterParams) -> str | None:
        """Run-time dist_th / activation_margin (< 0 = filter.yaml's), used from the next chunk;
        returns why not when they do not fit (the filter keeps its margins)."""
        margins = {n: getattr(self.filter_yaml, n) for n in MARGINS}
        margins.update(p.filter_overrides())
        try:
            config = self.filter.config.with_overrides(**margins)
            config.check_against(self.cfg)
        except ValueError as exc:  # FilterConfigError
            return f"dist_th {margins['dist_th']:g}, activation_margin {margins['activation_margin']:g}: {exc}"
        self.filter.config = config
        return None

    # ------------------------------------------------------------------ input
    def measured(self, q: np.ndarray, now: float) -> None:
        """The measured pose (/joint_states) at ``now``."""
        self.q_meas, self.meas_at = q, now

    def frames_of(
        self, fps: float, joint_names, positions, frames: int, end_of_utterance: bool, stamp: float, now: float
    ) -> np.ndarray:
        """A chunk's frames (T, D) in config order (its joint names in any order), or InputRejected."""
        fps = float(fps)
        if not (math.isfinite(fps) and abs(fps - self.cfg.fps) < 1e-3):
            raise InputRejected("fps", f"fps {fps} differs from robot.yaml motion.fps {self.cfg.fps}")
        try:
            perm = self.order.indices(list(joint_names))
        except ValueError as exc:
            raise InputRejected("joint_names", str(exc)) from None
        d = len(self.cfg.joint_names)
        pos = np.asarray(positions, dtype=np.float64)
        frames = int(frames)
        if pos.size != frames * d:
            raise InputRejected("shape", f"{pos.size} positions for {frames} frames x {d} joints")
        if frames == 0 and not end_of_utterance:
            raise InputRejected("shape", "empty chunk without end_of_utterance")
        Q = pos.reshape(frames, d)
        if perm is not None:
            Q = Q[:, perm]
        bad = ~np.isfinite(Q)
        if bad.any():
            rows = np.flatnonzero(bad.any(axis=1))
            raise InputRejected("nonfinite", f"NaN/Inf in {int(bad.sum())} values (frames {rows[:5].tolist()})")
        if stamp <= 0:
            raise InputRejected("stamp", "header.stamp is zero: chunks must carry the audio time of frame 0")
        lead = self.sched.playout_time(stamp) - now
        if lead > self.p.max_lead:
            raise InputRejected("future", f"frame 0 would play {lead:.1f} s from now (max_lead {self.p.max_lead} s)")
        return Q

    def start_pose(self, now: float, stamp: float, delay: float) -> np.ndarray:
        """The filter's start for a new utterance whose frame 0 has audio time ``stamp`` and plays
        with its own ``delay``: :func:`choose_start_pose` (measured), or robot.yaml's rest pose."""
        if self.p.reset_pose != "measured":
            return self.cfg.rest
        t0 = stamp + delay
        with self.lock:
            ahead = self.sched.frame_before(t0)
            last = self.sched.last_emitted
        fresh = self.q_meas is not None and self.meas_at is not None and now - self.meas_at <= self.p.measured_timeout
        return choose_start_pose(ahead, last, t0, self.continue_within, self.q_meas if fresh else None, self.cfg.rest)

    def push(
        self, utterance_id: str, seq: int, Q: np.ndarray, stamp: float, end_of_utterance: bool, now: float
    ) -> Filtered:
        """Filter one checked chunk (frame 0 at audio time ``stamp``, received at ``now``) and queue
        its safe frames. Raises InputRejected (out_of_order, filter_error)."""
        arrival = self.tracker.arrive(utterance_id, seq)
        self.tracker.check_order(arrival)
        new = arrival.new
        # the delay this chunk plays with if it starts an utterance
        delay = self.delays.for_utterance(stamp, utterance_id)
        skip = 0
        if new:  # frames that would play less than a frame after the previous utterance's: not filtered
            with self.lock:
                skip = min(self.sched.leading_overlap(stamp, len(Q), utterance_id, delay), len(Q))
        t_start = time.perf_counter()
        try:
            if new:  # the filter goes from the frame before on to the first frame that plays
                self.filter.reset(self.start_pose(now, stamp, delay))
                self.stats["resets"] += 1
            Q = Q[skip:]
            Q_safe, report = self.filter.filter_chunk(Q) if len(Q) else (Q, None)
        except Exception as exc:  # noqa: BLE001 - a filter bug must not take the playout down
            self.stats["filter_errors"] += 1
            self.filter.reset(None)
            raise InputRejected("filter_error", repr(exc)) from None
        chunk_ms = (time.perf_counter() - t_start) * 1e3
        ready_wall, ready = self.wall(), self.clock()
        with self.lock:
            res = self.sched.push(
                stamp,
                Q_safe,
                ready,
                utterance_id,
                seq,
                bool(end_of_utterance),
                delay=delay if new else None,
                skipped=skip,
            )
        own = ahead_delay_of(utterance_id)
        if own is not None:  # known audio: its own delay, not the live path's need
            new_delay = None
            if len(Q):
                self._adapt_ahead(ready - stamp, own, new or res.lateness > 0)
            self.stats["ahead_late_chunks"] += int(res.lateness > 0)
        else:
            new_delay = self._adapt(ready - stamp, ready, stamp) if len(Q) else None
        self.on_queued()
        self.tracker.accept(arrival, end_of_utterance)
        self.stats["chunks_accepted"] += 1
        if report is not None:
            self._account(Q, report, chunk_ms)
            audio_end = stamp + (skip + len(Q)) / self.cfg.fps
            self.audio_lag_ms.add((ready - audio_end) * 1e3)
            self.headroom_ms.append((res.first_stamp - ready) * 1e3)
            arrived = self.arrival(audio_end)
            if arrived is not None:
                self.latency_ms.add((ready_wall - arrived) * 1e3)
        return Filtered(res, new_delay)

    def _adapt(self, need: float, now: float, stamp: float) -> float | None:
        """The chunk needed ``need`` s from its frame 0's audio time ``stamp`` to safe frames; with
        adaptive playout, a new delay from the next utterance that starts after ``now`` (or None)."""
        self.adapter.add(need, stamp)
        if not self.p.adaptive_playout:
            return None
        new = self.adapter.propose(self.delays.latest)
        if new is not None and self.delays.set(new, now):
            self.delay_changes += 1
            self.on_delay(new, now)
            return new
        return None

    def _adapt_ahead(self, need: float, own: float, learn: bool) -> None:
        """A chunk of a reply ahead of real time (played with its ``own`` delay) needed ``need`` s;
        ``learn``: its first chunk, or a late one. With adaptive playout a new ahead delay is proposed."""
        self.ahead_need_ms.add(need * 1e3)
        if not learn:
            return
        self.ahead_adapter.add(need)
        if not self.p.adaptive_playout:
            return
        new = self.ahead_adapter.propose(own if self.ahead_proposed is None else self.ahead_proposed)
        if new is not None:
            self.ahead_proposed = new
            self.on_ahead_delay(new)

    def _account(self, Q_raw: np.ndarray, report, chunk_ms: float) -> None:
        s = self.stats
        s["filter_frames"] += report.n_frames
        self.chunk_ms.add(chunk_ms)
        for r in report.frames:
            self.filter_ms.add(r.step_ms)
        for tag, n in report.fallback_counts.items():
            self.fallbacks[tag] = self.fallbacks.get(tag, 0) + n
        for status, n in report.status_counts.items():
            self.filter_status[status] = self.filter_status.get(status, 0) + n
        after = report.min_dist_after < report.contact_threshold
        s["collision_frames_after"] += int(after.sum())
        if self.p.count_prevented:
            raw = collision_frames(Q_raw, self.collision)
            s["raw_collision_frames"] += int(raw.sum())
            s["collision_frames_prevented"] += int((raw & ~after).sum())

    # ------------------------------------------------------------------ diagnostics
    def diagnostics(self) -> dict[str, object]:
        """The filter's, the scheduler's and the adaptive delay's figures for /diagnostics."""
        with self.lock:
            sched = self.sched.diagnostics()
            stats = dict(self.stats)
        filt, chunk = self.filter_ms.summary(), self.chunk_ms.summary()
        lat, alag, ahead = self.latency_ms.summary(), self.audio_lag_ms.summary(), self.ahead_need_ms.summary()
        fallbacks = {k: v for k, v in self.fallbacks.items() if k in FALLBACK_TAGS}
        keys = (
            "late_chunks",
            "late_frames",
            "last_lateness_ms",
            "max_lateness_ms",
            "lateness_ms_median",
            "dropped_chunks",
            "overlap_frames",
            "preempted_frames",
            "stale_frames",
            "pending_frames",
            "utterances",
        )
        return {
            **stats,
            **{k: sched[k] for k in keys},
            "filter_ms_per_frame_median": filt["median"],
            "filter_ms_per_frame_p99": filt["p99"],
            "filter_ms_per_chunk_median": chunk["median"],
            "processing_latency_ms_median": lat["median"],
            "processing_latency_ms_p99": lat["p99"],
            "processing_latency_n": lat["n"],
            "audio_lag_ms_median": alag["median"],
            "audio_lag_ms_p99": alag["p99"],
            "headroom_ms_min": min(self.headroom_ms) if self.headroom_ms else float("nan"),
            "fallbacks": sum(fallbacks.values()),
            "fallbacks_by_tag": ",".join(f"{k}:{v}" for k, v in sorted(fallbacks.items())),
            "filter_status": ",".join(f"{k}:{v}" for k, v in sorted(self.filter_status.items())),
            "playout_delay_s": self.sched.playout_delay,  # of the utterance playing (or last played)
            "playout_delay_next_s": self.delays.latest,  # for utterances that start from now on
            "playout_delay_initial_s": self.p.playout_delay,
            "playout_adaptive": self.p.adaptive_playout,
            "playout_delay_changes": self.delay_changes,
            "playout_need_p99_ms": "" if self.adapter.need_p99 is None else round(self.adapter.need_p99 * 1e3, 1),
            "ahead_need_ms_median": ahead["median"],  # known audio: chunk ready - its audio time
            "ahead_need_ms_p99": ahead["p99"],
            "ahead_chunks": ahead["n"],
            "ahead_delay_proposed_s": "" if self.ahead_proposed is None else round(self.ahead_proposed, 3),
            **{f"playout_{k}": v for k, v in self.adapter.stats.items()},
            "dist_th": self.filter.config.dist_th,
            "activation_margin": self.filter.config.activation_margin,
        }


class PlayoutThread:
    """Publishes the scheduler's frames when due: ``to_msg(frame)`` then ``publish(msg)``.

    :meth:`poll` is one pass (pop what is due on ``clock()``, publish it) and says how long to wait
    before the next; the thread loops on it, waking early when :meth:`wake` says frames were
    queued. ``max_sleep`` bounds a wait (re-read a sim clock often: it may run at any pace);
    ``priority`` > 0 asks SCHED_FIFO for the thread (CAP_SYS_NICE; ``warn`` says when refused).
    """

    def __init__(
        self,
        sched: PlayoutScheduler,
        lock: threading.Lock,
        clock: Callable[[], float],
        to_msg: Callable[[PlayoutFrame], object],
        publish: Callable[[object], None],
        max_sleep: float = 0.5,
        priority: int = 0,
        warn: Callable[[str], None] = _ignore,
        monotonic: Callable[[], float] = time.monotonic,
    ) -> None:
        self.sched, self.lock, self.clock, self.to_msg, self.publish = sched, lock, clock, to_msg, publish
        self.max_sleep, self.priority, self.warn, self.monotonic = float(max_sleep), int(priority), warn, monotonic
        self.frames_published = 0
        self.lag_ms: deque[float] = deque(maxlen=300)  # publish time - stamp, per frame
        self._published_at: deque[float] = deque(maxlen=120)  # monotonic publish times (rate window)
        self.priority_error = ""
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._thread = threading.Thread(target=self._run, name="playout", daemon=True)

    def poll(self) -> float:
        """Publish the frames due now; the seconds to wait before the next poll (0: at once)."""
        with self.lock:
            t_next = self.sched.next_due()
        if t_next is None:
            return self.max_sleep
        remaining = t_next - self.clock()
        if remaining > 0:
            return min(remaining, self.max_sleep)
        with self.lock:
            frames = self.sched.pop_due(self.clock())
        for f in frames:
            msg = self.to_msg(f)
            lag = self.clock() - f.stamp
            self.publish(msg)
            with self.lock:
                self.lag_ms.append(lag * 1e3)
                self._published_at.append(self.monotonic())
                self.frames_published += 1
        return 0.0

    def rate_hz(self) -> float:
        """Frames published per second over the last second."""
        with self.lock:
            now = self.monotonic()
            window = [t for t in self._published_at if now - t <= 1.0]
        return (len(window) - 1) / (window[-1] - window[0]) if len(window) >= 2 else 0.0

    def lags(self) -> list[float]:
        with self.lock:
            return list(self.lag_ms)

    def lag_summary(self) -> dict[str, float]:
        lags = self.lags()
        s = summarize_ms(lags)
        return {"min": min(lags) if lags else float("nan"), "median": s["median"], "p99": s["p99"], "max": s["max"]}

    def start(self) -> None:
        self._thread.start()

    def wake(self) -> None:
        self._wake.set()

    def stop(self, timeout: float = 2.0) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread.is_alive():
            self._thread.join(timeout=timeout)

    def _set_priority(self) -> None:
        if self.priority <= 0:
            return
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.priority))  # this thread
        except (OSError, AttributeError, ValueError) as exc:
            self.priority_error = f"playout_priority {self.priority} not applied: {exc}"
            self.warn(self.priority_error + "; playing out at normal priority")

    def _run(self) -> None:
        self._set_priority()
        while not self._stop.is_set():
            self._wake.clear()
            wait = self.poll()
            if wait > 0:
                self._wake.wait(wait)
