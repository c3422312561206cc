"""The G1 bridge stage (ROS-free): interpolation, limiter, watchdog and e-stop in simulated time,
the arm_sdk message and its CRC against an independent reference, the BrainCo mapping, and the
bridge driving the MuJoCo sim stage in closed loop."""

from __future__ import annotations

import struct
import zlib

import numpy as np
import pytest

from robogesture.bridge import (
    BridgeConfig,
    CommandBuffer,
    G1Bridge,
    GravityCompensation,
    Limiter,
    State,
    Watchdog,
    unitree,
)
from robogesture.robot import RobotConfig

DT = 1 / 200


@pytest.fixture(scope="module")
def cfg() -> RobotConfig:
    return RobotConfig.load()


# ---------------------------------------------------------------------------------------------- interpolation
def test_linear_interpolation_between_frames_and_hold_outside():
    buf = CommandBuffer(2, "linear")
    buf.push(1.0, [0.0, 1.0])
    buf.push(2.0, [1.0, -1.0])
    q, dq = buf.sample(1.25)
    np.testing.assert_allclose(q, [0.25, 0.5])
    np.testing.assert_allclose(dq, [1.0, -2.0])
    q, dq = buf.sample(0.5)  # before the first frame: hold it
    np.testing.assert_allclose(q, [0.0, 1.0])
    np.testing.assert_allclose(dq, 0)
    q, dq = buf.sample(3.0)  # after the newest frame: hold it, never extrapolate
    np.testing.assert_allclose(q, [1.0, -1.0])
    np.testing.assert_allclose(dq, 0)


def test_cubic_passes_through_frames_is_c1_and_beats_linear_on_smooth_motion():
    fps = 30
    t = np.arange(0, 1, 1 / fps)
    lin, cub = CommandBuffer(1, "linear"), CommandBuffer(1, "cubic")
    for ti in t:
        lin.push(ti, [np.sin(2 * np.pi * ti)])
        cub.push(ti, [np.sin(2 * np.pi * ti)])
    for ti in t[1:-1]:
        np.testing.assert_allclose(cub.sample(ti)[0], [np.sin(2 * np.pi * ti)], atol=1e-12)
        left, right = cub.sample(ti - 1e-7)[1], cub.sample(ti + 1e-7)[1]
        np.testing.assert_allclose(left, right, atol=1e-4)  # continuous velocity at the knots
    mids = t[2:-2] + 0.5 / fps
    truth = np.sin(2 * np.pi * mids)
    e_lin = np.abs([lin.sample(m)[0][0] for m in mids] - truth).max()
    e_cub = np.abs([cub.sample(m)[0][0] for m in mids] - truth).max()
    assert e_cub < 0.2 * e_lin, (e_cub, e_lin)


def test_buffer_orders_replaces_prunes_and_rejects_bad_frames():
    buf = CommandBuffer(1, "linear", max_frames=4)
    for s in (3.0, 1.0, 2.0):
        buf.push(s, [s])
    np.testing.assert_allclose(buf.sample(1.5)[0], [1.5])  # out-of-order frame inserted in order
    buf.push(2.0, [5.0])  # same stamp replaces
    np.testing.assert_allclose(buf.sample(2.0)[0], [5.0])
    buf.push(4.0, [4.0])
    buf.push(5.0, [5.0])
    assert len(buf) == 4 and buf.sample(0.0)[0][0] == 5.0  # oldest (1.0) dropped at capacity
    buf.prune(4.5)
    assert len(buf) == 2 and buf.newest_stamp == 5.0  # keeps the segment [4, 5]
    with pytest.raises(ValueError):
        buf.push(6.0, [np.nan])
    with pytest.raises(ValueError):
        buf.push(6.0, [1.0, 2.0])
    with pytest.raises(ValueError):
        CommandBuffer(1, "quintic")
    assert CommandBuffer(3).sample(0.0) is None


# ---------------------------------------------------------------------------------------------- limiter
def test_limiter_clamps_position_then_velocity():
    lim = Limiter([-1, -1], [1, 1], [10, 2], dt=0.01)
    lim.reset([0.0, 0.0])
    out = lim([5.0, -5.0])
    np.testing.assert_allclose(out, [0.1, -0.02])  # v dt per tick
    assert lim.clamped.all()
    for _ in range(200):
        out = lim([5.0, -5.0])
    np.testing.assert_allclose(out, [1.0, -1.0])  # and never past the limits
    out = lim([1.0, -1.0], dt=1.0)  # a stalled loop gets at most 2 dt of motion
    np.testing.assert_allclose(out, [1.0, -1.0])
    out = lim([0.0, 0.0], dt=1.0)
    np.testing.assert_allclose(out, [0.8, -0.96])
    half = Limiter([-1], [1], [10], dt=0.01, vel_scale=0.5)
    half.reset([2.0])  # starts clipped into the limits
    np.testing.assert_allclose(half([0.0]), [0.95])
    with pytest.raises(RuntimeError):
        Limiter([-1], [1], [1], dt=0.01)([0.0])


def test_limiter_acceleration_cap_accelerates_cruises_brakes_without_overshoot():
    lim = Limiter([-3], [3], [2.0], dt=0.01, acc_limit=[10.0])
    lim.reset([0.0])
    q = [lim([1.0])[0] for _ in range(200)]
    v = np.diff([0.0, *q]) / 0.01
    a = np.diff([0.0, *v]) / 0.01
    assert np.abs(v).max() <= 2.0 + 1e-9 and np.abs(a).max() <= 10.0 + 1e-6
    assert np.max(q) <= 1.0 + 1e-12 and q[-1] == pytest.approx(1.0)  # braked onto the target
    assert 0.6 < np.argmax(np.isclose(q, 1.0)) * 0.01 < 0.8  # 1 rad at 2 rad/s, 10 rad/s^2: ~0.7 s
    # a stream within the caps is followed exactly, tick by tick
    lim.reset([0.0])
    t = np.arange(1, 300) * 0.01
    ref = 0.5 * (1 - np.cos(np.pi * t))  # from rest: 1.6 rad/s, 4.9 rad/s^2 peak
    lim(np.array([0.0]))
    out = np.array([lim([r])[0] for r in ref])
    assert np.abs(out - ref).max() < 1e-9
    # and a joint limit is approached so that it can stop on it
    edge = Limiter([-1], [1], [5.0], dt=0.005, acc_limit=[20.0])
    edge.reset([0.0])
    qs = [edge([10.0])[0] for _ in range(400)]
    acc = np.diff(np.diff([0.0, *qs]) / 0.005) / 0.005
    assert max(qs) == pytest.approx(1.0) and np.abs(acc).max() <= 20.0 + 1e-6
    assert edge.stopping_point()[0] == pytest.approx(1.0)
    with pytest.raises(ValueError):
        Limiter([-1], [1], [1], dt=0.01, acc_limit=[0.0])


# ---------------------------------------------------------------------------------------------- watchdog
def test_watchdog_state_machine_in_simulated_time():
    wd = Watchdog(timeout=0.2, hold_duration=1.0, ramp_duration=2.0, return_to_rest=True)
    assert wd.update(0.0) is State.HOLD  # no command ever: hold, and keep holding
    assert wd.update(1.0) is State.HOLD and wd.update(100.0) is State.HOLD
    assert wd.command(100.5) and wd.update(100.5) is State.ACTIVE
    assert wd.update(100.699) is State.ACTIVE  # within the timeout: still active
    assert wd.update(100.7001) is State.HOLD
    assert wd.update(101.69) is State.HOLD and wd.update(101.7001) is State.RAMP_TO_REST  # after a stream only
    assert wd.ramp_fraction(101.7001) == pytest.approx(0.0, abs=1e-6)
    assert wd.ramp_fraction(102.7001) == pytest.approx(0.5)
    assert wd.update(103.71) is State.REST and wd.ramp_fraction(103.71) == 1.0
    assert wd.command(103.8) and wd.update(103.8) is State.ACTIVE
    assert wd.estop(True, 103.9) and wd.update(103.9) is State.ESTOP
    assert not wd.command(104.0) and wd.update(200.0) is State.ESTOP  # latched: no timers, no commands
    assert not wd.estop(True, 200.0)  # already latched
    assert wd.rearm(200.5) == (False, "/robot/estop is still true: publish false first")
    assert not wd.estop(False, 201.0) and wd.update(201.0) is State.ESTOP  # cleared topic: still latched
    ok, why = wd.rearm(201.5)
    assert ok and "re-armed" in why and wd.update(201.5) is State.HOLD
    assert wd.update(300.0) is State.HOLD  # no stream since the re-arm: no ramp anywhere
    assert wd.rearm(300.0) == (False, "not e-stopped")
    still = Watchdog(0.2, 1.0, 2.0)  # return_to_rest off (the default): a stopped stream holds
    assert still.command(0.0) and still.update(0.3) is State.HOLD and still.update(50.0) is State.HOLD
    assert Watchdog(0.2, 1.0, 2.0, estopped=True).update(0.0) is State.ESTOP  # latched before the start
    ramp = Watchdog(1, 0, 1, return_to_rest=True)
    ramp.command(-2.0)
    ramp.update(0.0)
    ramp.update(0.0)
    fr = [ramp.ramp_fraction(t) for t in np.linspace(0, 1, 11)]
    assert fr[0] == 0 and fr[-1] == 1 and np.all(np.diff(fr) > 0)


# ---------------------------------------------------------------------------------------------- bridge
def run_ticks(bridge, t0, t1, q_meas, dt=DT):
    out = []
    for t in np.arange(t0, t1, dt):
        out.append(bridge.tick(float(t), q_meas))
    return out


def test_bridge_waits_for_measured_pose_and_holds_it_until_commands(cfg):
    br = G1Bridge(cfg, BridgeConfig(hold_duration=0.5, ramp_duration=1.0, return_to_rest=True))
    assert br.tick(0.0, None) is None  # no measured pose: no command at all
    q0 = cfg.clip(cfg.rest + 0.3)
    hold = run_ticks(br, 0.0, 5.0, q0)  # no commands: it holds the measured pose, never ramps to rest
    assert all(t.hold and t.state is State.HOLD for t in hold)
    np.testing.assert_allclose([t.q for t in hold], np.broadcast_to(q0, (len(hold), cfg.dim)))
    np.testing.assert_allclose(hold[-1].dq, 0)


def test_bridge_returns_to_rest_after_a_stream_only_when_asked_within_the_caps(cfg):
    q0 = cfg.clip(cfg.rest + 0.3)
    far = cfg.clip(cfg.rest - 1.2)  # the stream ends far from rest: the ramp must take longer than 1 s
    for back in (False, True):
        c = BridgeConfig(hold_duration=0.5, ramp_duration=1.0, return_to_rest=back, resume_duration=0.1)
        br = G1Bridge(cfg, c)
        run_ticks(br, 0.0, 0.1, q0)
        for t in np.arange(0.1, 4.0, DT):
            br.command(t, far, now=t)
            br.tick(t, None)
        np.testing.assert_allclose(br.last.q, far, atol=1e-9)
        after = run_ticks(br, 4.0, 9.0, None)
        if not back:  # the default: hold where the stream ended (after the 0.2 s command timeout)
            held = after[int(0.25 / DT) :]
            assert all(t.hold and t.state is State.HOLD for t in held) and np.abs(held[-1].q - far).max() < 1e-9
            continue
        ramp = [t for t in after if t.state is State.RAMP_TO_REST]
        assert ramp and after[-1].state is State.REST
        np.testing.assert_allclose(after[-1].q, cfg.rest, atol=1e-9)
        t_ramp = len(ramp) * DT
        assert t_ramp == pytest.approx(br.move_duration(far, cfg.rest, 1.0), abs=2 * DT) and t_ramp > 1.2
        Q = np.array([far, *[t.q for t in after]])
        v = np.diff(Q, axis=0) / DT
        assert np.all(np.abs(v) <= cfg.cap_vel + 1e-9) and np.all(np.abs(np.diff(v, axis=0)) / DT <= cfg.cap_acc + 1e-6)
        dist = [np.abs(t.q - cfg.rest).max() for t in ramp]
        assert np.all(np.diff(dist) <= 1e-12)
    rest = after
    np.testing.assert_allclose(rest[-1].q, cfg.rest, atol=1e-9)
    np.testing.assert_allclose(rest[-1].kp, cfg.kp)
    np.testing.assert_allclose(rest[-1].kd, cfg.kd)
    np.testing.assert_allclose(rest[-1].tau, 0)  # no feed-forward given


def sine_pose(cfg, t, amp=0.3, f=0.5):
    """Smooth motion inside the limits: three body joints +-amp, every hand joint rest .. rest + 0.2."""
    q = cfg.rest.copy()
    body = [cfg.index(n) for n in ("left_shoulder_pitch", "right_elbow", "waist_yaw")]
    q[body] += amp * np.sin(2 * np.pi * f * t)
    q[cfg.hand_indices] += 0.1 * (1 - np.cos(2 * np.pi * f * t))
    return q


def test_bridge_follows_commands_with_one_frame_delay(cfg):
    c = BridgeConfig(resume_duration=0.25)
    br = G1Bridge(cfg, c)
    br.tick(0.0, cfg.rest)
    outs = []
    for k, t in enumerate(np.arange(0.0, 2.0, DT)):
        if k % 6 == 0 or k == 0:  # ~33 Hz commands stamped at their playout time
            assert br.command(t, sine_pose(cfg, t), now=t) == (True, "ok")
        outs.append((t, br.tick(t, None)))
    follow = [(t, o) for t, o in outs if t > 0.5]
    assert all(o.state is State.ACTIVE and not o.hold for _, o in follow)
    err = max(np.abs(o.q - sine_pose(cfg, t - c.delay)).max() for t, o in follow)
    assert err < 0.01, err  # linear interpolation of a 0.3 rad, 0.5 Hz sine at 30 Hz
    t, o = follow[100]
    vel = (sine_pose(cfg, t - c.delay + 1e-4) - sine_pose(cfg, t - c.delay - 1e-4)) / 2e-4
    np.testing.assert_allclose(o.dq, vel, atol=0.03)


def test_bridge_limits_steps_to_joint_limits_and_caps(cfg):
    br = G1Bridge(cfg, BridgeConfig(resume_duration=0.0, delay=0.0))
    br.tick(0.0, cfg.rest)
    far = cfg.upper + 1.0  # beyond every limit: accepted, clamped
    assert br.command(0.0, far, now=0.0) == (True, "ok") and br.out_of_limits == 1
    prev, v_prev = cfg.rest.copy(), np.zeros(cfg.dim)
    for t in np.arange(DT, 4.0, DT):
        br.command(t, far, now=t)
        o = br.tick(t, None)
        v = (o.q - prev) / DT
        assert np.all(np.abs(v) <= cfg.cap_vel + 1e-9) and np.all(np.abs(v - v_prev) <= cfg.cap_acc * DT + 1e-9)
        assert np.all(o.q <= cfg.upper + 1e-12) and np.all(np.abs(o.dq) <= cfg.cap_vel + 1e-9)
        prev, v_prev = o.q, v
    np.testing.assert_allclose(prev, cfg.upper)
    assert br.clamped_ticks > 0


def test_scales_change_while_running_from_the_next_tick(cfg):
    """vel_scale lowered mid-move: the velocity falls to the new cap within the acceleration cap, no
    jump; gain_scale scales kp, and kd by its square root; bad values change nothing."""
    br = G1Bridge(cfg, BridgeConfig(resume_duration=0.0, delay=0.0))
    br.tick(0.0, cfg.rest)
    j = cfg.index("left_shoulder_pitch")
    far = cfg.rest.copy()
    far[j] = -3.0  # 3.2 rad away: 0.7 s at the 5 rad/s arm cap
    prev, v_prev = cfg.rest.copy(), np.zeros(cfg.dim)
    for k in range(1, 300):
        t = k * DT
        if k == 60:
            assert abs(v_prev[j]) == pytest.approx(cfg.cap_vel[j])  # cruising at the full cap
            br.set_scales(vel_scale=0.2, gain_scale=0.25)
        br.command(t, far, now=t)
        o = br.tick(t, None)
        v = (o.q - prev) / DT
        assert np.all(np.abs(v - v_prev) <= cfg.cap_acc * DT + 1e-9)  # never a jump, also at the change
        if k >= 60:
            np.testing.assert_allclose(o.kp, 0.25 * cfg.kp)
            np.testing.assert_allclose(o.kd, 0.5 * cfg.kd)
        if k >= 60 + 20:  # braked down within (5 - 1) / 60 s = 14 ticks
            assert abs(v[j]) == pytest.approx(0.2 * cfg.cap_vel[j])
        prev, v_prev = o.q, v
    for bad in ({"vel_scale": 0.0}, {"gain_scale": 1.5}, {"vel_scale": float("nan")}):
        with pytest.raises(ValueError):
            br.set_scales(**bad)
    assert (br.config.vel_scale, br.config.gain_scale) == (0.2, 0.25)
    np.testing.assert_allclose(br.limiter.vel_limit, 0.2 * cfg.cap_vel)


def caps_exceeded(cfg, Q: np.ndarray, dt: float) -> tuple[float, float]:
    """The largest velocity / cap and acceleration / cap ratio over a sequence of commanded poses."""
    v = np.diff(Q, axis=0) / dt
    a = np.diff(v, axis=0) / dt
    return float((np.abs(v) / cfg.cap_vel).max()), float((np.abs(a) / cfg.cap_acc).max())


def test_caps_hold_for_a_2_rad_step_and_random_targets_on_what_leaves_the_bridge(cfg):
    """The commands the bridge sends never exceed robot.yaml's caps, whatever arrives."""
    # a 2 rad step of both shoulders while following: blend-in and limiter keep the caps
    step = cfg.rest.copy()
    for n in ("left_shoulder_pitch", "right_shoulder_pitch"):
        step[cfg.index(n)] -= 2.0
    br = G1Bridge(cfg, BridgeConfig())
    out = [br.tick(0.0, cfg.rest).q]
    for t in np.arange(DT, 3.0, DT):
        br.command(t, cfg.rest if t < 1.0 else step, now=t)
        out.append(br.tick(t, None).q)
    Q = np.array(out)
    vr, ar = caps_exceeded(cfg, Q, DT)
    assert vr <= 1 + 1e-9 and ar <= 1 + 1e-6, (vr, ar)
    np.testing.assert_allclose(Q[-1], step, atol=1e-9)
    j = cfg.index("left_shoulder_pitch")
    print(
        f"2 rad step: peak {np.abs(np.diff(Q[:, j])).max() / DT:.2f} rad/s (cap {cfg.cap_vel[j]}), "
        f"done in {np.argmax(np.abs(Q[:, j] - step[j]) < 1e-3) * DT - 1.0:.2f} s"
    )
    # random targets (outside the limits too) at random instants and rates, late ticks included
    rng = np.random.default_rng(7)
    br = G1Bridge(cfg, BridgeConfig(resume_duration=0.0, delay=0.0))
    t, out, dts = 0.0, [br.tick(0.0, cfg.rest).q], []
    target = cfg.rest
    for _ in range(6000):
        dt = DT * (1.0 if rng.random() > 0.02 else rng.uniform(1.0, 4.0))  # a few stalled ticks
        t += dt
        if rng.random() < 0.15:
            target = rng.uniform(cfg.lower - 0.5, cfg.upper + 0.5)
        br.command(t, target, now=t)
        out.append(br.tick(t, None).q)
        dts.append(min(dt, 2 * DT))  # a late tick is only allowed two ticks of motion
    Q, dts = np.array(out), np.array(dts)
    v = np.diff(Q, axis=0) / dts[:, None]
    assert np.all(np.abs(v) <= cfg.cap_vel * (1 + 1e-9))
    assert np.all(np.abs(np.diff(v, axis=0)) <= cfg.cap_acc * dts[1:, None] * (1 + 1e-6) + 1e-9)
    assert np.all(Q >= cfg.lower - 1e-12) and np.all(Q <= cfg.upper + 1e-12)


def test_bridge_rejects_bad_commands_without_losing_state(cfg):
    br = G1Bridge(cfg, BridgeConfig())
    br.tick(10.0, cfg.rest)
    good = cfg.rest + 0.01
    assert br.command(10.0, good, now=10.0)[0]
    bad = [
        ((10.0, np.full(cfg.dim, np.nan)), "non_finite"),
        ((10.0, np.zeros(5)), "bad_shape"),
        ((30.0, good), "future_stamp"),
        ((5.0, good), "stale_stamp"),
    ]
    for (stamp, q), reason in bad:
        assert br.command(stamp, q, now=10.0) == (False, reason)
    assert br.command(None, good, now=10.01)[0]  # unstamped means now
    assert br.accepted == 2 and sum(br.rejected.values()) == 4
    o = br.tick(10.1, cfg.rest)
    assert o.state is State.ACTIVE and np.all(np.isfinite(o.q))
    assert br.tick(10.2, np.full(cfg.dim, np.nan)) is not None  # bad measured pose is ignored


def test_estop_latches_until_rearm_then_resumes_smoothly_from_the_measured_pose(cfg):
    c = BridgeConfig(resume_duration=0.5)
    br = G1Bridge(cfg, c)
    br.tick(0.0, cfg.rest)
    t = 0.0
    for k in range(300):
        t = k * DT
        if k % 6 == 0:
            br.command(t, sine_pose(cfg, t), now=t)
        br.tick(t, None)
    moving = br.last.q.copy()
    t_e = t + 0.001  # e-stop between two ticks
    assert br.set_estop(True, t_e)
    first = br.tick(t_e, None)  # the node ticks at once on an e-stop
    assert first.hold and first.state is State.ESTOP
    np.testing.assert_allclose(first.q, moving)
    for k in range(1, 200):  # new commands keep coming: all ignored
        tk = t_e + k * DT
        assert br.command(tk, sine_pose(cfg, tk), now=tk) == (False, "estop")
        o = br.tick(tk, None)
        assert o.hold and o.state is State.ESTOP
        np.testing.assert_allclose(o.q, moving)
    t_c = t_e + 200 * DT
    assert br.rearm(t_c, None) == (False, "/robot/estop is still true: publish false first")
    assert not br.set_estop(False, t_c)  # a cleared topic does not release it
    assert br.command(t_c, sine_pose(cfg, t_c), now=t_c) == (False, "estop")
    assert br.tick(t_c, None).state is State.ESTOP
    sagged = cfg.clip(moving - 0.2)  # the measured pose: the arms were pushed while stopped
    ok, _ = br.rearm(t_c + DT, sagged)
    assert ok and br.tick(t_c + DT, sagged).state is State.HOLD
    np.testing.assert_allclose(br.last.q, sagged)  # from the measured pose, not the old command
    outs = []
    for k in range(2, 600):
        tk = t_c + k * DT
        if k % 6 == 2:
            br.command(tk, sine_pose(cfg, tk), now=tk)
        outs.append((tk, br.tick(tk, None)))
    assert outs[0][1].state is State.ACTIVE and not outs[0][1].hold
    vr, ar = caps_exceeded(cfg, np.array([sagged, *[o.q for _, o in outs]]), DT)
    assert vr <= 1 + 1e-9 and ar <= 1 + 1e-6  # blends back in, no jump to the stream
    tk, o = outs[-1]
    np.testing.assert_allclose(o.q, sine_pose(cfg, tk - c.delay), atol=0.01)
    restarted = G1Bridge(cfg, c, estopped=True)  # an e-stop latched on disk before this bridge started
    assert restarted.tick(0.0, cfg.rest).state is State.ESTOP and restarted.last.hold
    assert restarted.command(0.0, cfg.rest, now=0.0) == (False, "estop")
    assert restarted.rearm(0.1, cfg.rest)[0]  # no e-stop on the topic since the start: re-arm allowed
    # held within its tracking error of the measured pose: the re-arm keeps the held command (no step)
    held = G1Bridge(cfg, c)
    held.tick(0.0, cfg.rest)
    held.set_estop(True, 0.1)
    frozen = held.tick(0.1, None).q
    held.set_estop(False, 0.2)
    assert held.rearm(0.3, frozen + 0.01)[0]
    np.testing.assert_allclose(held.tick(0.3, None).q, frozen)


def test_estop_damp_mode_releases_stiffness(cfg):
    br = G1Bridge(cfg, BridgeConfig(estop_mode="damp", damp_kd_scale=2.0))
    br.tick(0.0, cfg.rest)
    br.set_estop(True, 0.01)
    meas = cfg.clip(cfg.rest + 0.05)
    o = br.tick(0.01, meas)
    assert o.hold and np.all(o.kp == 0)
    np.testing.assert_allclose(o.kd, 2.0 * cfg.kd)
    np.testing.assert_allclose(o.q, meas)
    np.testing.assert_allclose(o.dq, 0)


def test_watchdog_timeout_in_the_bridge(cfg):
    c = BridgeConfig(command_timeout=0.2, hold_duration=0.3, return_to_rest=True)
    br = G1Bridge(cfg, c)
    br.tick(0.0, cfg.rest)
    for k in range(100):
        t = k * DT
        if k % 6 == 0:
            br.command(t, sine_pose(cfg, t), now=t)
        br.tick(t, None)
    last_cmd = 96 * DT
    assert br.tick(last_cmd + 0.199, None).state is State.ACTIVE
    o = br.tick(last_cmd + 0.2 + DT, None)
    assert o.state is State.HOLD and o.hold
    # the hold is where the motion stops within the caps: the waist (1 rad/s, 8 rad/s^2) was still
    # catching up with the stream, so it brakes for up to 1/8 s; then nothing moves
    stop = br.limiter.stopping_point()
    qs = [br.tick(t, None).q for t in np.arange(last_cmd + 0.21, last_cmd + 0.2 + 0.3, DT)]
    settled = qs[int(0.13 / DT) :]
    np.testing.assert_allclose(settled, np.broadcast_to(settled[0], (len(settled), cfg.dim)))
    assert np.all(np.abs(settled[0] - o.q) <= np.abs(stop - o.q) + 0.01)  # no further than braking takes it
    assert br.tick(last_cmd + 0.2 + 0.31, None).state is State.RAMP_TO_REST


def test_bridge_config_validation():
    with pytest.raises(ValueError, match="interpolation"):
        BridgeConfig(interpolation="spline")
    with pytest.raises(ValueError, match="estop_mode"):
        BridgeConfig(estop_mode="off")
    with pytest.raises(ValueError):
        BridgeConfig(control_rate=0)
    with pytest.raises(ValueError):
        BridgeConfig(delay=float("nan"))
    with pytest.raises(ValueError, match="unknown"):
        BridgeConfig.from_mapping({"control_rat": 100.0})
    with pytest.raises(ValueError, match="return_to_rest"):
        BridgeConfig(return_to_rest="yes")


def test_robot_yaml_caps_per_kind_and_couplings(cfg):
    from robogesture.robot import joint_kind

    assert cfg.cap_vel is not None and cfg.cap_acc is not None
    assert np.all(cfg.cap_vel <= cfg.vel_limit) and np.all(np.isfinite(cfg.cap_acc))
    assert np.all(
        cfg.cap_vel[cfg.indices("left_arm", "right_arm")] < 0.25 * cfg.vel_limit[cfg.indices("left_arm", "right_arm")]
    )
    for c in cfg.couplings:  # a coupled joint may move ratio x its driver (it follows it on the hand)
        i, d = cfg.index(c.joint), cfg.index(c.of)
        assert cfg.cap_vel[i] == pytest.approx(min(cfg.vel_limit[i], c.ratio * cfg.cap_vel[d]))
        assert cfg.cap_acc[i] == pytest.approx(c.ratio * cfg.cap_acc[d])
    kinds = {joint_kind(g) for g in cfg.groups}
    assert kinds == {"waist", "arm", "hand"}


# ---------------------------------------------------------------------------------------------- CRC
# The reference: Unitree's crc32_core written out literally, bit by bit over 32-bit words, and an
# independent packing of the C struct. Nothing below uses robogesture.bridge.unitree's own code.
def ref_crc32_core(words) -> int:
    crc, poly = 0xFFFFFFFF, 0x04C11DB7
    for w in words:
        xbit = 1 << 31
        for _ in range(32):
            if crc & 0x80000000:
                crc = ((crc << 1) & 0xFFFFFFFF) ^ poly
            else:
                crc = (crc << 1) & 0xFFFFFFFF
            if w & xbit:
                crc ^= poly
            xbit >>= 1
    return crc


def ref_crc_bits(data: bytes) -> int:
    """Generic MSB-first CRC over a byte stream (same polynomial/init), to check against the catalogue."""
    crc = 0xFFFFFFFF
    for byte in data:
        for bit in range(7, -1, -1):
            fb = ((crc >> 31) ^ (byte >> bit)) & 1
            crc = ((crc << 1) & 0xFFFFFFFF) ^ (0x04C11DB7 if fb else 0)
    return crc


def ref_lowcmd_words(msg) -> list[int]:
    raw = bytearray()
    raw += bytes([msg.mode_pr, msg.mode_machine, 0, 0])
    for m in msg.motor_cmd:
        raw += bytes([m.mode, 0, 0, 0])
        raw += struct.pack("<fffff", m.q, m.dq, m.tau, m.kp, m.kd)
        raw += struct.pack("<I", m.reserve)
    raw += struct.pack("<4I", *msg.reserve)
    assert len(raw) == 1000  # the crc word (1004th..) is excluded
    return [int.from_bytes(raw[i : i + 4], "little") for i in range(0, len(raw), 4)]


def test_crc_engine_matches_the_catalogue_check_value():
    # CRC-32/MPEG-2 (poly 04C11DB7, init FFFFFFFF, no reflection, no xorout): check("123456789") = 0376E6E7
    assert ref_crc_bits(b"123456789") == 0x0376E6E7
    assert unitree.crc32_bytes(b"123456789") == 0x0376E6E7
    assert zlib.crc32(b"123456789") != 0x0376E6E7  # the common (reflected) CRC-32 is not the robot's


def test_crc32_core_matches_reference_on_words():
    rng = np.random.default_rng(1)
    for n in (1, 2, 7, 250):
        words = rng.integers(0, 2**32, n, dtype=np.uint64).astype(np.uint32)
        assert unitree.crc32_core(words) == ref_crc32_core(words.tolist())
    # word order is MSB first: one word equals its big-endian bytes through the bit-level engine
    assert ref_crc32_core([0x31323334, 0x35363738]) == ref_crc_bits(b"12345678")
    assert unitree.crc32_core([0x31323334]) == ref_crc_bits(b"1234") != ref_crc_bits(b"4321")


def test_lowcmd_fields_and_crc_against_reference(cfg):
    rng = np.random.default_rng(2)
    q = cfg.clip(cfg.rest + rng.normal(0, 0.2, cfg.dim))
    dq = rng.normal(0, 0.5, cfg.dim)
    msg = unitree.build_lowcmd(cfg, q, dq, cfg.kp, cfg.kd, weight=0.37, mode_machine=5)
    assert unitree.LOWCMD_SIZE == 1004 and len(unitree.pack_lowcmd(msg)) == 1004
    assert msg.crc == ref_crc32_core(ref_lowcmd_words(msg))
    # the motor map, typed from the facts: waist 12-14, left arm 15-21, right arm 22-28
    order = ["waist_yaw", "waist_roll", "waist_pitch"] + [
        f"{s}_{j}"
        for s in ("left", "right")
        for j in ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_roll", "wrist_pitch", "wrist_yaw")
    ]
    for motor, name in enumerate(order, start=12):
        m, i = msg.motor_cmd[motor], cfg.index(name)
        assert m.mode == 1 and m.tau == 0.0
        assert m.q == pytest.approx(q[i], abs=1e-6) and m.dq == pytest.approx(dq[i], abs=1e-6)
        assert (m.kp, m.kd) == ((240.0, 6.0) if name.startswith("waist") else (60.0, 1.5))
    assert all(msg.motor_cmd[k].mode == 0 and msg.motor_cmd[k].kp == 0 for k in (*range(12), *range(30, 35)))
    assert msg.motor_cmd[29].q == pytest.approx(0.37) and msg.motor_cmd[29].mode == 0
    assert msg.mode_machine == 5 and msg.mode_pr == 0
    # the crc covers the fields: any change changes it
    moved = unitree.build_lowcmd(cfg, q, dq, cfg.kp, cfg.kd, weight=0.38, mode_machine=5)
    assert moved.crc != msg.crc and moved.crc == ref_crc32_core(ref_lowcmd_words(moved))
    # and survives CDR serialisation (the subscriber recomputes it from float32 fields)
    back = unitree.LowCmd_.deserialize(msg.serialize())
    assert ref_crc32_core(ref_lowcmd_words(back)) == msg.crc


# ---------------------------------------------------------------------------------------------- BrainCo
FACTS_DRIVER_RANGE = {  # channel -> (left joint driving it, upper limit), from the facts table
    "thumb": ("thumb_proximal", 1.0472),
    "thumb_aux": ("thumb_metacarpal", 1.5184),
    "index": ("index_proximal", 1.4661),
    "middle": ("middle_proximal", 1.4661),
    "ring": ("ring_proximal", 1.4661),
    "pinky": ("pinky_proximal", 1.4661),
}


def test_brainco_mapping_of_coupled_poses(cfg):
    hm = unitree.HandMapping(cfg)
    rng = np.random.default_rng(3)
    assert list(unitree.BRAINCO_CHANNELS) == list(FACTS_DRIVER_RANGE)
    for _ in range(20):
        q = cfg.apply_coupling(rng.uniform(cfg.lower, cfg.upper))
        for side in ("left", "right"):
            ch = hm.to_channels(q, side)
            want = [q[cfg.index(f"{side}_{j}")] / hi for j, hi in FACTS_DRIVER_RANGE.values()]
            np.testing.assert_allclose(ch, want, atol=1e-9)
            back = hm.from_channels(ch, side, q)
            np.testing.assert_allclose(back, q, atol=1e-9)  # exact round trip for coupled poses
    # fully closed: 1.155 x 1.4661 = 1.69335 is clipped to the distal limit 1.693, still channel 1
    open_q, closed_q = cfg.lower.copy(), cfg.apply_coupling(cfg.upper)
    for side in ("left", "right"):
        np.testing.assert_allclose(hm.to_channels(open_q, side), 0.0)
        np.testing.assert_allclose(hm.to_channels(closed_q, side), 1.0)


def test_brainco_mapping_fits_uncoupled_poses_by_least_squares(cfg):
    hm = unitree.HandMapping(cfg)
    q = cfg.lower.copy()
    q[cfg.index("left_index_distal")] = 1.155  # distal curled, proximal open: not a real-hand pose
    ch = hm.to_channels(q, "left")
    # driver fit d = (0 + 1.155 * 1.155) / (1 + 1.155^2)
    assert ch[2] == pytest.approx((1.155**2 / (1 + 1.155**2)) / 1.4661)
    assert ch[3] == 0 and hm.to_channels(q, "right")[2] == 0
    cmd = unitree.build_hand_cmd(ch, speed=0.5)
    assert len(cmd.cmds) == 6 and cmd.cmds[2].q == pytest.approx(ch[2], abs=1e-6) and cmd.cmds[0].dq == 0.5


def test_cyclonedds_config_is_loopback_only_unless_allowed():
    xml = unitree.cyclonedds_config()
    assert '<NetworkInterface name="lo"/>' in xml
    assert 'address="127.0.0.1"' in unitree.cyclonedds_config("127.0.0.1")
    with pytest.raises(ValueError, match="loopback"):
        unitree.cyclonedds_config("eth0")
    assert 'name="eth0"' in unitree.cyclonedds_config("eth0", allow_network=True)
    with pytest.raises(ValueError):
        unitree.cyclonedds_config('lo"/><x', allow_network=True)


# ---------------------------------------------------------------------------------------------- closed loop
def closed_loop(cfg, sim, bridge, traj, t_end, t_cmd_end, fps=30, rate=200):
    """Bridge at ``rate`` Hz + sim at 500 Hz in simulated time; commands at ``fps`` until t_cmd_end."""
    log = []
    n = round(t_end / sim.timestep)
    next_cmd, next_tick = 0.0, 0.0
    for k in range(n):
        t = k * sim.timestep
        if t + 1e-9 >= next_cmd and t < t_cmd_end:
            bridge.command(t, traj(t), now=t)
            next_cmd += 1 / fps
        if t + 1e-9 >= next_tick:
            o = bridge.tick(t, sim.q)
            if o is not None:
                sim.set_targets(o.q, o.dq, o.kp, o.kd, o.tau)
            next_tick += 1 / rate
        sim.step()
        log.append((sim.time, sim.q))
    return log


def test_bridge_drives_sim_tracks_commands_then_rests(cfg):
    from robogesture.sim.stage import SimStage

    sim = SimStage(cfg, contacts=False)
    c = BridgeConfig(hold_duration=0.5, ramp_duration=1.0, return_to_rest=True)
    br = G1Bridge(cfg, c, feedforward=GravityCompensation(sim.robot))

    def traj(t):
        return cfg.clip(sine_pose(cfg, t))

    log = closed_loop(cfg, sim, br, traj, t_end=5.0, t_cmd_end=3.0)
    err = np.array([np.abs(q - traj(t - c.delay)) for t, q in log if 1.0 < t < 3.0])
    print(f"closed loop: max {err.max():.4f} rad, rms {np.sqrt((err**2).mean()):.4f} rad")
    assert err.max() < 0.05 and np.sqrt((err**2).mean()) < 0.01
    assert br.state is State.REST
    np.testing.assert_allclose(log[-1][1], cfg.rest, atol=0.01)


def test_gravity_feedforward_removes_the_sag(cfg):
    from robogesture.sim.stage import SimStage

    sag = {}
    for ff in (False, True):
        sim = SimStage(cfg, contacts=False)
        br = G1Bridge(cfg, BridgeConfig(), feedforward=GravityCompensation(sim.robot) if ff else None)
        pose = cfg.rest.copy()
        pose[cfg.index("left_shoulder_pitch")] = -1.2  # arm raised forward: gravity pulls it down
        closed_loop(cfg, sim, br, lambda t, pose=pose: pose, t_end=4.0, t_cmd_end=4.0)  # settled after ~3 s
        sag[ff] = abs(sim.q[cfg.index("left_shoulder_pitch")] - pose[cfg.index("left_shoulder_pitch")])
    print(f"shoulder pitch error: without feed-forward {sag[False]:.4f} rad, with {sag[True]:.4f} rad")
    assert sag[False] > 0.05 and sag[True] < 0.002


# ---------------------------------------------------------------------------------------------- sim stage
def test_sim_counts_self_contacts_and_rejects_bad_targets(cfg):
    from robogesture.sim.stage import SimStage

    sim = SimStage(cfg)
    assert sim.model.opt.timestep == 0.002
    sim.step(10)
    assert sim.check_contacts() == 0 and sim.contact_frames == 0
    pose = cfg.rest.copy()
    pose[cfg.index("left_shoulder_roll")] = -0.9  # adducted through the torso (no physical contacts)
    gc = GravityCompensation(sim.robot)
    for _ in range(400):
        sim.set_targets(pose, np.zeros(cfg.dim), cfg.kp, cfg.kd, gc(pose))
        sim.step()
    assert sim.check_contacts() > 0 and sim.contact_frames == 1 and sim.checked_frames == 2
    assert any("torso" in c for c in sim.last_contacts)
    before = sim.q_target.copy()
    with pytest.raises(ValueError, match="NaN"):
        sim.set_targets(np.full(cfg.dim, np.nan), np.zeros(cfg.dim), cfg.kp, cfg.kd, np.zeros(cfg.dim))
    with pytest.raises(ValueError, match="shape"):
        sim.set_targets(np.zeros(3), np.zeros(cfg.dim), cfg.kp, cfg.kd, np.zeros(cfg.dim))
    np.testing.assert_array_equal(sim.q_target, before)
    with pytest.raises(ValueError):
        SimStage(cfg, timestep=0.01, contacts=False)  # below 500 Hz physics


def test_sim_holds_initial_pose_before_commands(cfg):
    from robogesture.sim.stage import SimStage

    sim = SimStage(cfg, contacts=False)
    sim.step(500)  # 1 s with no commands: own gravity compensation holds the rest pose
    assert np.abs(sim.q - cfg.rest).max() < 0.005


def test_sim_records_video(cfg, tmp_path):
    pytest.importorskip("imageio")
    import imageio.v3 as iio

    from robogesture.sim.stage import SimStage

    sim = SimStage(cfg, contacts=False)
    sim.start_recording(fps=30)
    sim.step(100)  # 0.2 s
    assert len(sim.video_frames) == 7  # t = 0, 1/30, ..., 6/30
    out = sim.write_video(tmp_path / "sim.mp4", 160, 128)
    frames = list(iio.imiter(out))
    assert len(frames) == 7 and frames[0].shape == (128, 160, 3)
