"""robogesture.filter_stream: the mpc_filter node's stream logic, ROS-free, on a simulated clock.

The real safety filter (OSQP + MuJoCo) and playout scheduler; chunks are pushed as the node gets
them, the playout thread's :meth:`PlayoutThread.poll` is driven by a simulated 1 ms clock (no
thread, no sleeps), and the frames it publishes are compared with the filter run offline.
"""

from __future__ import annotations

import dataclasses
import threading

import numpy as np
import pytest

from robogesture.filter_stream import FilterStream, PlayoutThread, choose_start_pose, filter_config_of
from robogesture.node_params import MpcFilterParams
from robogesture.playout import PlayoutFrame, PlayoutScheduler
from robogesture.robot import RobotConfig
from robogesture.safety import SafetyFilter
from robogesture.utterance import InputRejected

FPS = 30.0
T0 = 1_700_000_000.25
TICK = 1e-3


class SimClock:
    def __init__(self, t: float) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


@pytest.fixture(scope="module")
def cfg() -> RobotConfig:
    return RobotConfig.load()


def wave(cfg: RobotConfig, k0: int, frames: int = 30) -> np.ndarray:
    """The right arm waving gently beside the body (no contact)."""
    t = (k0 + np.arange(frames)) / FPS
    Q = np.repeat(cfg.rest[None], frames, axis=0)
    Q[:, cfg.index("right_shoulder_roll")] = -0.3 - 0.15 * np.sin(2.0 * t)
    Q[:, cfg.index("right_elbow")] = 1.0 + 0.2 * np.sin(3.0 * t)
    return Q


def make(cfg, clock, **params) -> tuple[FilterStream, PlayoutThread, list]:
    p = MpcFilterParams(**{"playout_delay": 0.5, "adaptive_playout": False, **params})
    stream = FilterStream(p, cfg, clock, wall=lambda: 0.0)
    sent: list[PlayoutFrame] = []
    playout = PlayoutThread(stream.sched, stream.lock, clock, lambda f: f, sent.append, max_sleep=0.5, monotonic=clock)
    return stream, playout, sent


def run_until(clock: SimClock, playout: PlayoutThread, t_end: float) -> None:
    while clock.t < t_end:
        clock.t += TICK
        playout.poll()


def push(stream, clock, utt, seq, Q, stamp, end=False, ready_after=0.0):
    """The chunk arrives at the clock's time and is ready ``ready_after`` s later."""
    now = clock.t
    Q = stream.frames_of(FPS, stream.cfg.joint_names, Q.ravel(), len(Q), end, stamp, now)
    clock.t += ready_after
    return stream.push(utt, seq, Q, stamp, end, now)


def test_start_pose_choice():
    rest, measured = np.zeros(3), np.full(3, 2.0)

    def f(stamp, v):
        return PlayoutFrame(stamp, np.full(3, v), None, "u", 0, 0)

    queued, played = f(10.0, 1.0), f(9.0, 3.0)
    # still to come when the new utterance starts: continue from it, whatever is measured
    assert choose_start_pose(queued, played, 10.05, 0.2, measured, rest)[0] == 1.0
    # the last frame played, just before: continue from it (the measured pose lags it)
    assert choose_start_pose(played, played, 9.1, 0.2, measured, rest)[0] == 3.0
    # played long ago: where the robot is (fresh /joint_states), else that frame, else rest
    assert choose_start_pose(played, played, 12.0, 0.2, measured, rest)[0] == 2.0
    assert choose_start_pose(played, played, 12.0, 0.2, None, rest)[0] == 3.0
    assert choose_start_pose(None, None, 12.0, 0.2, measured, rest)[0] == 2.0
    assert choose_start_pose(None, None, 12.0, 0.2, None, rest)[0] == 0.0


def test_chunks_are_checked(cfg):
    clock = SimClock(T0)
    stream, _, _ = make(cfg, clock)
    Q = wave(cfg, 0, 5)
    names = list(cfg.joint_names)
    got = stream.frames_of(FPS, names[::-1], Q[:, ::-1].ravel(), 5, False, T0, T0)  # names in another order
    np.testing.assert_array_equal(got, Q)
    nan = Q.copy()
    nan[2, 3] = np.nan
    for args, reason in (
        ((25.0, names, Q.ravel(), 5, False, T0), "fps"),
        ((FPS, names[:-1] + ["elbow"], Q.ravel(), 5, False, T0), "joint_names"),
        ((FPS, names, Q.ravel()[:-1], 5, False, T0), "shape"),
        ((FPS, names, [], 0, False, T0), "shape"),  # empty, not an end marker
        ((FPS, names, nan.ravel(), 5, False, T0), "nonfinite"),
        ((FPS, names, Q.ravel(), 5, False, 0.0), "stamp"),
        ((FPS, names, Q.ravel(), 5, False, T0 + 60.0), "future"),
    ):
        with pytest.raises(InputRejected) as exc:
            stream.frames_of(*args, T0)
        assert exc.value.reason == reason, args[:1]
    assert stream.frames_of(FPS, names, [], 0, True, T0, T0).shape == (0, len(names))  # a bare end marker


def test_an_utterance_plays_the_offline_filter_output_on_the_audio_timeline(cfg):
    clock = SimClock(T0 - 0.2)
    stream, playout, sent = make(cfg, clock)
    Q = np.concatenate([wave(cfg, 0), wave(cfg, 30)])
    for c in range(2):
        run_until(clock, playout, T0 + c - 0.2)  # each chunk arrives 0.2 s before its audio starts, while u plays
        res = push(stream, clock, "u", c, Q[30 * c : 30 * (c + 1)], T0 + c, end=c == 1).playout
        assert not res.late and res.queued == 30 and res.new_utterance == (c == 0)
    run_until(clock, playout, T0 + 2.6)
    stamps = np.array([f.stamp for f in sent])
    np.testing.assert_allclose(stamps, T0 + np.arange(60) / FPS + 0.5, atol=1e-6)
    ref = SafetyFilter(filter_config_of(stream.p, cfg)[1], stream.collision).filter_trajectory(Q, cfg.rest)[0]
    np.testing.assert_allclose(np.stack([f.q for f in sent]), ref, atol=1e-9)
    assert playout.frames_published == 60 and all(0 <= lag < TICK + 1e-6 for lag in np.array(playout.lag_ms) / 1e3)
    d = stream.diagnostics()
    assert d["chunks_accepted"] == 2 and d["resets"] == 1 and d["utterances"] == 1 and d["filter_frames"] == 60
    assert d["late_chunks"] == 0 and d["pending_frames"] == 0 and d["collision_frames_after"] == 0
    assert d["audio_lag_ms_median"] == pytest.approx(-1200.0, abs=1.0)  # ready 1.2 s before the chunk's end


def test_out_of_order_chunks_and_filter_failures_change_nothing(cfg):
    clock = SimClock(T0 - 0.2)
    stream, _, _ = make(cfg, clock)
    Q = wave(cfg, 0)
    with pytest.raises(InputRejected) as exc:  # a chunk the filter cannot take (a joint short)
        stream.push("u", 0, Q[:, :-1], T0, False, clock.t)
    assert exc.value.reason == "filter_error" and stream.stats["filter_errors"] == 1
    assert stream.sched.pending == 0 and stream.tracker.arrive("u", 0).new  # still the utterance's start
    push(stream, clock, "u", 0, Q, T0)
    push(stream, clock, "u", 1, wave(cfg, 30), T0 + 1)
    with pytest.raises(InputRejected) as exc:
        push(stream, clock, "u", 1, wave(cfg, 30), T0 + 1)  # a duplicate
    assert exc.value.reason == "out_of_order"
    assert stream.sched.pending == 60 and stream.stats["chunks_accepted"] == 2 and stream.stats["resets"] == 2


def test_a_late_chunk_is_reported_and_not_shifted(cfg):
    clock = SimClock(T0 + 0.5 + 0.2)  # frame 0 was due 0.2 s ago
    stream, _, _ = make(cfg, clock)
    res = push(stream, clock, "u", 0, wave(cfg, 0), T0, ready_after=0.01).playout
    assert res.late and res.lateness == pytest.approx(0.21, abs=1e-6)
    assert res.late_frames == 6 and res.queued == 24  # more than one frame past: skipped, the rest at their times
    np.testing.assert_allclose(stream.sched.next_due(), T0 + 6 / FPS + 0.5, atol=1e-6)


def test_a_new_utterance_starts_from_the_motion_in_progress_or_the_measured_pose(cfg):
    clock = SimClock(T0 - 0.2)
    stream, playout, sent = make(cfg, clock)
    push(stream, clock, "u", 0, wave(cfg, 0), T0, end=True)
    offline = SafetyFilter(filter_config_of(stream.p, cfg)[1], stream.collision)
    safe = offline.filter_trajectory(wave(cfg, 0), cfg.rest)[0]
    # a reply starting while u still plays (frame 0 at T0 + 1.01): it continues from u's frame before (15)
    np.testing.assert_allclose(stream.start_pose(clock.t, T0 + 0.51, 0.5), safe[15], atol=1e-9)
    run_until(clock, playout, T0 + 2.0)  # u has played
    measured = cfg.rest + 0.01
    stream.measured(measured, clock.t)
    # right after u's last frame: still from it; long after: where the robot is, while that is fresh
    np.testing.assert_array_equal(stream.start_pose(clock.t, T0 + 0.5 + 29 / FPS - 0.5 + 0.1, 0.5), sent[-1].q)
    np.testing.assert_array_equal(stream.start_pose(clock.t, T0 + 5.0, 0.5), measured)
    clock.t += 1.0  # /joint_states stopped (measured_timeout 0.5 s)
    np.testing.assert_array_equal(stream.start_pose(clock.t, T0 + 5.0, 0.5), sent[-1].q)
    rest_stream, _, _ = make(cfg, clock, reset_pose="rest")
    np.testing.assert_array_equal(rest_stream.start_pose(clock.t, T0 + 5.0, 0.5), cfg.rest)


def test_frames_overlapping_the_last_played_one_are_skipped_before_the_filter(cfg):
    clock = SimClock(T0 - 0.2)
    stream, playout, sent = make(cfg, clock)
    push(stream, clock, "u", 0, wave(cfg, 0), T0, end=True)
    run_until(clock, playout, T0 + 0.5 + 29 / FPS + 0.002)  # u's last frame has just played
    last = sent[-1]
    assert last.index == 29
    # the next utterance's frames 0 and 1 would play a frame before and at u's last frame
    res = push(stream, clock, "v", 0, wave(cfg, 28), T0 + 28 / FPS).playout
    assert res.queued == 28 and res.overlap_frames == 0 and res.new_utterance
    run_until(clock, playout, T0 + 3.0)
    v = [f for f in sent if f.utterance_id == "v"]
    assert len(v) == 28
    np.testing.assert_allclose(v[0].stamp - last.stamp, 1 / FPS, atol=1e-6)
    # the filter went on from u's last frame to v's frame 2
    f = SafetyFilter(filter_config_of(stream.p, cfg)[1], stream.collision)
    ref = f.filter_trajectory(wave(cfg, 28)[2:], last.q)[0]
    np.testing.assert_allclose(np.stack([f.q for f in v]), ref, atol=1e-9)


def test_adaptive_playout_sets_the_delay_of_the_next_utterance(cfg):
    clock = SimClock(T0 - 0.5)
    stream, _, _ = make(
        cfg,
        clock,
        adaptive_playout=True,
        playout_delay=1.5,
        adapt_after=2,
        playout_min=0.5,
        playout_margin=0.2,
        playout_release=0,
    )  # release 0: a lower delay at once
    assert stream.adapter.release == 0 and make(cfg, clock)[0].adapter.release == MpcFilterParams().playout_release
    told: list[tuple[float, float]] = []
    stream.on_delay = lambda d, t: told.append((d, t))
    clock.t = T0 + 0.25  # every chunk's safe frames are ready 0.25 s after its audio start
    assert push(stream, clock, "u", 0, wave(cfg, 0), T0).new_delay is None  # one chunk measured: not yet
    clock.t = T0 + 1.25
    got = push(stream, clock, "u", 1, wave(cfg, 30), T0 + 1.0, end=True)
    assert got.new_delay == 0.5 and told == [(0.5, T0 + 1.25)]  # p99 0.25 + margin 0.2, floor 0.5
    assert stream.sched.playout_delay == 1.5  # not within u
    clock.t = T0 + 2.25
    res = push(stream, clock, "v", 0, wave(cfg, 60), T0 + 2.0).playout
    assert stream.sched.playout_delay == 0.5 and res.first_stamp == pytest.approx(T0 + 2.5, abs=1e-6)
    d = stream.diagnostics()
    assert d["playout_delay_changes"] == 1 and d["playout_delay_next_s"] == 0.5 and d["playout_delay_initial_s"] == 1.5


def test_known_audio_plays_with_its_own_delay_and_is_not_learned_by_the_adapter(cfg):
    clock = SimClock(T0)
    stream, _, _ = make(cfg, clock, adaptive_playout=True, playout_delay=1.5, adapt_after=2, playout_release=0)
    clock.t = T0 + 0.1  # ready 0.1 s after frame 0's audio time: the whole reply's audio was there
    res = push(stream, clock, "reply#1~ahead400", 0, wave(cfg, 0), T0).playout
    assert res.first_stamp == pytest.approx(T0 + 0.4, abs=1e-6) and stream.sched.playout_delay == pytest.approx(0.4)
    clock.t = T0 + 0.15  # chunk 1 is ready before chunk 0 plays
    got = push(stream, clock, "reply#1~ahead400", 1, wave(cfg, 30), T0 + 1.0, end=True)
    assert got.new_delay is None and got.playout.first_stamp == pytest.approx(T0 + 1.4, abs=1e-6)
    d = stream.diagnostics()
    assert d["ahead_chunks"] == 2 and d["ahead_need_ms_median"] == pytest.approx(-375.0, abs=1e-3)
    assert d["ahead_late_chunks"] == 0 and d["playout_delay_changes"] == 0 and stream.adapter.need_p99 is None
    clock.t = T0 + 3.0  # the live path goes on with its own delay
    assert push(stream, clock, "u", 0, wave(cfg, 60), T0 + 2.9).playout.first_stamp == pytest.approx(T0 + 4.4, abs=1e-6)


def test_the_first_chunks_of_replies_ahead_set_the_delay_proposed_for_the_next_ones(cfg):
    clock = SimClock(T0)
    stream, _, _ = make(cfg, clock, adaptive_playout=True, ahead_margin=0.3, ahead_adapt_after=2, ahead_release=0)
    told: list[float] = []
    stream.on_ahead_delay = told.append
    t = T0
    for r, need in enumerate((0.5, 0.6)):  # each reply's first chunk ready `need` after its audio time
        uid = f"reply#{r}~ahead1000"
        clock.t = t + need
        push(stream, clock, uid, 0, wave(cfg, 0), t)
        clock.t = t + 0.7  # chunk 1 early (its audio time t + 1): not learned
        push(stream, clock, uid, 1, wave(cfg, 30), t + 1.0, end=True)
        t += 5.0
    assert told == [pytest.approx(0.9, abs=0.01)]  # p99 of 0.5, 0.6 + the margin 0.3, after 2 replies
    assert len(stream.ahead_adapter.need) == 2 and stream.diagnostics()["ahead_delay_proposed_s"] == 0.9
    clock.t = t + 2.0  # a reply whose first chunk came 2 s after its audio time (late): a higher proposal
    push(stream, clock, "reply#2~ahead900", 0, wave(cfg, 0), t)
    assert told[-1] > 1.0 and stream.diagnostics()["ahead_late_chunks"] == 1
    off, _, _ = make(cfg, SimClock(T0), adaptive_playout=False)
    off.on_ahead_delay = told.append
    n = len(told)
    for r in range(3):  # fixed playout: nothing is proposed
        push(off, SimClock(T0 + 5 * r + 0.5), f"x#{r}~ahead500", 0, wave(cfg, 0), T0 + 5 * r)
    assert len(told) == n and len(off.ahead_adapter.need) == 3


def test_margins_change_at_run_time_or_are_refused_with_the_reason(cfg):
    stream, _, _ = make(cfg, SimClock(T0))
    base = stream.filter.config
    assert stream.set_margins(dataclasses.replace(stream.p, dist_th=0.03)) is None
    assert stream.filter.config.dist_th == 0.03 and stream.filter.config.activation_margin == base.activation_margin
    why = stream.set_margins(dataclasses.replace(stream.p, dist_th=0.045))  # above the activation margin (0.04)
    assert why and "dist_th" in why and stream.filter.config.dist_th == 0.03
    assert stream.set_margins(stream.p) is None and stream.filter.config.dist_th == base.dist_th  # < 0: filter.yaml's
    with pytest.raises(ValueError, match="dist_th / activation_margin"):
        make(cfg, SimClock(T0), dist_th=0.045)


def test_the_playout_thread_publishes_each_frame_when_due_and_sleeps_until_then():
    clock = SimClock(T0)
    sched = PlayoutScheduler(FPS, 0.2)
    msgs: list[tuple[float, float]] = []  # (publish time, stamp)
    playout = PlayoutThread(
        sched,
        threading.Lock(),
        clock,
        lambda f: f.stamp,
        lambda s: msgs.append((clock.t, s)),
        max_sleep=0.5,
        monotonic=clock,
    )
    assert playout.poll() == 0.5  # nothing queued: the longest sleep
    sched.push(T0 + 0.5, np.zeros((3, 2)), clock.t, "u", 0)
    assert playout.poll() == 0.5  # frame 0 is 0.7 s away: sleep at most max_sleep
    clock.t = T0 + 0.6
    assert playout.poll() == pytest.approx(0.1, abs=1e-6) and not msgs  # wake exactly when it is due
    clock.t = T0 + 0.7
    assert playout.poll() == 0.0 and [s for _, s in msgs] == [pytest.approx(T0 + 0.7)]
    clock.t = T0 + 0.7 + 2 / FPS + 0.004  # the loop came back late: both due frames, each as it was stamped
    assert playout.poll() == 0.0 and len(msgs) == 3 and playout.frames_published == 3
    np.testing.assert_allclose([s for _, s in msgs], T0 + 0.7 + np.arange(3) / FPS, atol=1e-6)
    np.testing.assert_allclose(playout.lags(), [0.0, 1e3 / FPS + 4.0, 4.0], atol=1e-3)
    assert playout.rate_hz() == pytest.approx(2 / (2 / FPS + 0.004), rel=1e-4)  # 3 frames over the last second
    lag = playout.lag_summary()
    assert lag["min"] == pytest.approx(0.0, abs=1e-3) and lag["max"] == pytest.approx(1e3 / FPS + 4.0, abs=1e-3)
