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


# ---------------------------------------------------------------------------------------------- watchdog
def test_watchdog_state_machine_in_simulated_time():
    wd = Watchdog(timeout=0.2, hold_duration=1.0, ramp_duration=2.0)
    assert wd.update(0.0) is State.HOLD  # no command ever: hold, then ramp to rest
    assert wd.update(0.99) is State.HOLD and wd.update(1.0) is State.RAMP_TO_REST
    assert wd.ramp_fraction(1.0) == 0.0 and wd.ramp_fraction(2.0) == pytest.approx(0.5)
    assert wd.update(3.0) is State.REST and wd.ramp_fraction(3.0) == 1.0
    assert wd.command(3.5) and wd.update(3.5) is State.ACTIVE
    assert wd.update(3.699) is State.ACTIVE  # within the timeout: still active
    assert wd.update(3.7001) is State.HOLD
    assert wd.command(3.8) and wd.update(3.8) is State.ACTIVE
    assert wd.estop(True, 3.9) and wd.update(3.9) is State.ESTOP
    assert not wd.command(4.0) and wd.update(100.0) is State.ESTOP  # latched: no timers, no commands
    assert not wd.estop(True, 100.0)  # already latched
    assert wd.estop(False, 101.0) and wd.update(101.0) is State.HOLD  # cleared: hold, not resume
    assert wd.update(102.0) is State.RAMP_TO_REST
    ramp = Watchdog(1, 0, 1)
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


def test_bridge_waits_for_measured_pose_holds_then_ramps_to_rest(cfg):
    c = BridgeConfig(hold_duration=0.5, ramp_duration=1.0)
    br = G1Bridge(cfg, c)
    assert br.tick(0.0, None) is None  # no measured pose: no command at all
    q0 = cfg.clip(cfg.rest + 0.3)
    hold = run_ticks(br, 0.0, 0.5, q0)
    assert all(t.hold and t.state is State.HOLD for t in hold)
    np.testing.assert_allclose([t.q for t in hold], np.broadcast_to(q0, (len(hold), cfg.dim)))
    np.testing.assert_allclose(hold[-1].dq, 0)
    ramp = run_ticks(br, 0.5, 1.5, q0)
    assert all(t.state is State.RAMP_TO_REST for t in ramp[1:])
    dist = [np.abs(t.q - cfg.rest).max() for t in ramp]
    assert np.all(np.diff(dist) <= 1e-12) and dist[0] > 0.25
    rest = run_ticks(br, 1.5, 1.6, q0)
    assert rest[-1].state is State.REST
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


def test_bridge_limits_steps_to_joint_and_velocity_limits(cfg):
    br = G1Bridge(cfg, BridgeConfig(resume_duration=0.0, delay=0.0))
    br.tick(0.0, cfg.rest)
    far = cfg.upper + 1.0  # beyond every limit: accepted, clamped
    assert br.command(0.0, far, now=0.0) == (True, "ok") and br.out_of_limits == 1
    prev = cfg.rest.copy()
    for t in np.arange(DT, 1.0, DT):
        br.command(t, far, now=t)
        o = br.tick(t, None)
        assert np.all(np.abs(o.q - prev) <= cfg.vel_limit * DT + 1e-9)
        assert np.all(o.q <= cfg.upper + 1e-12) and np.all(np.abs(o.dq) <= cfg.vel_limit + 1e-9)
        prev = o.q
    np.testing.assert_allclose(prev, cfg.upper)
    assert br.clamped_ticks > 0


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


def test_estop_stops_following_within_one_tick_and_clear_resumes_smoothly(cfg):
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
    assert br.set_estop(False, t_c)
    assert br.tick(t_c, None).state is State.HOLD  # cleared: hold until a command
    outs = []
    for k in range(1, 300):
        tk = t_c + k * DT
        if k % 6 == 1:
            br.command(tk, sine_pose(cfg, tk), now=tk)
        outs.append((tk, br.tick(tk, None)))
    assert outs[0][1].state is State.ACTIVE and not outs[0][1].hold
    steps = np.abs(np.diff([o.q for _, o in outs], axis=0)).max()
    assert steps < 0.01  # blends back in (0.5 s minimum jerk), no jump to the stream
    tk, o = outs[-1]
    np.testing.assert_allclose(o.q, sine_pose(cfg, tk - c.delay), atol=0.01)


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
    c = BridgeConfig(command_timeout=0.2, hold_duration=0.3)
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
    held = o.q.copy()
    for t in np.arange(last_cmd + 0.21, last_cmd + 0.2 + 0.3, DT):
        np.testing.assert_allclose(br.tick(t, None).q, held)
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
        f"{s}_{j}" for s in ("left", "right")
        for j in ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_roll", "wrist_pitch", "wrist_yaw")
    ]  # fmt: skip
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
    from robogesture_sim.sim import SimStage

    sim = SimStage(cfg, contacts=False)
    c = BridgeConfig(hold_duration=0.5, ramp_duration=1.0)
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
    from robogesture_sim.sim import SimStage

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
    from robogesture_sim.sim import SimStage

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
    from robogesture_sim.sim import SimStage

    sim = SimStage(cfg, contacts=False)
    sim.step(500)  # 1 s with no commands: own gravity compensation holds the rest pose
    assert np.abs(sim.q - cfg.rest).max() < 0.005


def test_sim_records_video(cfg, tmp_path):
    pytest.importorskip("imageio")
    import imageio.v3 as iio

    from robogesture_sim.sim import SimStage

    sim = SimStage(cfg, contacts=False)
    sim.start_recording(fps=30)
    sim.step(100)  # 0.2 s
    assert len(sim.video_frames) == 7  # t = 0, 1/30, ..., 6/30
    out = sim.write_video(tmp_path / "sim.mp4", 160, 128)
    frames = list(iio.imiter(out))
    assert len(frames) == 7 and frames[0].shape == (128, 160, 3)
