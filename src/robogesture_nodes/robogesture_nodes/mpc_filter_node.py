"""mpc_filter: /gesture/motion_raw -> MPC safety filter -> timed playout -> /robot/joint_cmd at 30 Hz.

Thin adapter around :class:`robogesture.safety.SafetyFilter` and
:class:`robogesture.playout.PlayoutScheduler`:

1. each MotionChunk is validated (joint names mapped onto the config order, shape, fps, finite
   values, stamp, seq); a bad chunk is rejected with its reason on /diagnostics, nothing else changes;
2. its frames are filtered in one streaming ``filter_chunk`` call, continuing from the previous
   chunk's last safe frame; a new utterance resets the filter to the measured pose (/joint_states,
   when fresh), else the last commanded frame, else the rest pose;
3. the safe frames go to the playout scheduler: frame k is commanded at audio time + k / fps +
   ``playout_delay``; a chunk that comes too late is reported, its past frames skipped, never shifted;
   with ``adaptive_playout`` the delay follows the measured need of the chunks (p99 + margin, from
   the next utterance on; published latched on /pipeline/playout_delay for the speaker playback
   and the generator's deadlines: robogesture.playout.DelayAdapter);
4. a playout thread sleeps until the next frame is due and publishes it as sensor_msgs/JointState
   (names in config order, positions, velocities as backward differences, header.stamp = playout
   time) the moment its time comes. The thread does not wait for the executor, so filtering the
   next chunk (tens of ms) does not delay the current one.

E-stop belongs to the g1_bridge: this node keeps publishing while /robot/estop is latched and the
bridge ignores the commands. Parameters: robogesture.node_params.MpcFilterParams, set in
config/mpc_filter.yaml; the filter's margins ``dist_th`` and ``activation_margin`` can change while
it runs (from the next chunk). Timing model: docs/GRAPH.md.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import threading
import time
from collections import deque

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState, TimeReference
from std_msgs.msg import Float64MultiArray

from robogesture.collision import CollisionModel
from robogesture.node_params import MpcFilterParams
from robogesture.playout import DelayAdapter, PlayoutDelays, PlayoutScheduler
from robogesture.robot import RobotConfig
from robogesture.safety import FilterConfig, SafetyFilter, collision_frames
from robogesture.safety.filter import FALLBACK_TAGS
from robogesture.timing import RollingStats, summarize_ms
from robogesture_msgs.msg import MotionChunk
from robogesture_nodes.common import (
    ERROR,
    OK,
    WARN,
    DiagnosticsPublisher,
    InputRejected,
    JointOrder,
    JointStateConverter,
    now_sec,
    pub_qos,
    run_node,
    sub_qos,
    to_sec,
    to_stamp,
)
from robogesture_nodes.params import NodeParams
from robogesture_nodes.pipeline_timing import DELAY_TOPIC, QOS_DELAY, QOS_TIMING, delay_msg
from robogesture_nodes.pipeline_timing import TOPIC as TIMING_TOPIC
from robogesture_nodes.pipeline_timing import AudioArrivalLog


class MpcFilterNode(Node):
    def __init__(self) -> None:
        super().__init__("mpc_filter")
        self.params = NodeParams(self, MpcFilterParams, self._apply_params)
        p = self.params.values
        self.cfg = RobotConfig.load(p.robot_config or None)
        filter_config = FilterConfig.load(p.filter_config or None)
        self.filter_yaml = filter_config  # what dist_th / activation_margin < 0 go back to
        if p.velocity_caps:
            filter_config = dataclasses.replace(filter_config, velocity_caps=True)
        if p.filter_overrides():
            try:
                filter_config = filter_config.with_overrides(**p.filter_overrides())
                filter_config.check_against(self.cfg)
            except ValueError as exc:
                raise ValueError(f"parameters dist_th / activation_margin: {exc}") from None
        self.playout_delay = p.playout_delay
        self.adaptive = p.adaptive_playout
        self.adapter = DelayAdapter(p.playout_margin, p.playout_min, p.playout_max, p.adapt_after,
                                    stall_s=p.playout_stall_s, reference=self.playout_delay,
                                    release=p.playout_release)  # fmt: skip
        self.delays = PlayoutDelays(self.playout_delay)
        late_policy = p.late_policy
        max_lag = p.max_lag
        stale_after = p.stale_after
        self.playout_priority = p.playout_priority
        self.max_lead = p.max_lead
        self.reset_pose = p.reset_pose
        self.measured_timeout = p.measured_timeout
        self.count_prevented = p.count_prevented
        switch_interval = p.gil_switch_interval
        if switch_interval > 0:
            # the playout thread must get the interpreter back within ~1 ms while a chunk is filtered
            sys.setswitchinterval(switch_interval)
        self.use_sim_time = bool(self.get_parameter("use_sim_time").value)

        self.collision = CollisionModel(self.cfg)
        self.filter = SafetyFilter(filter_config, self.collision)
        self.sched = PlayoutScheduler(self.cfg.fps, self.playout_delay, late_policy, max_lag, stale_after)
        self.continue_within = stale_after  # s: a new utterance this close after the last frame continues it
        self.order = JointOrder(self.cfg.joint_names)  # /gesture/motion_raw: the model's joint names
        # robot-facing topics: Unitree's names out (robot.yaml ros_joint_suffix), either form in
        self.conv = JointStateConverter(self.cfg.ros_joint_names, aliases=self.cfg.joint_names)
        self.meas_conv = JointStateConverter(self.cfg.ros_joint_names, aliases=self.cfg.joint_names)
        self.arrivals = AudioArrivalLog()

        self.lock = threading.Lock()  # guards the scheduler and the playout statistics
        self.stats: dict[str, float] = {
            "chunks_received": 0, "chunks_accepted": 0, "rejected_chunks": 0, "filter_frames": 0,
            "raw_collision_frames": 0, "collision_frames_prevented": 0, "collision_frames_after": 0,
            "filter_errors": 0, "frames_published": 0, "resets": 0,
        }  # fmt: skip
        self.rejected_by: dict[str, int] = {}
        self.last_reject = ""
        self.fallbacks: dict[str, int] = {}
        self.filter_status: dict[str, int] = {}
        self.filter_ms = RollingStats(900)  # per frame
        self.chunk_ms = RollingStats(100)  # whole chunk
        self.latency_ms = RollingStats(100)  # tokenizer receipt of the chunk's last audio -> safe frames ready
        self.audio_lag_ms = RollingStats(100)  # ready (ROS clock) - audio time of the chunk's end
        self.headroom_ms: deque[float] = deque(maxlen=100)  # playout time of frame 0 - ready
        self.publish_lag_ms: deque[float] = deque(maxlen=300)  # publish time - stamp, per joint_cmd message
        self._published_at: deque[float] = deque(maxlen=120)  # monotonic publish times (rate window)
        self._last_seq: int | None = None
        self.q_meas: np.ndarray | None = None
        self.meas_at: float | None = None
        self._prev_status = dict(self.stats, late_chunks=0)

        self.cmd_pub = self.create_publisher(JointState, "/robot/joint_cmd", pub_qos("/robot/joint_cmd"))
        self.create_subscription(MotionChunk, "/gesture/motion_raw", self._on_chunk, sub_qos("/gesture/motion_raw"))
        self.create_subscription(JointState, "/joint_states", self._on_measured, sub_qos("/joint_states"))
        self.create_subscription(TimeReference, TIMING_TOPIC, self._on_timing, QOS_TIMING)
        self.delay_pub = self.create_publisher(Float64MultiArray, DELAY_TOPIC, QOS_DELAY)
        self.delay_pub.publish(delay_msg(self.playout_delay, -1.0))  # the initial delay, latched
        self.delay_changes = 0
        self.diagnostics = DiagnosticsPublisher(self, self._status, p.diagnostics_period)

        self.priority_error = ""
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._thread = threading.Thread(target=self._playout_loop, name="playout", daemon=True)
        self._thread.start()
        self.get_logger().info(
            f"mpc_filter: playout delay {self.playout_delay:.3f} s, {self.cfg.fps} fps, late policy "
            f"{late_policy} (max lag {max_lag * 1e3:.1f} ms), {len(self.collision)} collision pairs"
        )

    # ------------------------------------------------------------------ parameters
    def _apply_params(self, new: MpcFilterParams, changed: frozenset[str]) -> str | None:
        """The run-time parameters (dist_th, activation_margin; < 0 = filter.yaml's): the filter uses
        them from the next chunk (chunks are filtered in this executor's thread, one at a time)."""
        margins = {n: getattr(self.filter_yaml, n) for n in ("dist_th", "activation_margin")}
        margins.update(new.filter_overrides())
        try:
            config = self.filter.config.with_overrides(**margins)
            config.check_against(self.cfg)
        except ValueError as exc:  # FilterConfigError
            return f"dist_th {margins['dist_th']:g}, activation_margin {margins['activation_margin']:g}: {exc}"
        self.filter.config = config
        return None

    # ------------------------------------------------------------------ input
    def _on_measured(self, msg: JointState) -> None:
        parsed = self.meas_conv.from_msg(msg)
        if parsed is not None:
            self.q_meas, self.meas_at = parsed[0], now_sec(self)

    def _on_timing(self, msg: TimeReference) -> None:
        self.arrivals.add(to_sec(msg.header.stamp), to_sec(msg.time_ref))

    def _validate(self, msg: MotionChunk, now: float) -> tuple[np.ndarray, float]:
        """The chunk's frames (T, D) in config order and its audio stamp, or InputRejected."""
        fps = float(msg.fps)
        if not (math.isfinite(fps) and abs(fps - self.cfg.fps) < 1e-3):
            raise InputRejected("fps", f"fps {fps} differs from robot.yaml motion.fps {self.cfg.fps}")
        try:
            perm = self.order.indices(list(msg.joint_names))
        except ValueError as exc:
            raise InputRejected("joint_names", str(exc)) from None
        d = len(self.cfg.joint_names)
        pos = np.asarray(msg.positions, dtype=np.float64)
        frames = int(msg.frames)
        if pos.size != frames * d:
            raise InputRejected("shape", f"{pos.size} positions for {frames} frames x {d} joints")
        if frames == 0 and not msg.end_of_utterance:
            raise InputRejected("shape", "empty chunk without end_of_utterance")
        Q = pos.reshape(frames, d)
        if perm is not None:
            Q = Q[:, perm]
        bad = ~np.isfinite(Q)
        if bad.any():
            rows = np.flatnonzero(bad.any(axis=1))
            raise InputRejected("nonfinite", f"NaN/Inf in {int(bad.sum())} values (frames {rows[:5].tolist()})")
        stamp = to_sec(msg.header.stamp)
        if stamp <= 0:
            raise InputRejected("stamp", "header.stamp is zero: chunks must carry the audio time of frame 0")
        lead = self.sched.playout_time(stamp) - now
        if lead > self.max_lead:
            raise InputRejected("future", f"frame 0 would play {lead:.1f} s from now (max_lead {self.max_lead} s)")
        return Q, stamp

    def _reject(self, reason: str, detail: str, msg: MotionChunk) -> None:
        self.stats["rejected_chunks"] += 1
        self.rejected_by[reason] = self.rejected_by.get(reason, 0) + 1
        self.last_reject = f"seq {msg.seq} ({msg.utterance_id!r}): {reason}: {detail}"
        self.get_logger().warn(f"chunk rejected: {self.last_reject}")

    def _start_pose(self, now: float, stamp: float) -> np.ndarray:
        """Where a new utterance whose frame 0 has audio time ``stamp`` starts from. measured: the
        previous utterance's frame commanded just before it, if that is still to come or at most
        ``continue_within`` (the bridge's command timeout) before frame 0 (back-to-back replies: the
        robot still follows that motion, and the pose measured now lags it, so starting there would
        jump), else /joint_states if fresh, else the last commanded frame; rest: robot.yaml's rest pose."""
        if self.reset_pose == "measured":
            t0 = stamp + self.delays.for_utterance(stamp)  # frame 0 plays with the new utterance's own delay
            with self.lock:
                ahead = self.sched.frame_before(t0)
                last = self.sched.last_emitted
            if ahead is not None and (ahead is not last or t0 - ahead.stamp <= self.continue_within):
                return ahead.q
            if self.q_meas is not None and self.meas_at is not None and now - self.meas_at <= self.measured_timeout:
                return self.q_meas
            if ahead is not None:
                return ahead.q
        return self.cfg.rest

    def _on_chunk(self, msg: MotionChunk) -> None:
        self.stats["chunks_received"] += 1
        now = now_sec(self)
        try:
            Q, stamp = self._validate(msg, now)
        except InputRejected as exc:
            self._reject(exc.reason, str(exc), msg)
            return
        utt, seq = str(msg.utterance_id), int(msg.seq)
        with self.lock:
            new = self.sched.is_new_utterance(utt)
        if not new and self._last_seq is not None and seq <= self._last_seq:
            self._reject("out_of_order", f"seq {seq} after seq {self._last_seq}", msg)
            return
        skip = 0
        if new:  # frames that would play less than a frame after the previous utterance's: not filtered
            with self.lock:
                skip = min(self.sched.leading_overlap(stamp, len(Q), utt, self.delays.for_utterance(stamp)), len(Q))
        t_start = time.perf_counter()
        try:
            if new:  # the filter goes from the frame before on to the first frame that plays
                self.filter.reset(self._start_pose(now, stamp))
                self.stats["resets"] += 1
            Q = Q[skip:]
            Q_safe, report = self.filter.filter_chunk(Q) if len(Q) else (Q, None)
        except Exception as exc:  # noqa: BLE001 - a filter bug must not take the playout down
            self.stats["filter_errors"] += 1
            self._reject("filter_error", repr(exc), msg)
            self.filter.reset(None)
            return
        chunk_ms = (time.perf_counter() - t_start) * 1e3
        ready_wall, ready = time.time(), now_sec(self)
        with self.lock:
            res = self.sched.push(stamp, Q_safe, ready, utt, seq, bool(msg.end_of_utterance),
                                  delay=self.delays.for_utterance(stamp) if new else None, skipped=skip)  # fmt: skip
        if len(Q):
            self._adapt(ready - stamp, ready, stamp)
        self._wake.set()
        self._last_seq = seq
        self.stats["chunks_accepted"] += 1
        if report is not None:
            self._account_filter(Q, report, chunk_ms)
            audio_end = stamp + (skip + len(Q)) / self.cfg.fps
            self.audio_lag_ms.add((ready - audio_end) * 1e3)
            self.headroom_ms.append((res.first_stamp - ready) * 1e3)
            arrived = self.arrivals.arrival(audio_end)
            if arrived is not None:
                self.latency_ms.add((ready_wall - arrived) * 1e3)
        if res.late:
            self.get_logger().warn(
                f"late chunk seq {seq} ({utt!r}): frame 0 due {res.lateness * 1e3:.1f} ms ago; "
                f"{res.late_frames} past frames skipped, {res.queued} play at their own times"
            )

    def _adapt(self, need: float, now: float, stamp: float) -> None:
        """Adaptive playout: the chunk needed ``need`` s from its frame 0's audio time ``stamp`` to
        safe frames; a new delay applies from the next utterance that starts after ``now``."""
        self.adapter.add(need, stamp)
        if not self.adaptive:
            return
        new = self.adapter.propose(self.delays.latest)
        if new is not None and self.delays.set(new, now):
            self.delay_changes += 1
            self.delay_pub.publish(delay_msg(new, now))
            self.get_logger().info(f"playout delay {new:.2f} s from the next utterance on (need p99 "
                                   f"{self.adapter.need_p99:.3f} s over {len(self.adapter.need)} chunks)")  # fmt: skip

    def _account_filter(self, Q_raw: np.ndarray, report, chunk_ms: float) -> None:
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
        if self.count_prevented:
            raw = collision_frames(Q_raw, self.collision)
            s["raw_collision_frames"] += int(raw.sum())
            s["collision_frames_prevented"] += int((raw & ~after).sum())

    # ------------------------------------------------------------------ output
    def _set_priority(self) -> None:
        """SCHED_FIFO for the playout thread when asked (it sleeps between frames; needs CAP_SYS_NICE)."""
        if self.playout_priority <= 0:
            return
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.playout_priority))  # this thread
        except (OSError, AttributeError, ValueError) as exc:
            self.priority_error = f"playout_priority {self.playout_priority} not applied: {exc}"
            self.get_logger().warn(self.priority_error + "; playing out at normal priority")

    def _playout_loop(self) -> None:
        self._set_priority()
        # with sim time the ROS clock may run at any pace: re-read it at least every 10 ms
        max_sleep = 0.01 if self.use_sim_time else 0.5
        while not self._stop.is_set():
            self._wake.clear()
            with self.lock:
                t_next = self.sched.next_due()
            if t_next is None:
                self._wake.wait(max_sleep)
                continue
            remaining = t_next - now_sec(self)
            if remaining > 0:
                self._wake.wait(min(remaining, max_sleep))
                continue
            with self.lock:
                frames = self.sched.pop_due(now_sec(self))
            for f in frames:
                msg = self.conv.to_msg(f.q, f.dq, stamp=to_stamp(f.stamp))
                lag = now_sec(self) - f.stamp
                self.cmd_pub.publish(msg)
                with self.lock:
                    self.publish_lag_ms.append(lag * 1e3)
                    self._published_at.append(time.monotonic())
                    self.stats["frames_published"] += 1

    # ------------------------------------------------------------------ diagnostics
    def _status(self):
        with self.lock:
            sched = self.sched.diagnostics()
            stats = dict(self.stats)
            lags = list(self.publish_lag_ms)
            now_m = time.monotonic()
            window = [t for t in self._published_at if now_m - t <= 1.0]
            rate = (len(window) - 1) / (window[-1] - window[0]) if len(window) >= 2 else 0.0
        filt, chunk = self.filter_ms.summary(), self.chunk_ms.summary()
        lat, alag, lag = self.latency_ms.summary(), self.audio_lag_ms.summary(), summarize_ms(lags)
        fallbacks = {k: v for k, v in self.fallbacks.items() if k in FALLBACK_TAGS}
        values: dict[str, object] = {
            **stats,
            "late_chunks": sched["late_chunks"],
            "late_frames": sched["late_frames"],
            "last_lateness_ms": sched["last_lateness_ms"],
            "max_lateness_ms": sched["max_lateness_ms"],
            "lateness_ms_median": sched["lateness_ms_median"],
            "dropped_chunks": sched["dropped_chunks"],
            "overlap_frames": sched["overlap_frames"],
            "preempted_frames": sched["preempted_frames"],
            "stale_frames": sched["stale_frames"],
            "pending_frames": sched["pending_frames"],
            "utterances": sched["utterances"],
            "joint_cmd_rate_hz": rate,
            "publish_lag_ms_min": min(lags) if lags else float("nan"),
            "publish_lag_ms_median": lag["median"],
            "publish_lag_ms_p99": lag["p99"],
            "publish_lag_ms_max": lag["max"],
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
            "rejected_by_reason": ",".join(f"{k}:{v}" for k, v in sorted(self.rejected_by.items())),
            "last_reject": self.last_reject,
            "playout_delay_s": self.sched.playout_delay,  # of the utterance playing (or last played)
            "playout_delay_next_s": self.delays.latest,  # for utterances that start from now on
            "playout_delay_initial_s": self.playout_delay,
            "playout_adaptive": self.adaptive,
            "playout_delay_changes": self.delay_changes,
            "playout_need_p99_ms": "" if self.adapter.need_p99 is None else round(self.adapter.need_p99 * 1e3, 1),
            **{f"playout_{k}": v for k, v in self.adapter.stats.items()},
            "playout_priority": self.playout_priority if not self.priority_error else 0,
            "dist_th": self.filter.config.dist_th,
            "activation_margin": self.filter.config.activation_margin,
            "parameter_changes": self.params.changes,
        }
        prev, self._prev_status = self._prev_status, dict(stats, late_chunks=sched["late_chunks"])
        if stats["filter_errors"] > prev["filter_errors"]:
            return ERROR, "safety filter failed on a chunk (rejected)", values
        new_late = sched["late_chunks"] - prev["late_chunks"]
        new_rejects = stats["rejected_chunks"] - prev["rejected_chunks"]
        if new_late or new_rejects:
            parts = [f"{new_late} late chunk(s)"] if new_late else []
            parts += [f"{new_rejects} rejected chunk(s)"] if new_rejects else []
            return WARN, ", ".join(parts) + " since the last report", values
        if sched["pending_frames"]:
            return OK, "playing", values
        return OK, "idle: waiting for /gesture/motion_raw", values

    def destroy_node(self) -> None:
        self._stop.set()
        self._wake.set()
        self._thread.join(timeout=2.0)
        super().destroy_node()


def main(args=None) -> int:
    return run_node(MpcFilterNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
