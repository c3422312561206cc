"""Fault injection into a running sim graph, judged from outside (scripts/graph.sh faults).

``python -m robogesture_nodes.faults --run-dir RUN --audio FILE --out DIR/faults.json [--only F,F]``

Keeps speech flowing (FILE looped into /audio/input at real time, ``--gap`` s apart) and, one
after the other, injects each fault while the robot is following a stream:

- ``NODE:kill``: SIGKILL; the supervisor restarts the node (RUN/<node>.restarts);
- ``NODE:hang``: SIGSTOP, then SIGCONT after ``--hang`` s, unless the supervisor noticed the silent
  heartbeat first (graph.sh faults runs it with a 4 s heartbeat timeout) and killed and restarted it;
- ``estop``: /robot/estop true for 2 s, false, then the /robot/rearm service;

for NODE in tokenizer, aligner, generator, mpc_filter, g1_bridge. The judge is this process: it
subscribes /robot/joint_cmd and the bridge's /robot/motor_cmd (what the sim's motors get) and
reads RUN's supervisor files. Per fault (``faults`` in faults.json):

- ``detected_s``: fault -> the first sign of it, ``detected_by``: ``supervisor`` (it noticed the
  death or the silent heartbeat), ``hold`` (the bridge holds: a holding /robot/motor_cmd) or ``silence`` (no
  /robot/motor_cmd for 50 ms: the bridge itself is down); None = not detected;
- ``recovered_s``: the node back (ready again after a restart, SIGCONT, re-arm) -> the bridge
  following a stream again (a non-holding /robot/motor_cmd); 0 when the stream never stopped;
- ``max_velocity``, ``max_acceleration``: the largest of the motor commands from the fault to the
  recovery (+1 s), as a ratio to robot.yaml's caps (1.0 = at the cap), ``limit_violations``: joint
  limits + velocity caps exceeded (in motor commands and in /robot/joint_cmd frames); the
  bridge's rule for late ticks applies (a tick later than two periods carries two periods of
  motion), the e-stop's own tick is exempt from the acceleration cap (it freezes the motion), a
  silence of the bridge (its process down) starts a new stretch (a new bridge starts at rest from
  the measured pose), and what float32 positions and float64 stamps can add by rounding is allowed;
- ``held``: the bridge held (any holding motor command) during the fault;
- ``left_graph``: the nodes that left the graph by themselves from the fault to the recovery (a
  restart that came back deaf or mute, RUN/<node>.deaf; docs/GRAPH.md): their own restart is part
  of the recovery, so the judge waits up to ``2 * LEFT_GRAPH_COST_S`` longer for the stream;
- ``ok``: detected, within limits and caps, and back within ``RECOVERY_S`` (5 s) of the return.

``all_ok``: every fault ok.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
import soundfile as sf
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from robogesture.audio.resample import resample
from robogesture.robot import RobotConfig
from robogesture_msgs.msg import AudioChunk, MotorCommand
from robogesture_nodes.common import QOS_ESTOP, QOS_JOINT_CMD, audio_block, pub_qos, to_sec

SR = 16000
BLOCK = 320
STAGES = ("tokenizer", "aligner", "generator", "mpc_filter", "g1_bridge")
FAULTS = tuple(f"{n}:{k}" for n in STAGES for k in ("kill", "hang")) + ("estop",)
RECOVERY_S = 5.0  # the stream must follow again within this long after the node's return
SILENCE_S = 0.05  # no motor command for this long: the bridge is down
RESTART_GAP_S = 0.2  # a gap this long in the motor commands' stamps: a new stretch (the bridge was down)
# the most a restart that came back deaf cost the stream in reports/reliability.md (the 6 s hearing
# timeout, up to 18 s more when the publisher is the one that must leave, the restart itself)
LEFT_GRAPH_COST_S = 27.0


class Judge(Node):
    """Speaks into the graph and records what comes out (monotonic receipt times)."""

    def __init__(self, x: np.ndarray, gap: float) -> None:
        super().__init__("faults_judge")
        self.x, self.gap = x, gap
        self.n = (len(x) + BLOCK - 1) // BLOCK
        self.mc: list[tuple[float, float, bool, np.ndarray]] = []  # (recv, stamp, hold, q)
        self.cmd: list[tuple[float, float, np.ndarray]] = []  # (recv, stamp, q)
        self.audio_pub = self.create_publisher(AudioChunk, "/audio/input", pub_qos("/audio/chunk"))
        self.estop_pub = self.create_publisher(Bool, "/robot/estop", QOS_ESTOP)
        self.rearm = self.create_client(Trigger, "/robot/rearm")
        # reliable and deep: the judge must see every motor command (a lost one would look like a jerk)
        self.create_subscription(MotorCommand, "/robot/motor_cmd", self._on_mc, QoSProfile(depth=400))
        self.create_subscription(JointState, "/robot/joint_cmd", self._on_cmd, QOS_JOINT_CMD)
        self._utt, self._i, self._start, self._next_utt = 0, 0, time.monotonic(), time.monotonic()

    def _on_mc(self, m: MotorCommand) -> None:
        self.mc.append((time.monotonic(), to_sec(m.header.stamp), bool(m.hold), np.array(m.q, np.float64)))

    def _on_cmd(self, m: JointState) -> None:
        self.cmd.append((time.monotonic(), to_sec(m.header.stamp), np.array(m.position, np.float64)))

    def pump(self, seconds: float, until=None) -> bool:
        """Spin and keep the speech flowing for ``seconds`` (or until ``until()``); True if it held."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if until is not None and until():
                return True
            now = time.monotonic()
            if now >= self._next_utt:
                if self._i < self.n and now >= self._start + (self._i + 1) * BLOCK / SR:
                    self.audio_pub.publish(audio_block(self.x, self._i, f"faults-{self._utt}", SR, BLOCK))
                    self._i += 1
                    if self._i == self.n:  # the next repetition after the gap
                        self._utt, self._i = self._utt + 1, 0
                        self._next_utt = now + self.gap
                        self._start = self._next_utt
            rclpy.spin_once(self, timeout_sec=0.002)
        return until is not None and until()

    def following(self, since: float) -> bool:
        return any(not h for t, _, h, _ in self.mc[-20:] if t > since)


def _restarts(run: Path, node: str) -> int:
    try:
        return int((run / f"{node}.restarts").read_text())
    except (OSError, ValueError):
        return 0


def _pid(run: Path, node: str) -> int:
    return int((run / f"{node}.pid").read_text())


def _left_graph(run: Path, since_wall: float) -> list[str]:
    """The nodes that left the graph by themselves (RUN/<node>.deaf written) since ``since_wall``."""
    return sorted(p.stem for p in run.glob("*.deaf") if p.stat().st_mtime >= since_wall)


def judge_window(cfg: RobotConfig, mc, cmd, t0: float, t1: float, control_rate: float, exempt: float | None):
    """(max velocity / cap, max acceleration / cap, limit violations) of the commands in [t0, t1]."""
    rows_all = [(t, s, q) for t, s, _, q in mc if t0 <= t <= t1]
    vmax = amax = 0.0
    violations = 0
    # a gap in the bridge's own stamps (its process down or stopped) starts a new stretch
    cuts = [0] + [k for k in range(1, len(rows_all)) if rows_all[k][1] - rows_all[k - 1][1] > RESTART_GAP_S]
    cuts.append(len(rows_all))
    for a, b in zip(cuts[:-1], cuts[1:]):
        v1, a1, n1 = _judge_stretch(cfg, [(s, q) for _, s, q in rows_all[a:b]], control_rate, exempt)
        vmax, amax, violations = max(vmax, v1), max(amax, a1), violations + n1
    frames = [(s, q) for t, s, q in cmd if t0 <= t <= t1]
    if len(frames) >= 2:
        st = np.array([s for s, _ in frames])
        Q = np.array([q for _, q in frames])
        gaps = np.diff(st)
        step = np.abs(np.diff(Q, axis=0))[np.abs(gaps - 1.0 / cfg.fps) < 1e-3]  # consecutive frames only
        violations += int(np.sum(step > cfg.cap_vel / cfg.fps * (1 + 1e-3) + 1e-9))
        violations += int(np.sum(Q < cfg.lower - 1e-6) + np.sum(Q > cfg.upper + 1e-6))
    return vmax, amax, violations


def _judge_stretch(cfg: RobotConfig, rows, control_rate: float, exempt: float | None):
    vmax = amax = 0.0
    violations = 0
    if len(rows) >= 3:
        st = np.array([s for s, _ in rows])
        Q = np.array([q for _, q in rows])
        dt = np.minimum(np.diff(st), 2.0 / control_rate)  # the bridge's rule: a late tick moves 2 periods at most
        ok = dt > 0
        dt = dt[ok]
        # what rounding alone can add: MotorCommand.q is float32, a stamp read as float64 seconds since
        # 1970 is good to ~2.4e-7 s (a relative error of 1e-4 on a 5 ms tick)
        eps = 2.0 * float(np.spacing(np.float32(max(1.0, float(np.abs(Q).max())))))
        rel = 2.0 * float(np.spacing(np.abs(st).max())) / dt
        v = np.diff(Q, axis=0)[ok] / dt[:, None]
        v_err = eps / dt[:, None] + np.abs(v) * rel[:, None]
        vr = np.maximum(np.abs(v) - v_err, 0.0) / cfg.cap_vel
        vmax = float(vr.max()) if len(vr) else 0.0
        if len(v) >= 2:
            rounding = v_err[1:] + v_err[:-1]
            a = np.maximum(np.abs(np.diff(v, axis=0)) - rounding, 0.0) / dt[1:, None]
            if exempt is not None:  # the e-stop's own tick freezes the motion: not an acceleration
                keep = np.abs(st[1:][ok][1:] - exempt) > 0.5 / control_rate
                a = a[keep]
            amax = float((a / cfg.cap_acc).max()) if len(a) else 0.0
        violations += int(np.sum(Q < cfg.lower - 1e-6) + np.sum(Q > cfg.upper + 1e-6) + np.sum(vr > 1.0 + 1e-3))
    return vmax, amax, violations


def _state(run: Path, node: str) -> str:
    try:
        return (run / f"{node}.state").read_text().strip()
    except OSError:
        return ""


def inject(judge: Judge, run: Path, fault: str, hang_s: float, log) -> dict:
    """One fault while the robot follows a stream; returns its entry."""
    ok_stream = judge.pump(30.0, until=lambda: judge.following(time.monotonic() - 0.2))
    if not ok_stream:
        log(f"faults: {fault}: no stream to disturb (the bridge never followed within 30 s)")
    node, _, kind = fault.partition(":")
    restarts0 = _restarts(run, node) if node in STAGES else 0
    n_mc = len(judge.mc)
    t_fault, wall_fault = time.monotonic(), time.time()
    sup_t = None
    if fault == "estop":
        judge.estop_pub.publish(Bool(data=True))
        judge.pump(2.0)
        judge.estop_pub.publish(Bool(data=False))
        judge.pump(0.3)
        judge.rearm.wait_for_service(timeout_sec=5.0)
        future = judge.rearm.call_async(Trigger.Request())
        judge.pump(10.0, until=future.done)
        if not (future.done() and future.result().success):
            log(f"faults: re-arm failed: {future.result().message if future.done() else 'no response'}")
        t_back = time.monotonic()
    elif kind == "kill":
        pid = _pid(run, node)
        os.kill(pid, signal.SIGKILL)
        if judge.pump(10.0, until=lambda: _state(run, node) == "backoff" or _restarts(run, node) > restarts0):
            sup_t = time.monotonic()  # the supervisor noticed the death
        judge.pump(
            60.0,
            until=lambda: (
                _restarts(run, node) > restarts0
                and (run / "ready" / f"{node}.ready").is_file()
                and _pid(run, node) != pid
            ),
        )
        t_back = time.monotonic()
    else:  # hang
        pid = _pid(run, node)
        hung = run / f"{node}.hung"
        hung.unlink(missing_ok=True)
        os.kill(pid, signal.SIGSTOP)
        if judge.pump(hang_s, until=hung.is_file):  # the supervisor noticed the silence and killed it
            sup_t = time.monotonic()
            judge.pump(
                60.0,
                until=lambda: (
                    _restarts(run, node) > restarts0
                    and (run / "ready" / f"{node}.ready").is_file()
                    and _pid(run, node) != pid
                ),
            )
        else:
            try:
                os.kill(pid, signal.SIGCONT)
            except ProcessLookupError:
                pass
        t_back = time.monotonic()
    # long enough for a node that comes back deaf to leave and be restarted (left_graph); returns on the stream
    back = judge.pump(RECOVERY_S + 5.0 + 2 * LEFT_GRAPH_COST_S, until=lambda: judge.following(t_back))
    t_rec = next((t for t, _, h, _ in judge.mc[n_mc:] if t > t_back and not h), None) if back else None
    judge.pump(1.0)
    window = judge.mc[n_mc:]
    hold_t = next((t for t, _, h, _ in window if h and t >= t_fault), None)
    gaps = [(b[0], b[0] - a[0]) for a, b in zip(window, window[1:]) if b[0] - a[0] > SILENCE_S and b[0] > t_fault]
    silence_t = min((t - g + SILENCE_S for t, g in gaps), default=None)
    signs = [(t, by) for t, by in ((sup_t, "supervisor"), (hold_t, "hold"), (silence_t, "silence")) if t is not None]
    if fault == "estop":
        signs = [(t, by) for t, by in signs if by == "hold"]
    first = min(signs, default=None)
    stream_stopped = hold_t is not None or silence_t is not None
    recovered = 0.0 if not stream_stopped else (None if t_rec is None else max(0.0, t_rec - t_back))
    cfg = judge.cfg
    # the e-stop's own tick (the first holding one) freezes the motion: exempt from the acceleration cap
    exempt = next((s for t, s, h, _ in window if h and t >= t_fault), None) if fault == "estop" else None
    vmax, amax, viol = judge_window(cfg, judge.mc, judge.cmd, t_fault, time.monotonic(), judge.control_rate, exempt)
    entry = {
        "node": node if fault != "estop" else "g1_bridge",
        "fault": kind if fault != "estop" else "estop",
        "detected_s": None if first is None else round(first[0] - t_fault, 3),
        "detected_by": None if first is None else first[1],
        "recovered_s": None if recovered is None else round(recovered, 3),
        "max_velocity": round(vmax, 3),
        "max_acceleration": round(amax, 3),
        "limit_violations": viol,
        "held": hold_t is not None,
        "left_graph": _left_graph(run, wall_fault),
    }
    entry["ok"] = bool(
        first is not None
        and viol == 0
        and vmax <= 1.0 + 1e-3
        and amax <= 1.0 + 1e-3
        and entry["recovered_s"] is not None
        and entry["recovered_s"] <= RECOVERY_S
        and (fault != "estop" or entry["held"])
    )
    log(f"faults: {fault}: {entry}")
    return entry


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m robogesture_nodes.faults", description=__doc__.split("\n")[0])
    ap.add_argument("--run-dir", required=True, type=Path)
    ap.add_argument("--audio", required=True, type=Path)
    ap.add_argument("--out", required=True, type=Path, help="faults.json")
    ap.add_argument("--only", default="", help=f"comma-separated subset of {','.join(FAULTS)}")
    ap.add_argument("--hang", type=float, default=6.0, help="s a hung node stays stopped (if not killed first)")
    ap.add_argument("--gap", type=float, default=0.3, help="s between repetitions of the speech")
    ap.add_argument("--control-rate", type=float, default=200.0, help="the bridge's control rate (Hz)")
    ap.add_argument("--dump", action="store_true", help="also write the motor commands seen (OUT.npz)")
    args = ap.parse_args(argv)
    faults = [f for f in args.only.split(",") if f] or list(FAULTS)
    unknown = sorted(set(faults) - set(FAULTS))
    if unknown or not args.audio.is_file():
        print(f"faults: unknown faults {unknown} (known: {', '.join(FAULTS)}) or no audio file", file=sys.stderr)
        return 2
    x, sr = sf.read(args.audio, dtype="float32", always_2d=True)
    x = resample(x.mean(axis=1), sr, SR).astype(np.float32)
    rclpy.init()
    judge = Judge(x, args.gap)
    judge.cfg = RobotConfig.load()
    judge.control_rate = args.control_rate

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    entries = []
    try:
        for fault in faults:
            entries.append(inject(judge, args.run_dir, fault, args.hang, log))
    finally:
        judge.destroy_node()
        rclpy.try_shutdown()
    if args.dump:  # every motor command the judge saw, for a closer look (receipt, stamp, hold, q)
        np.savez_compressed(
            args.out.with_suffix(".npz"),
            recv=np.array([m[0] for m in judge.mc]),
            stamp=np.array([m[1] for m in judge.mc]),
            hold=np.array([m[2] for m in judge.mc]),
            q=np.array([m[3] for m in judge.mc]),
        )
    result = {"faults": entries, "all_ok": all(e["ok"] for e in entries)}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps({"all_ok": result["all_ok"], "faults": len(entries)}))
    return 0 if result["all_ok"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
