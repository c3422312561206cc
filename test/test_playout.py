"""PlayoutScheduler (robogesture.playout) on a simulated clock.

The clock advances in 1 ms ticks and the scheduler is polled at every tick, as the mpc_filter node's
playout thread does; every emitted frame is recorded with the tick that emitted it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from robogesture.playout import PlayoutScheduler

FPS = 30.0
DT = 1.0 / FPS
D = 41
TICK = 1e-3
T0 = 1_700_000_000.25  # audio timeline on the ROS (epoch) time base, like the nodes


def chunk(k0: int, frames: int = 30, seed: int = 0) -> np.ndarray:
    """A smooth (T, D) motion: joint j follows sin(0.5 t + j)."""
    t = (k0 + np.arange(frames))[:, None] * DT
    return np.sin(0.5 * t + np.arange(D)[None, :]) * 0.5 + 0.01 * seed


class SimClock:
    """Drives a scheduler: ``run_until(t)`` advances in ticks and collects (emit time, frame)."""

    def __init__(self, sched: PlayoutScheduler, start: float) -> None:
        self.sched, self.now, self.emitted = sched, start, []

    def run_until(self, t_end: float) -> None:
        while self.now < t_end:
            self.now += TICK
            for f in self.sched.pop_due(self.now):
                self.emitted.append((self.now, f))

    @property
    def stamps(self) -> np.ndarray:
        return np.array([f.stamp for _, f in self.emitted])


def test_consecutive_chunks_play_at_their_stamps_strictly_increasing():
    delay = 0.5
    s = PlayoutScheduler(FPS, delay)
    clock = SimClock(s, T0)
    for c in range(3):  # all three chunks arrive ahead of time
        r = s.push(T0 + c, chunk(30 * c), clock.now, "u", seq=c)
        assert not r.late and r.queued == 30 and r.late_frames == 0
    clock.run_until(T0 + 3 + delay + 0.1)
    stamps = clock.stamps
    assert len(stamps) == 90
    np.testing.assert_allclose(stamps, T0 + np.arange(90) * DT + delay, rtol=0, atol=1e-6)
    assert np.all(np.diff(stamps) > 0)
    np.testing.assert_allclose(np.diff(stamps), DT, rtol=0, atol=1e-6)
    for t_emit, f in clock.emitted:  # emitted when due, never early, within one tick
        assert f.stamp <= t_emit < f.stamp + TICK + 1e-9
    # frames come out unchanged, in order
    q = np.stack([f.q for _, f in clock.emitted])
    np.testing.assert_array_equal(q, np.concatenate([chunk(0), chunk(30), chunk(60)]))
    assert s.stats["frames_emitted"] == 90 and s.stats["late_chunks"] == 0 and s.pending == 0


def test_nothing_is_emitted_before_its_time_or_in_a_gap():
    s = PlayoutScheduler(FPS, 0.2)
    clock = SimClock(s, T0)
    s.push(T0, chunk(0, 10), clock.now, "u", 0)
    clock.run_until(T0 + 0.2 - 2 * TICK)
    assert clock.emitted == []  # the first frame is due at T0 + 0.2
    clock.run_until(T0 + 2.0)  # the chunk ends at T0 + 0.2 + 9 / 30, then a 1.5 s gap: nothing held
    assert len(clock.emitted) == 10
    assert clock.emitted[-1][0] < T0 + 0.2 + 10 * DT
    s.push(T0 + 2.5, chunk(75, 5), clock.now, "u", 1)
    clock.run_until(T0 + 3.0)
    assert len(clock.emitted) == 15
    np.testing.assert_allclose(clock.stamps[10:], T0 + 2.5 + np.arange(5) * DT + 0.2, atol=1e-6)


def test_late_chunk_is_reported_and_its_past_frames_dropped_not_shifted():
    delay = 0.3
    s = PlayoutScheduler(FPS, delay)  # max_lag = one frame
    clock = SimClock(s, T0)
    s.push(T0, chunk(0), clock.now, "u", 0)
    clock.run_until(T0 + 1 + delay + 0.25)  # chunk 1 (audio T0 + 1) comes 250 ms after its frame 0 was due
    r = s.push(T0 + 1, chunk(30), clock.now, "u", 1)
    assert r.late and math.isclose(r.lateness, 0.25, abs_tol=2e-3)
    # frames more than max_lag (33 ms) past are skipped: 0.25 s - 1/30 s -> frames 0..6 (7 of them)
    assert r.late_frames == 7 and r.queued == 23
    clock.run_until(T0 + 2 + delay + 0.1)
    assert s.stats["late_chunks"] == 1 and s.stats["late_frames"] == 7
    assert math.isclose(s.stats["last_lateness_ms"], 250, abs_tol=2)
    late = [f for _, f in clock.emitted if f.chunk_seq == 1]
    assert [f.index for f in late] == list(range(7, 30))
    # never shifted: each frame keeps audio time + k / fps + delay
    np.testing.assert_allclose([f.stamp for f in late], T0 + 1 + np.arange(7, 30) * DT + delay, atol=1e-6)
    assert np.all(np.diff(clock.stamps) > 0)
    for t_emit, f in clock.emitted:
        assert t_emit >= f.stamp  # the kept frames still play on time (within the tick)
        assert t_emit - f.stamp <= s.max_lag + TICK


def test_slightly_late_chunk_within_max_lag_plays_every_frame_and_is_still_reported():
    s = PlayoutScheduler(FPS, 0.1, max_lag=0.05)
    r = s.push(T0, chunk(0), T0 + 0.1 + 0.02, "u", 0)
    assert r.late and r.late_frames == 0 and r.queued == 30
    out = s.pop_due(T0 + 0.1 + 0.02)
    assert len(out) == 1 and out[0].index == 0 and out[0].stamp == pytest.approx(T0 + 0.1, abs=1e-6)


def test_drop_chunk_policy_drops_a_late_chunk_entirely():
    s = PlayoutScheduler(FPS, 0.1, late_policy="drop_chunk")
    r = s.push(T0, chunk(0), T0 + 0.5, "u", 0)
    assert r.late and r.dropped and r.queued == 0 and r.late_frames == 30
    assert s.stats["dropped_chunks"] == 1 and s.pending == 0
    r = s.push(T0 + 1, chunk(30), T0 + 0.5, "u", 1)  # on time: plays
    assert not r.late and r.queued == 30


def test_overlapping_chunk_keeps_stamps_strictly_increasing():
    s = PlayoutScheduler(FPS, 0.0)
    clock = SimClock(s, T0 - 1)
    s.push(T0, chunk(0), clock.now, "u", 0)
    r = s.push(T0 + 20 * DT, chunk(20), clock.now, "u", 1)  # frames 0..9 overlap frames 20..29 of chunk 0
    assert r.overlap_frames == 10 and r.queued == 20
    r = s.push(T0 + 49.2 * DT, chunk(49), clock.now, "u", 2)  # frame 0 only 0.2 frames after the last
    assert r.overlap_frames == 1
    clock.run_until(T0 + 3)
    st = clock.stamps
    assert np.all(np.diff(st) >= 0.5 * DT)
    assert len(st) == 30 + 20 + 29


def test_new_utterance_preempts_queued_frames_from_its_start():
    s = PlayoutScheduler(FPS, 0.2)
    clock = SimClock(s, T0)
    s.push(T0, chunk(0), clock.now, "a", 0)
    s.push(T0 + 1, chunk(30), clock.now, "a", 1)
    clock.run_until(T0 + 0.2 + 0.5)  # half of chunk 0 played
    assert s.is_new_utterance("b") and not s.is_new_utterance("a")
    r = s.push(T0 + 0.8, chunk(0, seed=1), clock.now, "b", 0)
    assert r.new_utterance
    # utterance a's frames from T0 + 0.8 (+ delay) on are gone: 6 of chunk 0 and all 30 of chunk 1
    assert r.preempted_frames == 36 and s.stats["preempted_frames"] == 36
    clock.run_until(T0 + 3)
    utts = [f.utterance_id for _, f in clock.emitted]
    assert utts == ["a"] * 24 + ["b"] * 30
    assert np.all(np.diff(clock.stamps) > 0)
    np.testing.assert_allclose(clock.stamps[24:], T0 + 0.8 + np.arange(30) * DT + 0.2, atol=1e-6)


def test_frame_before_is_what_plays_just_before_a_new_utterance_starts():
    """A reply that follows another: the filter restarts from the frame still to play before it."""
    s = PlayoutScheduler(FPS, 0.2)
    clock = SimClock(s, T0)
    assert s.frame_before(T0) is None
    a = chunk(0)
    s.push(T0, a, clock.now, "a", 0)
    clock.run_until(T0 + 0.2 + 0.3)  # 10 frames of a played, 20 queued
    t_b = s.playout_time(T0 + 0.8)
    f = s.frame_before(t_b)
    assert f.utterance_id == "a" and f.index == 23 and f.stamp < t_b  # frame 24 would play at t_b
    np.testing.assert_allclose(f.q, a[23])
    assert s.frame_before(s.playout_time(T0)) is s.last_emitted  # nothing queued before: the last sent
    clock.run_until(T0 + 2)
    assert s.frame_before(T0 + 10).index == 29 and s.frame_before(T0 + 10) is s.last_emitted


def test_end_of_utterance_marks_the_last_frame_and_the_next_chunk_starts_a_new_one():
    s = PlayoutScheduler(FPS, 0.0)
    s.push(T0, chunk(0, 5), T0 - 1, "a", 0, end_of_utterance=True)
    assert s.is_new_utterance("a")  # same id after the end: a new utterance
    out = [f for k in range(5) for f in s.pop_due(T0 + k * DT + 1e-4)]
    assert [f.end_of_utterance for f in out] == [False] * 4 + [True]
    r = s.push(T0 + 2, chunk(0, 5), T0 + 1, "a", 0)
    assert r.new_utterance and r.preempted_frames == 0 and s.stats["utterances"] == 2
    # a bare end marker (no frames) closes the utterance without touching the queue
    r = s.push(T0 + 3, np.zeros((0, D)), T0 + 1, "a", 1, end_of_utterance=True)
    assert r.frames == 0 and not r.late and not r.dropped and s.pending == 5
    assert s.is_new_utterance("a")


def test_a_late_poll_still_emits_due_frames_with_their_stamps_but_drops_stale_ones():
    s = PlayoutScheduler(FPS, 0.0, stale_after=0.2)
    s.push(T0, chunk(0), T0 - 1, "u", 0)
    out = s.pop_due(T0 + 3 * DT + 0.01)  # the poller was held up for 3 frames: jitter, not lateness
    assert [f.index for f in out] == [0, 1, 2, 3] and s.stats["stale_frames"] == 0
    np.testing.assert_allclose([f.stamp for f in out], T0 + np.arange(4) * DT, atol=1e-6)
    out = s.pop_due(T0 + 20 * DT + 0.01)  # stalled for ~17 frames: frames over 0.2 s old are dropped
    # frames 4..14 are more than 200 ms past (frame 14 by 0.21 s), frame 15 by 0.177 s is not
    assert [f.index for f in out] == list(range(15, 21))
    assert s.stats["stale_frames"] == 11
    assert all(f.stamp <= T0 + 20 * DT + 0.01 for f in out)


def test_velocities_are_backward_differences_within_an_utterance():
    s = PlayoutScheduler(FPS, 0.0)
    clock = SimClock(s, T0 - 0.1)
    Q = chunk(0)
    s.push(T0, Q, clock.now, "u", 0)
    s.push(T0 + 2, chunk(60), clock.now, "u", 1)  # after a 1 s gap
    clock.run_until(T0 + 3)
    frames = [f for _, f in clock.emitted]
    np.testing.assert_array_equal(frames[0].dq, 0.0)  # first frame: no previous frame
    for k in range(1, 30):
        np.testing.assert_allclose(frames[k].dq, (Q[k] - Q[k - 1]) * FPS, rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(frames[30].dq, 0.0)  # after the gap
    assert all(np.all(np.isfinite(f.dq)) for f in frames)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"fps": 0},
        {"fps": float("nan")},
        {"playout_delay": -0.1},
        {"late_policy": "shift"},
        {"max_lag": -1},
        {"stale_after": float("nan")},
    ],
)
def test_invalid_settings_raise(kwargs):
    args = {"fps": FPS, "playout_delay": 0.5, **kwargs}
    with pytest.raises(ValueError):
        PlayoutScheduler(**args)


def test_invalid_chunks_raise_and_leave_the_queue_alone():
    s = PlayoutScheduler(FPS, 0.5)
    s.push(T0, chunk(0), T0, "u", 0)
    bad = chunk(30)
    bad[3, 4] = np.nan
    for args in [(T0 + 1, bad), (math.nan, chunk(30)), (T0 + 1, np.zeros(41))]:
        with pytest.raises(ValueError):
            s.push(*args, T0, "u", 1)
    assert s.pending == 30 and s.stats["chunks"] == 1


def test_delay_adapter_proposes_p99_need_plus_margin_within_bounds():
    from robogesture.playout import DelayAdapter

    a = DelayAdapter(margin=0.2, minimum=1.0, maximum=2.0, min_chunks=5, step=0.05)
    for need in (1.10, 1.12, 1.11, 1.13):
        a.add(need)
    assert a.target() is None  # too few chunks
    a.add(1.30)
    assert a.target() == pytest.approx(1.50)  # p99 of the five (1.292) + 0.2, rounded up to 10 ms
    assert a.propose(1.5) is None and a.propose(1.52) is None  # within step: no change
    assert a.propose(3.0) == pytest.approx(1.50)
    a.add(float("nan"))  # ignored
    for _ in range(100):
        a.add(5.0)
    assert a.target() == 2.0  # the ceiling
    b = DelayAdapter(minimum=1.0)
    for _ in range(5):
        b.add(0.2)  # chunks sent ahead of their audio: the floor
    assert b.target() == 1.0


def test_delay_adapter_holds_a_stall_aside_unless_it_lasts_or_recurs():
    from robogesture.playout import DelayAdapter

    def steady(a, t0, n=20, need=1.2):
        for k in range(n):
            a.add(need, t0 + k)
        return t0 + n

    # a 4 s hang: the backlog's chunks need 5..2 s, then the chain is back to normal
    a = DelayAdapter(margin=0.2, minimum=1.0, maximum=5.0, min_chunks=5)
    t = steady(a, 0.0)
    for k, need in enumerate((5.0, 4.0, 3.0, 2.3)):
        a.add(need, t + k)
    assert a.target() == pytest.approx(1.4)  # nothing learned yet: the stall is held aside
    steady(a, t + 4, n=1)
    assert a.target() == pytest.approx(1.4) and a.stats == {
        "stalls_ignored": 1,
        "stalls_learned": 0,
        "stall_chunks_ignored": 4,
    }
    # without the audio time (or with stall_recur=1) every need is learned, as before
    b = DelayAdapter(margin=0.2, min_chunks=5)
    for need in [1.2] * 20 + [5.0]:
        b.add(need)
    assert b.target() > 4.0
    c = DelayAdapter(margin=0.2, min_chunks=5, stall_recur=1)
    steady(c, 0.0)
    c.add(5.0, 20.0)
    assert c.target() > 4.0 and c.stats["stalls_learned"] == 1

    # before min_chunks are measured, a stall is judged against the reference (the initial delay)
    g = DelayAdapter(margin=0.2, min_chunks=5, reference=1.5)
    for k, need in enumerate((1.3, 1.2, 6.0, 5.0, 1.2, 1.3, 1.2)):
        g.add(need, float(k))
    assert g.stats["stall_chunks_ignored"] == 2 and g.target() == pytest.approx(1.5)
    h = DelayAdapter(margin=0.2, min_chunks=5)  # no reference: the first chunks are all learned
    for k, need in enumerate((1.3, 1.2, 6.0, 5.0, 1.2, 1.3, 1.2)):
        h.add(need, float(k))
    assert h.target() == 5.0  # the ceiling

    # a slowdown that lasts: learned once it has lasted stall_persist_s of audio
    d = DelayAdapter(margin=0.2, min_chunks=5, stall_persist_s=10.0)
    t = steady(d, 0.0)
    for k in range(11):
        d.add(2.5, t + k)
        assert d.target() == pytest.approx(1.4)  # held while it has lasted <= 10 s of audio
    d.add(2.5, t + 11)
    assert d.target() == pytest.approx(2.7) and d.stats["stalls_learned"] == 1

    # stalls that keep coming back: the third within stall_recur_s is learned at once
    e = DelayAdapter(margin=0.2, min_chunks=5, stall_recur=3, stall_recur_s=60.0)
    t = steady(e, 0.0)
    for _ in range(2):
        e.add(4.0, t)
        t = steady(e, t + 1, n=10)
    assert e.stats["stalls_ignored"] == 2 and e.target() == pytest.approx(1.4)
    e.add(4.0, t)
    assert e.stats["stalls_learned"] == 1 and e.target() > 2.5  # the 4 s need is in the p99 now
    # ... but not when the earlier ones are more than a minute of audio old
    f = DelayAdapter(margin=0.2, min_chunks=5, stall_recur=3, stall_recur_s=60.0)
    t = steady(f, 0.0)
    for _ in range(3):
        f.add(4.0, t)
        t = steady(f, t + 1, n=40)
    assert f.stats == {
        "stalls_ignored": 3,
        "stalls_learned": 0,
        "stall_chunks_ignored": 3,
    } and f.target() == pytest.approx(1.4)


def test_playout_delays_apply_from_the_first_utterance_after_the_change():
    from robogesture.playout import PlayoutDelays

    d = PlayoutDelays(1.5)
    assert d.for_utterance(100.0) == 1.5
    assert d.set(1.2, 105.0) and not d.set(1.1, 104.0)  # an older change is ignored
    assert not d.set(float("nan"), 106.0) and not d.set(-1.0, 107.0)
    assert d.for_utterance(104.9) == 1.5 and d.for_utterance(105.0) == 1.2 and d.latest == 1.2
    # known audio carries its own delay in its id: that one wins, whatever is in effect
    assert d.for_utterance(105.0, "reply#2~ahead400") == pytest.approx(0.4) and d.for_utterance(105.0, "reply#2") == 1.2


def test_scheduler_takes_a_new_delay_only_at_an_utterance_start():
    s = PlayoutScheduler(30.0, 1.5)
    Q = np.zeros((30, 2))
    s.push(10.0, Q, now=10.9, utterance_id="a", delay=1.5)
    s.push(11.0, Q, now=11.9, utterance_id="a", delay=1.2)  # mid-utterance: ignored
    assert s.playout_delay == 1.5 and s.pending_until == pytest.approx(11.0 + 29 / 30 + 1.5)
    s.push(20.0, Q, now=20.9, utterance_id="b", delay=1.2)
    assert s.playout_delay == 1.2 and s.pending_until == pytest.approx(20.0 + 29 / 30 + 1.2)
    with pytest.raises(ValueError):
        s.push(30.0, Q, now=30.9, utterance_id="c", delay=float("nan"))


def test_a_new_utterance_a_fraction_of_a_frame_after_the_last_frame_skips_what_would_overlap():
    """A reply whose frame 0 would play 0.25 frames after the previous reply's last frame: that
    frame would be dropped as overlap; ``leading_overlap`` says so first, so that the filter can
    start from the previous frame and the first frame that plays comes a whole frame after it."""
    s = PlayoutScheduler(FPS, 0.2)
    s.push(T0, chunk(0), T0, "a", 0, end_of_utterance=True)
    last = T0 + 29 * DT + 0.2
    stamp = T0 + 29.25 * DT  # + the delay: 0.25 frames after the last queued frame
    k = s.leading_overlap(stamp, 30, "b")
    assert k == 1
    r = s.push(stamp, chunk(1)[k:], T0, "b", 0, skipped=k)
    assert r.overlap_frames == 0 and r.queued == 29 and r.new_utterance
    stamps = [f.stamp for f in s._queue]
    assert stamps[30] - last == pytest.approx(1.25 * DT, abs=1e-6) and np.all(np.diff(stamps) >= DT - 1e-4)
    # one frame or more after: nothing to skip; the same utterance going on: nothing either
    assert s.leading_overlap(T0 + 60 * DT, 30, "c") == 0 and s.leading_overlap(stamp + 30 * DT, 30, "b") == 0


def test_delay_adapter_raises_the_delay_at_once_and_lowers_it_only_after_a_long_calm():
    from robogesture.playout import DelayAdapter

    a = DelayAdapter(margin=0.3, minimum=1.0, maximum=5.0, min_chunks=5, window=10, release=20)
    for _ in range(10):
        a.add(1.45)
    assert a.propose(1.5) == pytest.approx(1.75)  # higher: at once
    current = 1.75
    for _ in range(10):  # the slow chunks leave the window: the target falls to 1.5
        a.add(1.2)
    proposals = []
    for k in range(25):
        a.add(1.2 if k != 5 else 1.25)  # one chunk a little slower inside the calm stretch
        proposals.append(a.propose(current))
    first = next(i for i, p in enumerate(proposals) if p is not None)
    assert first == 19  # the 20th chunk in a row whose target is lower
    assert proposals[first] == pytest.approx(1.55)  # the highest target of the stretch (1.25 + 0.3)
    b = DelayAdapter(margin=0.3, min_chunks=5, window=10, release=20)
    for _ in range(10):
        b.add(1.2)
    for k in range(30):  # 10 lower targets, one near the current delay (the count starts over), 19 lower
        b.add(1.2)
        assert b.propose(1.75 if k != 10 else 1.5) is None
    assert b.propose(1.75) == pytest.approx(1.5)  # the 20th in a row
    c = DelayAdapter(margin=0.3, min_chunks=5, release=0)
    for _ in range(5):
        c.add(1.2)
    assert c.propose(2.0) == pytest.approx(1.5)  # release 0: down at once
    with pytest.raises(ValueError, match="release"):
        DelayAdapter(release=-1)
