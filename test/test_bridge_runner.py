"""BridgeRunner (robogesture.bridge.runner), the g1_bridge node's logic, on a simulated clock.

The sim backend (no DDS): set-up from the parameters, the measured pose's freshness, the e-stop
latched on disk and the re-arm with its settle time, the arms' handover decision on a real
G1Bridge, the control-rate window and the /diagnostics level, message and keys. The clock the
runner times its settle and rate window with advances by hand, as do the control times; the unitree
backend itself is tested over DDS in test_unitree_dds.py.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from robogesture.bridge import G1Bridge, State
from robogesture.bridge.runner import DEFAULT_RATE, REARM_SETTLE_S, BridgeRunner, handover_reason, unitree_backend
from robogesture.node_params import G1BridgeParams
from robogesture.node_status import ERROR, OK, WARN
from robogesture.robot import RobotConfig

T0 = 1_700_000_000.0  # control times on the ROS (epoch) time base, like the node's
DT = 1 / 200


@pytest.fixture(scope="module")
def cfg() -> RobotConfig:
    return RobotConfig.load()


class SimClock:
    """Monotonic seconds advanced by hand (the runner's ``clock``)."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def params(tmp_path, **kw) -> G1BridgeParams:
    return G1BridgeParams(estop_latch_file=str(tmp_path / "estop.json"), gravity_ff=False, **kw)


def run(runner: BridgeRunner, clock: SimClock, t: float, t_end: float, q=None) -> float:
    """Tick at 200 Hz from ``t`` to ``t_end`` (ROS time; the clock advances alike), feeding ``q`` as
    /joint_states each tick when given; returns the time reached."""
    while t < t_end - 1e-9:
        t += DT
        clock.t += DT
        if q is not None:
            runner.on_measured(q, t)
        if runner.tick(t) is not None:
            runner.tick_done(0.1)
    return t


def test_setup_from_the_parameters(cfg, tmp_path):
    clock = SimClock()
    r = BridgeRunner(params(tmp_path), cfg, T0, clock=clock)
    assert r.config.control_rate == DEFAULT_RATE["sim"] == 200.0 and r.config.dt == pytest.approx(DT)
    assert not r.gravity_ff and r.bridge.feedforward is None and r.unitree is None
    assert r.bridge.state is State.HOLD and r.estop_latched_at is None and r.notes.drain() == []
    assert "backend sim, 200 Hz" in r.describe() and "gravity feed-forward off" in r.describe()
    r100 = BridgeRunner(params(tmp_path, control_rate=100.0), cfg, T0, clock=clock)
    assert r100.config.control_rate == 100.0
    assert unitree_backend(params(tmp_path), cfg) is None  # the sim backend: no DDS at all
    # gravity feed-forward is the sim backend's (the unitree backend's torques are the robot's own)
    with_ff = BridgeRunner(replace(params(tmp_path), gravity_ff=True), cfg, T0, clock=clock)
    assert with_ff.gravity_ff and with_ff.bridge.feedforward is not None


def test_measured_pose_counts_while_fresh_and_the_bridge_waits_for_it(cfg, tmp_path):
    clock = SimClock()
    r = BridgeRunner(params(tmp_path, measured_timeout=0.5), cfg, T0, clock=clock)
    assert r.measured(T0) is None and r.tick(T0) is None  # nothing measured: no targets
    level, message, values = r.status(T0, {})
    assert (level, message) == (WARN, "waiting for the measured pose (/joint_states)")
    assert math.isnan(values["measured_age_s"]) and values["initialized"] is False
    r.on_measured(cfg.rest, T0 + 1.0)
    assert r.measured(T0 + 1.5) is cfg.rest  # 0.5 s old: still counts
    assert r.measured(T0 + 1.5001) is None
    assert r.tick(T0 + 1.6) is None  # too old to start from
    t = run(r, clock, T0 + 1.7, T0 + 2.0, cfg.rest)  # /joint_states again, each tick
    np.testing.assert_allclose(r.bridge.last.q, cfg.rest)
    level, message, values = r.status(t, {})
    assert (level, message) == (OK, "no commands: HOLD")
    assert values["measured_age_s"] == pytest.approx(0.0, abs=1e-9)
    r.command(t, cfg.rest, now=t)
    t = run(r, clock, t, t + 0.01)
    assert r.status(t, {})[:2] == (OK, "following /robot/joint_cmd")
    r.bad_message()
    assert r.status(t, {})[2]["rejected.bad_message"] == 1


def test_estop_latches_on_disk_and_rearm_waits_for_the_settle_and_a_cleared_topic(cfg, tmp_path):
    clock = SimClock()
    p = params(tmp_path)
    r = BridgeRunner(p, cfg, T0, clock=clock)
    t = run(r, clock, T0, T0 + 0.1, cfg.rest)
    assert r.estop(False, t) is False and r.notes.drain() == []  # a false without an e-stop: nothing
    assert r.estop(True, t) is True  # latched: the node ticks at once, then writes the latch
    assert r.tick(t).state is State.ESTOP
    r.latch_estop(t)
    assert r.latch.engaged and r.latch.read()["reason"] == "/robot/estop" and r.estop_latched_at == t
    assert [n.level for n in r.notes.drain()] == ["warn"]
    assert r.estop(True, t + 0.01) is False  # repeated samples change nothing
    level, message, values = r.status(t, {})
    assert (level, message) == (WARN, "e-stop latched: publish /robot/estop false, then call /robot/rearm")
    assert values["estop_latched_at"] == t and values["estop_topic_clear"] is False
    # the settle is over (the runner started 0.1 s ago, but the topic is still true)
    clock.t += REARM_SETTLE_S
    ok, reason = r.rearm(t)
    assert not ok and reason == "/robot/estop is still true: publish false first"
    assert r.status(t, {})[2]["rearm_refused"] == reason
    assert r.estop(False, t + 0.02) is False
    (note,) = r.notes.drain()
    assert (note.level, note.text) == ("info", "/robot/estop cleared: still stopped until /robot/rearm is called")
    assert r.status(t, {})[:2] == (WARN, "e-stop latched: call /robot/rearm")
    ok, reason = r.rearm(t + 0.03)
    assert ok and reason == "re-armed: holding until the next command"
    assert not r.latch.engaged and r.rearms == 1 and r.estop_latched_at is None
    values = r.status(t + 0.03, {})[2]
    assert values["rearm_refused"] == "" and values["rearms"] == 1 and values["estop_latched_at"] == ""
    assert r.rearm(t + 0.04) == (False, "not e-stopped")

    # a restart while the latch is on disk: stopped from the start, and no re-arm within the settle
    r.estop(True, t + 0.1)
    r.latch_estop(t + 0.1)
    clock2 = SimClock()
    again = BridgeRunner(p, cfg, T0 + 10, clock=clock2)
    assert again.bridge.state is State.ESTOP and again.estop_latched_at == T0 + 10
    (note,) = again.notes.drain()
    assert note.level == "warn" and "an e-stop is latched on disk" in note.text and "starting stopped" in note.text
    t = run(again, clock2, T0 + 10, T0 + 10.5, cfg.rest)
    ok, reason = again.rearm(t)
    assert not ok and reason.startswith(f"started {REARM_SETTLE_S:g} s ago at most")
    clock2.t += REARM_SETTLE_S  # no e-stop seen on the topic since the start: allowed after the settle
    assert again.rearm(t) == (True, "re-armed: holding until the next command")
    assert not again.latch.engaged


def test_an_unwritable_latch_is_an_error_but_still_stops(cfg, tmp_path):
    blocker = tmp_path / "not_a_dir"
    blocker.write_text("")
    p = G1BridgeParams(estop_latch_file=str(blocker / "estop.json"), gravity_ff=False)
    clock = SimClock()
    r = BridgeRunner(p, cfg, T0, clock=clock)
    t = run(r, clock, T0, T0 + 0.1, cfg.rest)
    assert r.estop(True, t)
    r.latch_estop(t)
    assert r.bridge.state is State.ESTOP
    error, warn = r.notes.drain()
    assert error.level == "error" and error.text.startswith(f"cannot write the e-stop latch {blocker / 'estop.json'}")
    assert warn.level == "warn"
    level, message, _ = r.status(t, {})
    assert level == ERROR and message == r.latch_error == error.text


def test_handover_reason_on_a_real_bridge(cfg):
    br = G1Bridge(cfg, replace(G1BridgeParams().bridge_config(50.0), hold_duration=1.0))
    assert handover_reason(br, 0.0, lowstate_fresh=False, release_on_idle=True) == "rt/lowstate is stale"
    br.tick(0.0, cfg.rest)
    assert handover_reason(br, 0.0, True, True) == ""  # holding since the start, never commanded: keep
    t = 0.0
    for k in range(1, 50):  # a 1 s stream at 50 Hz
        t = k / 50
        br.command(t, cfg.rest, now=t)
        br.tick(t, None)
    assert br.state is State.ACTIVE and handover_reason(br, t, True, True) == ""
    while br.state is not State.HOLD:  # the stream stopped: HOLD after command_timeout
        t += 0.02
        br.tick(t, None)
    since = br.watchdog.since
    assert handover_reason(br, since + 0.99, True, True) == ""
    assert handover_reason(br, since + 1.0, True, True) == "the stream stopped"
    assert handover_reason(br, since + 1.0, True, False) == ""  # release_on_idle off: keep holding
    assert handover_reason(br, since + 1.0, False, False) == "rt/lowstate is stale"


def test_control_rate_over_one_second_windows(cfg, tmp_path):
    clock = SimClock()
    r = BridgeRunner(params(tmp_path), cfg, T0, clock=clock)
    assert r.status(T0, {})[2]["control_rate_hz"] == 0.0
    t = run(r, clock, T0, T0 + 0.9, cfg.rest)
    assert r.measured_rate == 0.0  # the first window is not over yet
    run(r, clock, t, T0 + 1.5, cfg.rest)
    assert r.measured_rate == pytest.approx(200.0, rel=0.01)
    for _ in range(300):  # half the rate for 3 s: the last whole window saw 100 ticks a second
        clock.t += 0.01
        r.tick_done(0.2)
    assert r.measured_rate == pytest.approx(100.0, rel=0.02)
    values = r.status(T0 + 2, {})[2]
    assert values["tick_ms_median"] == pytest.approx(0.2) and values["tick_ms_p99"] == pytest.approx(0.2)


def test_status_keys_in_the_documented_order(cfg, tmp_path):
    clock = SimClock()
    r = BridgeRunner(params(tmp_path), cfg, T0, clock=clock)
    node = {"parameter_changes": 2, "joint_cmd_errors": 0, "joint_cmd_last_error": ""}
    keys = list(r.status(T0, node)[2])
    stage = list(r.bridge.status())
    assert keys == [
        "backend",
        "control_rate_hz",
        "control_rate_setting_hz",
        *stage,
        "tick_ms_median",
        "tick_ms_p99",
        "measured_age_s",
        "estop_latched_at",
        "estop_latch_file",
        "rt_priority",
        "rt_error",
        "estop_topic_clear",
        "rearms",
        "rearm_refused",
        "return_to_rest",
        "vel_scale",
        "gain_scale",
        *node,
        "gravity_ff",
    ]
    values = r.status(T0, node)[2]
    assert values["backend"] == "sim" and values["estop_latch_file"] == str(tmp_path / "estop.json")
    assert values["parameter_changes"] == 2 and values["rt_priority"] == 0 and values["rt_error"] == ""
    r.bridge.set_scales(vel_scale=0.5, gain_scale=0.25)
    values = r.status(T0, node)[2]
    assert (values["vel_scale"], values["gain_scale"]) == (0.5, 0.25)
    assert r.config.vel_scale == 1.0  # the configuration as started


def test_levels_are_diagnostic_msgs_levels():
    diagnostic_msgs = pytest.importorskip("diagnostic_msgs.msg")
    status = diagnostic_msgs.DiagnosticStatus
    assert [int.from_bytes(v, "little") for v in (status.OK, status.WARN, status.ERROR)] == [OK, WARN, ERROR]
