"""The installed ``mpc_filter`` executable as a real process with its params file.

The test plays the generator: it publishes MotionChunks stamped on an audio timeline that starts
now (an arm sweep through the torso over three chunks, a NaN chunk, a clean wave with its joint
names in another order, then a chunk sent after its playout time) and the tokenizer's
/pipeline/timing entries, and checks /robot/joint_cmd and /diagnostics.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState, TimeReference

from robogesture.collision import CollisionModel
from robogesture.safety import collision_fraction, collision_frames
from robogesture_msgs.msg import MotionChunk
from robogesture_nodes.common import QOS_CHUNKS, QOS_DIAGNOSTICS, QOS_JOINT_CMD, diagnostic_values, to_sec, to_stamp
from robogesture_nodes.pipeline_timing import QOS_TIMING

pytestmark = [pytest.mark.ros, pytest.mark.slow]
FPS = 30
T = 30
DELAY = 0.6  # playout delay for the test (the chunks are sent ahead of time, except the late one)
LATE_BY = 0.3  # s after its frame 0 was due, the late chunk is sent


@pytest.fixture(scope="module")
def collision() -> CollisionModel:
    return CollisionModel()


def pose(cfg, **joints) -> np.ndarray:
    q = cfg.rest.copy()
    for name, value in joints.items():
        q[cfg.index(name)] = value
    return q


def sweep_through_torso(cfg, frames: int) -> np.ndarray:
    """Left hand from beside the body through the chest and back (smoothstep, dwell inside)."""
    outside = pose(cfg, left_shoulder_pitch=-0.3, left_shoulder_roll=0.3, left_elbow=1.5)
    inside = pose(cfg, left_shoulder_pitch=-0.3, left_shoulder_roll=-1.2, left_shoulder_yaw=0.5, left_elbow=1.5)
    t = np.linspace(0.0, 1.0, frames)
    s = np.clip(np.minimum(t / 0.3, (1.0 - t) / 0.3), 0.0, 1.0)
    s = s * s * (3 - 2 * s)
    return outside + s[:, None] * (inside - outside)


def wave(cfg, start: np.ndarray, k0: int, frames: int) -> np.ndarray:
    """Right arm waving gently (no contact), left arm where the sweep left it."""
    t = (k0 + np.arange(frames)) / FPS
    Q = np.repeat(start[None], frames, axis=0)
    Q[:, cfg.index("right_shoulder_pitch")] = -0.6 + 0.25 * np.sin(np.pi * t)
    Q[:, cfg.index("right_elbow")] = 1.0 + 0.3 * np.sin(2 * np.pi * t)
    return Q


class Generator(Node):
    def __init__(self) -> None:
        super().__init__("mpc_filter_probe")
        self.cmds: list[tuple[float, float, list[str], np.ndarray, np.ndarray]] = []  # (recv, stamp, names, q, dq)
        self.diag: list[dict[str, str]] = []
        self.motion_pub = self.create_publisher(MotionChunk, "/gesture/motion_raw", QOS_CHUNKS)
        self.timing_pub = self.create_publisher(TimeReference, "/pipeline/timing", QOS_TIMING)
        self.create_subscription(JointState, "/robot/joint_cmd", self._on_cmd, QOS_JOINT_CMD)
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, QOS_DIAGNOSTICS)

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_cmd(self, msg: JointState) -> None:
        self.cmds.append(
            (self.now(), to_sec(msg.header.stamp), list(msg.name), np.array(msg.position), np.array(msg.velocity))
        )

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name == "mpc_filter":
                self.diag.append(
                    {"level": int.from_bytes(st.level, "little"), "message": st.message, **diagnostic_values(st)}
                )

    def audio_arrived(self, audio_end: float) -> None:
        """What the tokenizer publishes: the audio up to ``audio_end`` reached it now (wall clock)."""
        tr = TimeReference()
        tr.header.stamp = to_stamp(audio_end)
        tr.time_ref = to_stamp(time.time())
        tr.source = "utt-1"
        self.timing_pub.publish(tr)

    def send(self, seq: int, stamp: float, Q: np.ndarray, names, eou: bool = False) -> None:
        msg = MotionChunk()
        msg.header.stamp = to_stamp(stamp)
        msg.seq, msg.utterance_id, msg.fps = seq, "utt-1", float(FPS)
        msg.joint_names = list(names)
        msg.frames = len(Q)
        msg.positions = np.asarray(Q, np.float32).ravel()
        msg.end_of_utterance = eou
        self.motion_pub.publish(msg)

    def wait_for(self, cond, timeout: float, what: str, proc=None) -> None:
        deadline = time.monotonic() + timeout
        while not cond():
            assert proc is None or proc.poll() is None, f"mpc_filter exited ({proc.returncode}) waiting for {what}"
            assert time.monotonic() < deadline, f"timed out after {timeout} s waiting for {what}"
            rclpy.spin_once(self, timeout_sec=0.01)


def test_mpc_filter_node_plays_safe_frames_on_the_audio_timeline(launch_node, collision):
    cfg = collision.cfg
    names = list(cfg.joint_names)
    proc = launch_node("robogesture_nodes", "mpc_filter", "-p", f"playout_delay:={DELAY}")
    rclpy.init()
    gen = Generator()
    try:
        pubs = (gen.motion_pub, gen.timing_pub)
        gen.wait_for(
            lambda: (
                all(p.get_subscription_count() >= 1 for p in pubs)
                and gen.count_publishers("/robot/joint_cmd") >= 1
                and gen.diag
            ),
            60,
            "the mpc_filter node to come up",
            proc,
        )

        sweep = sweep_through_torso(cfg, 3 * T).astype(np.float32).astype(np.float64)  # as sent (float32)
        assert collision_frames(sweep, collision).mean() > 0.5  # the raw motion collides
        clean = wave(cfg, sweep[-1], 4 * T, T).astype(np.float32).astype(np.float64)
        assert collision_fraction(clean, collision) == 0.0
        nan_chunk = wave(cfg, sweep[-1], 3 * T, T)
        nan_chunk[7, cfg.index("left_elbow")] = np.nan
        perm = np.random.default_rng(0).permutation(cfg.dim)  # chunk 4 lists its joints in another order

        t0 = gen.now() + 0.05  # the audio timeline starts now
        for c in range(6):  # (before the chunks: in the graph the audio is always ahead of its motion)
            gen.audio_arrived(t0 + c + 1)
        for c in range(3):
            gen.send(c, t0 + c, sweep[c * T : (c + 1) * T], names)
        gen.send(3, t0 + 3, nan_chunk, names)
        gen.send(4, t0 + 4, clean[:, perm], [names[i] for i in perm])
        # chunk 5 is sent LATE_BY after its frame 0 should have been commanded
        late_chunk = wave(cfg, sweep[-1], 5 * T, T).astype(np.float32).astype(np.float64)
        gen.wait_for(lambda: gen.now() >= t0 + 5 + DELAY + LATE_BY, 30, "the late chunk's time", proc)
        sent_late_at = gen.now()
        gen.send(5, t0 + 5, late_chunk, names, eou=True)
        gen.wait_for(
            lambda: gen.cmds and gen.cmds[-1][1] >= t0 + 5 + (T - 1) / FPS + DELAY - 1e-6, 30, "the last frame", proc
        )
        n_diag = len(gen.diag)
        gen.wait_for(lambda: len(gen.diag) > n_diag + 1, 10, "diagnostics after the run", proc)
    finally:
        gen.destroy_node()
        rclpy.try_shutdown()

    recv = np.array([c[0] for c in gen.cmds])
    stamps = np.array([c[1] for c in gen.cmds])
    Q = np.stack([c[3] for c in gen.cmds])
    dQ = np.stack([c[4] for c in gen.cmds])
    assert all(c[2] == list(cfg.ros_joint_names) for c in gen.cmds)  # Unitree's names (robot.yaml), config order
    # stamps strictly increasing, each = audio time + k / fps + playout delay (never shifted)
    assert np.all(np.diff(stamps) > 0)
    k_float = (stamps - DELAY - t0) * FPS
    k = np.round(k_float).astype(int)
    np.testing.assert_allclose(k_float, k, atol=1e-4)
    chunk_of = k // T
    assert set(chunk_of) == {0, 1, 2, 4, 5}  # the NaN chunk (3) was rejected, the next one plays
    for c in (0, 1, 2, 4):  # every frame of the chunks sent in time, once
        assert np.array_equal(k[chunk_of == c], np.arange(c * T, (c + 1) * T))
    # nothing is published before its time (receipt is after publication)
    assert np.all(recv >= stamps), f"earliest receipt {(recv - stamps).min() * 1e3:.3f} ms before the stamp"
    # 30 Hz over the 90 contiguous sweep frames (all of them arrived, checked above): the median
    # interval between receipts, so that the shared machine's scheduling tails do not decide it
    first3 = chunk_of <= 2
    rate = 1.0 / np.median(np.diff(recv[first3]))
    assert 29.0 <= rate <= 31.0, rate
    np.testing.assert_allclose(np.diff(stamps[first3]), 1.0 / FPS, atol=2e-6)
    # safe: within the joint limits and collision-free on the received frames
    assert np.all(np.isfinite(Q)) and np.all(np.isfinite(dQ))
    assert np.all(Q >= cfg.lower - 1e-9) and np.all(Q <= cfg.upper + 1e-9)
    assert collision_fraction(Q[first3], collision) == 0.0
    assert collision_fraction(Q, collision) == 0.0
    # velocities: backward differences between consecutive frames
    contiguous = np.flatnonzero(np.diff(k) == 1) + 1
    np.testing.assert_allclose(dQ[contiguous], (Q[contiguous] - Q[contiguous - 1]) * FPS, rtol=1e-6, atol=1e-6)
    # the reordered clean chunk was mapped onto the config order: the filter tracks it closely
    c4 = chunk_of == 4
    assert np.abs(Q[c4][-10:] - clean[-10:]).max() < 0.05
    # the late chunk: its past frames skipped, the rest at their own times, none from the past
    c5 = chunk_of == 5
    k5 = k[c5] - 5 * T
    assert k5.size > 0 and np.array_equal(k5, np.arange(k5[0], T))
    assert k5[0] >= int((LATE_BY - 1.0 / FPS) * FPS)  # at least the frames due > max_lag before sending
    assert np.all(stamps[c5] >= sent_late_at - 1.0 / FPS)

    d = gen.diag[-1]
    assert int(d["rejected_chunks"]) == 1 and "nonfinite:1" in d["rejected_by_reason"]
    assert "NaN" in d["last_reject"]
    assert int(d["late_chunks"]) == 1 and float(d["last_lateness_ms"]) >= LATE_BY * 1e3
    assert int(d["late_frames"]) == k5[0]
    assert int(d["chunks_accepted"]) == 5 and int(d["frames_published"]) == len(stamps)
    assert float(d["publish_lag_ms_min"]) >= 0.0
    assert int(d["collision_frames_prevented"]) > 0 and int(d["collision_frames_after"]) == 0
    assert int(d["processing_latency_n"]) >= 1 and float(d["processing_latency_ms_median"]) > 0
    assert any(x["level"] == 1 and "late" in x["message"] for x in gen.diag)  # WARN on the late chunk
    lag = (recv - stamps) * 1e3
    print(
        f"\njoint_cmd: {rate:.2f} Hz; receipt - stamp median {np.median(lag):.2f} ms, p99 "
        f"{np.percentile(lag, 99):.2f} ms; node publish lag median {d['publish_lag_ms_median']} ms, p99 "
        f"{d['publish_lag_ms_p99']} ms; filter {d['filter_ms_per_frame_median']} ms/frame (p99 "
        f"{d['filter_ms_per_frame_p99']}); processing latency {d['processing_latency_ms_median']} ms"
    )


def test_adaptive_playout_follows_the_measured_need_from_the_next_utterance(launch_node, collision):
    """Utterance A: 6 chunks each ready about 1.25 s after its frame 0's audio time -> the delay
    becomes p99 + 0.2 s (from 3.0 s; margin 0.2 and release 0 set here: a lower delay at once),
    published latched, and utterance B plays with it; A keeps the initial delay to its end."""
    from std_msgs.msg import Float64MultiArray

    from robogesture_nodes.pipeline_timing import DELAY_TOPIC, QOS_DELAY

    cfg = collision.cfg
    names = list(cfg.joint_names)
    proc = launch_node(
        "robogesture_nodes",
        "mpc_filter",
        "-p",
        "playout_delay:=3.0",
        "-p",
        "adapt_after:=5",
        "-p",
        "playout_margin:=0.2",
        "-p",
        "playout_release:=0",
    )
    rclpy.init()
    gen = Generator()
    delays: list[tuple[float, float]] = []
    gen.create_subscription(Float64MultiArray, DELAY_TOPIC, lambda m: delays.append(tuple(m.data)), QOS_DELAY)
    try:
        gen.wait_for(
            lambda: gen.motion_pub.get_subscription_count() >= 1 and gen.diag and delays,
            60,
            "the mpc_filter node to come up",
            proc,
        )
        assert delays[0] == (3.0, -1.0)  # the initial delay, latched
        Q = wave(cfg, cfg.rest, 0, T).astype(np.float32).astype(np.float64)
        t0 = gen.now() - 1.25  # chunk c is sent 1.25 s after its frame 0's audio time
        for c in range(6):
            gen.wait_for(lambda c=c: gen.now() >= t0 + c + 1.25, 10, f"chunk {c}'s time", proc)
            msg_stamp = t0 + c
            gen.send(c, msg_stamp, Q, names, eou=c == 5)
        gen.wait_for(lambda: len(delays) >= 2, 10, "the adapted delay", proc)
        new, effective = delays[-1]
        # the need (ready - audio time) was 1.25 s plus the filter's and DDS's milliseconds
        assert 1.45 <= new <= 1.80 and effective >= t0 + 5, delays  # headroom for a machine twice as slow
        last_a = t0 + 5 + (T - 1) / FPS + 3.0  # utterance A keeps 3.0 s to its end
        gen.wait_for(lambda: gen.cmds and gen.cmds[-1][1] >= last_a - 1e-6, 15, "the end of utterance A", proc)
        # utterance B starts after the change: its frames play with the new delay
        tb = gen.now() + 0.2
        msg = MotionChunk()
        msg.header.stamp = to_stamp(tb)
        msg.seq, msg.utterance_id, msg.fps, msg.joint_names = 0, "utt-2", float(FPS), names
        msg.frames, msg.positions, msg.end_of_utterance = T, np.asarray(Q, np.float32).ravel(), True
        gen.motion_pub.publish(msg)
        gen.wait_for(lambda: gen.cmds and gen.cmds[-1][1] >= tb + (T - 1) / FPS + new - 1e-6, 15, "utterance B", proc)
        n_diag = len(gen.diag)
        gen.wait_for(lambda: len(gen.diag) > n_diag, 10, "diagnostics", proc)
    finally:
        gen.destroy_node()
        rclpy.try_shutdown()
    stamps = np.array([c[1] for c in gen.cmds])
    a = stamps[stamps <= last_a + 1e-6]
    b = stamps[stamps > last_a + 1e-6]
    np.testing.assert_allclose(a[-1], last_a, atol=1e-4)
    np.testing.assert_allclose(b, tb + np.arange(T) / FPS + new, atol=1e-4)  # B: the new delay, all 30 frames
    d = gen.diag[-1]
    assert d["playout_adaptive"] == "true" and float(d["playout_delay_s"]) == pytest.approx(new)
    assert float(d["playout_delay_initial_s"]) == 3.0 and int(d["playout_delay_changes"]) == 1
    need = float(d["playout_need_p99_ms"])
    assert 1250 <= need <= 1600 and new == pytest.approx(math.ceil((need / 1e3 + 0.2) * 100 - 1e-6) / 100, abs=0.011)
