"""The whole `sim` graph as real processes under scripts/graph.sh, on a tiny model trained here.

One graph (tokenizer on its topic source, so the test can speak several utterances into it) serves
three checks, in order:

1. a WAV made by the test (espeak-ng, ~4 s), published as AudioChunks at real time: an independent
   subscriber sees /robot/joint_cmd at 30 Hz (stamps exactly 1/30 s apart, receipts 30 +- 1.5 Hz on
   average), names in config order, positions within the joint limits, ~30 frames per second of audio;
2. the generator SIGKILLed mid-utterance: /robot/motor_cmd holds, then ramps to the rest pose, the
   measured /joint_states end near rest, the supervisor restarts the generator (restarts = 1) and
   the next utterance comes out as /robot/joint_cmd again;
3. /robot/estop true while commands stream: at most two following /robot/motor_cmd leave the bridge
   after the e-stop was published (DDS source times; four allowed: a machine twice as slow), none
   later; false keeps it stopped, and the /robot/rearm service releases it.

First (before that graph starts: two graphs on one domain would hear each other), `graph.sh demo`
on the same WAV writes demo.mp4 (video + audio), an MCAP bag and summary.json.
"""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
import torch

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from robogesture.audio import tts
from robogesture.audio.resample import resample
from robogesture.demo_summary import arrival_rate_hz
from robogesture.node_params import MpcFilterParams
from robogesture.robot import RobotConfig
from robogesture_msgs.msg import AudioChunk, MotorCommand
from robogesture_nodes.common import (
    QOS_DIAGNOSTICS,
    QOS_ESTOP,
    QOS_JOINT_CMD,
    QOS_STATE_SUB,
    diagnostic_values,
    pub_qos,
    to_sec,
)

pytestmark = [pytest.mark.ros, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[1]
GRAPH = REPO / "scripts" / "graph.sh"
torch.set_num_threads(1)
FPS = 30.0
SR = 16000
BLOCK = 320  # 20 ms, a microphone's block
CONTROL_HZ = 200.0  # config/g1_bridge.yaml


@pytest.fixture(scope="module")
def cfg() -> RobotConfig:
    return RobotConfig.load()


@pytest.fixture(scope="module")
def model(tiny_gesture_model):
    return [
        f"aligner:checkpoint:={tiny_gesture_model['aligner']}",
        f"generator:checkpoint:={tiny_gesture_model['generator']}",
    ]


@pytest.fixture(scope="module")
def wav(tmp_path_factory) -> Path:
    """~4 s of espeak-ng speech at 16 kHz, written as a WAV file."""
    u = tts.synthesize("Hello there. I am a robot, and I wave my hands while I talk to you.", engine="espeak")
    x = resample(u.samples, u.sample_rate, SR).astype(np.float32)
    x = np.pad(x, (0, max(0, 4 * SR - len(x))))[: int(4.2 * SR)]
    path = tmp_path_factory.mktemp("speech") / "speech.wav"
    sf.write(path, x, SR, subtype="FLOAT")
    return path


STATE = Path(tempfile.mkdtemp(prefix="graph_e2e_state_"))  # this module's e-stop latch, apart from other tests


def graph(*args: str, timeout: float = 180) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["bash", str(GRAPH), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "ROBOGESTURE_STATE_DIR": str(STATE)},
    )


def alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


class Probe(Node):
    """Speaks into the tokenizer's topic source and records what the graph publishes."""

    def __init__(self, cfg: RobotConfig) -> None:
        super().__init__("graph_e2e_probe")
        self.cfg = cfg
        self.cmd: list[tuple[float, float, list[str], np.ndarray]] = []  # (wall, stamp, names, q)
        self.mc: list[tuple[float, float, bool, np.ndarray, int]] = []  # (wall, stamp, hold, q, source time ns)
        self.js: list[tuple[float, np.ndarray]] = []  # (wall, q)
        self.diag: dict[str, list[dict[str, str]]] = {}
        self.audio_pub = self.create_publisher(AudioChunk, "/audio/input", pub_qos("/audio/chunk"))
        self.estop_pub = self.create_publisher(Bool, "/robot/estop", QOS_ESTOP)
        self.rearm = self.create_client(Trigger, "/robot/rearm")
        self.create_subscription(JointState, "/robot/joint_cmd", self._on_cmd, QOS_JOINT_CMD)
        self.create_subscription(MotorCommand, "/robot/motor_cmd", self._on_mc, QOS_STATE_SUB)
        self.create_subscription(JointState, "/joint_states", self._on_js, QOS_STATE_SUB)
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, QOS_DIAGNOSTICS)

    def _on_cmd(self, m: JointState) -> None:
        self.cmd.append((time.monotonic(), to_sec(m.header.stamp), list(m.name), np.array(m.position)))

    def _on_mc(self, m: MotorCommand, info) -> None:  # info: the sample's DDS timestamps (ns)
        self.mc.append(
            (
                time.monotonic(),
                to_sec(m.header.stamp),
                bool(m.hold),
                np.array(m.q, np.float64),
                int(info["source_timestamp"]),
            )
        )

    def _on_js(self, m: JointState) -> None:
        self.js.append((time.monotonic(), np.array(m.position)))

    def _on_diag(self, m: DiagnosticArray) -> None:
        for st in m.status:
            self.diag.setdefault(st.name, []).append(diagnostic_values(st))

    def wait_for(self, cond, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not cond():
            assert time.monotonic() < deadline, f"timed out after {timeout} s waiting for {what}"
            rclpy.spin_once(self, timeout_sec=0.01)

    def speak(self, x: np.ndarray, utt: str, on_block=None) -> None:
        """Publish ``x`` as unstamped AudioChunks at real time (the tokenizer stamps the utterance)."""
        start = time.monotonic()
        n = (len(x) + BLOCK - 1) // BLOCK
        for i in range(n):
            while time.monotonic() < start + (i + 1) * BLOCK / SR:  # a block exists once its audio does
                rclpy.spin_once(self, timeout_sec=0.002)
            msg = AudioChunk()
            msg.seq, msg.utterance_id, msg.sample_rate = i, utt, SR
            msg.samples = x[i * BLOCK : (i + 1) * BLOCK].astype(np.float32)
            msg.end_of_utterance = i == n - 1
            self.audio_pub.publish(msg)
            if on_block is not None:
                on_block(i * BLOCK / SR)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        self.wait_for(lambda: time.monotonic() >= end, seconds + 1, f"{seconds} s")

    def quiet_for(self, seconds: float, timeout: float) -> None:
        """Wait until no /robot/joint_cmd frame arrived for ``seconds`` (the stream has ended)."""

        def quiet() -> bool:
            return bool(self.cmd) and time.monotonic() - self.cmd[-1][0] > seconds

        self.wait_for(quiet, timeout, f"/robot/joint_cmd to pause for {seconds} s")


# s, the demo test's playout delay: its first chunk needed up to 1.64 s here and 2.44 s on a CI machine; headroom for
# a machine twice as slow
DEMO_DELAY = 3.5


# runs before `running` starts: two graphs on one ROS domain would hear each other
def test_demo_writes_video_bag_and_summary(tmp_path, model, wav):
    from rosbags.highlevel import AnyReader

    out = tmp_path / "demo"
    # headroom for a machine twice as slow: the graph's first chunk (cold paths in every node) has
    # needed up to 1.64 s here (2.44 s on CI) from its audio start; the default 1.5 s is measured in reports/graph.md
    delay = [f"{n}:playout_delay:={DEMO_DELAY}" for n in ("mpc_filter", "generator", "tokenizer")]
    sets = [a for kv in [*model, *delay] for a in ("--set", kv)]
    res = graph("demo", "--out", str(out), "--audio", str(wav), *sets, timeout=240)
    assert res.returncode == 0, res.stderr[-3000:]
    seconds = sf.info(wav).duration

    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) == {
        "joint_cmd_msgs",
        "joint_cmd_rate_hz",
        "chunks",
        "late_chunks",
        "processing_latency_ms",
        "collision_frames",
        "limit_violations",
        "playout_delay",
    }
    assert set(summary["processing_latency_ms"]) == {"median", "p99"}
    pd = summary["playout_delay"]  # adaptive (the default): measured, and what the next utterance gets
    assert pd["adaptive"] is True and pd["initial_s"] == pd["used_s"] == DEMO_DELAY, pd
    fp = MpcFilterParams()  # the node's defaults (config/mpc_filter.yaml sets the same)
    target = min(max(pd["need_p99_ms"] / 1e3 + fp.playout_margin, fp.playout_min), fp.playout_max)  # p99 + margin
    assert pd["need_p99_ms"] > 1000  # a chunk needs its own second of audio first
    # adapt_after: 5 chunks; step 0.05 s; a lower delay only after 300 chunks (playout_release)
    if summary["chunks"] < 5 or target < DEMO_DELAY + 0.06:
        assert pd["next_s"] == DEMO_DELAY, pd
    else:
        assert pd["next_s"] == pytest.approx(target, abs=0.011), pd
    print("demo summary:", summary)
    assert abs(summary["joint_cmd_msgs"] - FPS * seconds) <= FPS
    assert abs(summary["joint_cmd_rate_hz"] - FPS) <= 1.5  # mean arrival rate; headroom for a loaded machine
    assert abs(summary["chunks"] - np.ceil(seconds)) <= 1
    assert summary["late_chunks"] == 0
    lat = summary["processing_latency_ms"]
    assert 0 < lat["median"] <= lat["p99"] < DEMO_DELAY * 1e3  # under the playout delay, or chunks would be late
    assert summary["collision_frames"] == 0 and summary["limit_violations"] == 0

    with AnyReader([out / "bag"]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert (out / "bag" / "metadata.yaml").is_file() and list((out / "bag").glob("*.mcap"))
    for topic in (
        "/audio/chunk",
        "/audio/tokens",
        "/gesture/features",
        "/gesture/motion_raw",
        "/robot/joint_cmd",
        "/robot/motor_cmd",
        "/joint_states",
        "/diagnostics",
        "/pipeline/timing",
    ):
        assert counts.get(topic, 0) > 0, f"{topic} missing from the bag"
    assert counts["/robot/joint_cmd"] == summary["joint_cmd_msgs"]

    import imageio_ffmpeg

    probe = subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(out / "demo.mp4")], capture_output=True, text=True
    )
    assert "Video: h264" in probe.stderr and "Audio: aac" in probe.stderr, probe.stderr
    n_frames, _ = imageio_ffmpeg.count_frames_and_secs(str(out / "demo.mp4"))
    assert n_frames >= FPS * seconds  # the speech plus the playout delay
    details = json.loads((out / "details.json").read_text())
    assert details["speech_start_to_first_joint_cmd_s"] >= details["playout_delay_s"]
    usage = json.loads((out / "resources.json").read_text())
    assert set(usage["nodes"]) == {"recorder", "sim", "g1_bridge", "mpc_filter", "generator", "aligner", "tokenizer"}
    assert not list((out / "graph").glob("*.pid"))  # every node stopped


@pytest.fixture(scope="module")
def running(tmp_path_factory, model, cfg):
    """The `sim` profile up under graph.sh, and the probe with every link of the pipeline matched."""
    run = tmp_path_factory.mktemp("graph") / "run"
    sets = [a for kv in model for a in ("--set", kv)]
    up = graph(
        "up", "--profile", "sim", "--run-dir", str(run), *sets, "--set", f"recorder:output:={run.parent / 'bag'}"
    )
    assert up.returncode == 0, up.stderr + (run / "supervisor.log").read_text()
    rclpy.init()
    probe = Probe(cfg)
    try:
        subs = {
            "/audio/input": 1,
            "/audio/tokens": 2,
            "/gesture/features": 2,
            "/gesture/motion_raw": 2,
            "/robot/joint_cmd": 3,
        }
        probe.wait_for(
            lambda: all(probe.count_subscribers(t) >= n for t, n in subs.items()) and bool(probe.js),
            30,
            "the graph's subscriptions and /joint_states",
        )
        yield run, probe
    finally:
        pids = [int(f.read_text()) for f in run.glob("*.pid")]  # the nodes now, and the supervisor
        probe.destroy_node()
        rclpy.try_shutdown()
        down = graph("down", "--run-dir", str(run))
        assert down.returncode == 0, down.stderr
    assert len(pids) == 8 and not any(alive(p) for p in pids)


def test_speech_through_the_graph_then_a_killed_generator(running, wav, cfg):
    run, probe = running
    x, sr = sf.read(wav, dtype="float32")
    assert sr == SR
    seconds = len(x) / SR

    # ---- 1. an utterance through the whole graph
    probe.speak(x, "speech-1")
    probe.quiet_for(1.0, 20)
    cmds = list(probe.cmd)
    wall = np.array([c[0] for c in cmds])
    stamps = np.array([c[1] for c in cmds])
    Q = np.stack([c[3] for c in cmds])
    rate = arrival_rate_hz(wall, stamps, FPS)  # mean over stretches of consecutive frames
    print(f"utterance 1: {len(cmds)} frames for {seconds:.2f} s of audio, mean receipt rate {rate:.2f} Hz")
    steps = np.diff(stamps)
    assert np.allclose(steps[steps < 1.5 / FPS], 1.0 / FPS, atol=1e-6)  # the stream's own clock: exact
    assert abs(rate - FPS) <= 1.5  # the receipts: headroom for a loaded machine's jitter
    assert all(c[2] == list(cfg.ros_joint_names) for c in cmds)  # Unitree's names (robot.yaml ros_joint_suffix)
    assert np.all(np.diff(stamps) > 0)
    assert np.all(np.isfinite(Q)) and np.all(Q >= cfg.lower - 1e-6) and np.all(Q <= cfg.upper + 1e-6)
    assert abs(len(cmds) - FPS * seconds) <= FPS  # one chunk of slack: the last one is partial

    # ---- 2. kill the generator mid-utterance
    gen_pid = int((run / "generator.pid").read_text())
    n_cmd, n_mc = len(probe.cmd), len(probe.mc)
    killed = []

    def kill_mid_stream(t_audio: float) -> None:
        if not killed and t_audio >= 1.5:  # chunk 0 is generated, the rest is not
            os.kill(gen_pid, signal.SIGKILL)
            killed.append(time.monotonic())

    probe.speak(x, "speech-2", kill_mid_stream)
    assert killed
    probe.wait_for(lambda: len(probe.cmd) > n_cmd, 10, "the frames generated before the kill")
    probe.quiet_for(0.5, 15)
    last_cmd = probe.cmd[-1][0]
    rest = np.asarray(cfg.rest, np.float64)
    probe.wait_for(
        lambda: probe.mc and probe.mc[-1][0] > last_cmd + 1.5 and np.abs(probe.mc[-1][3] - rest).max() < 1e-3,
        15,
        "the bridge at rest",
    )
    # HOLD starts command_timeout (0.2 s) after the bridge received the last command; on a loaded
    # machine the bridge can receive it later than this probe, so the onset is read from the bridge's
    # own motor commands, with headroom for a machine twice as slow; from the onset on it never follows
    later = [m for m in probe.mc[n_mc:] if m[0] > last_cmd]
    onset = next((k for k, m in enumerate(later) if m[2]), None)
    assert onset is not None, "the bridge did not hold after the commands stopped"
    assert later[onset][0] - last_cmd < 1.5, f"HOLD began {later[onset][0] - last_cmd:.2f} s after the last command"
    after = later[onset:]
    assert all(m[2] for m in after), "the bridge followed again after the commands stopped"
    # the hold is where the motion stops within the caps: braking takes at most 1/8 s (the waist's
    # 1 rad/s at 8 rad/s^2); HOLD lasts hold_duration (1 s) on the bridge's clock (the motor
    # commands' stamps), so >= 0.4 s of it lies past 0.25 s after the onset
    settled = [m for m in after if m[1] > after[0][1] + 0.25]
    still = list(itertools.takewhile(lambda m: np.abs(m[3] - settled[0][3]).max() < 1e-3, settled))
    assert still and still[-1][1] - still[0][1] >= 0.4, f"the hold pose moved after {still[-1][1] - still[0][1]:.2f} s"
    dist = np.array([np.abs(m[3] - rest).max() for m in settled])
    # towards rest all the way: a late bridge tick can make the limiter's tracking of the ramp lag and
    # catch up by a few 1e-4 rad (within the caps), never more than 2 mrad back
    up = np.nonzero(np.diff(dist) > 2e-3)[0]
    assert up.size == 0, (
        "the ramp to rest does not approach rest monotonically",
        [
            (
                round(settled[k + 1][1] - settled[0][1], 3),
                float(dist[k + 1] - dist[k]),
                int(np.argmax(np.abs(settled[k + 1][3] - rest))),
            )
            for k in up[:5]
        ],
        len([c for c in probe.cmd if c[0] > last_cmd]),
    )  # (s into the hold, step, joint), later joint_cmd frames
    js_end = np.stack([q for t, q in probe.js if t > probe.mc[-1][0] - 0.3])
    print(f"ramp: hold {dist[0]:.3f} rad from rest, measured at the end {np.abs(js_end - rest).max():.3f} rad")
    assert np.abs(js_end - rest).max() < 0.1

    def restarted() -> bool:
        pid_file, ready = run / "generator.pid", run / "ready" / "generator.ready"
        return (
            (run / "generator.restarts").read_text().strip() == "1"
            and ready.is_file()
            and pid_file.is_file()
            and int(pid_file.read_text()) != gen_pid
            and alive(int(pid_file.read_text()))
        )

    probe.wait_for(restarted, 60, "the supervisor to restart the generator")
    assert "generator died" in (run / "supervisor.log").read_text()
    n_diag = len(probe.diag.get("generator", []))

    def wired() -> bool:  # the new process's own view: DDS has matched both of its topics
        return any(
            int(d["features_publishers"]) >= 1 and int(d["motion_subscribers"]) >= 1
            for d in probe.diag.get("generator", [])[n_diag:]
        )

    probe.wait_for(wired, 30, "the new generator matched to the aligner and the filter")
    probe.spin_for(0.5)  # the aligner's side of the match settles with the generator's

    # ---- the next utterance plays again
    n_cmd = len(probe.cmd)
    probe.speak(x, "speech-3")
    probe.wait_for(lambda: len(probe.cmd) - n_cmd >= 2 * FPS, 15, "/robot/joint_cmd from the next utterance")
    probe.quiet_for(1.0, 20)
    assert abs(len(probe.cmd) - n_cmd - FPS * seconds) <= FPS, "frames of the next utterance were lost"
    gen = probe.diag["generator"][-1]
    print(
        f"utterance 3 after the restart: {len(probe.cmd) - n_cmd} frames, "
        f"generator missing_chunks {gen['missing_chunks']}"
    )


def test_estop_stops_motor_commands_within_one_tick(running, wav):
    run, probe = running
    x, _ = sf.read(wav, dtype="float32")

    def generator_wired() -> bool:  # a generator is up and matched (the test above restarts it)
        d = probe.diag.get("generator", [])
        return (run / "ready" / "generator.ready").is_file() and bool(d) and int(d[-1]["motion_subscribers"]) >= 1

    probe.wait_for(generator_wired, 60, "a generator matched to the filter")
    n_cmd = len(probe.cmd)
    probe.speak(x[: 3 * SR], "speech-4")
    probe.wait_for(lambda: len(probe.cmd) - n_cmd >= 5 and not probe.mc[-1][2], 30, "a following bridge")
    n_mc = len(probe.mc)
    t_pub_ns = time.time_ns()
    probe.estop_pub.publish(Bool(data=True))
    probe.wait_for(lambda: any(m[2] for m in probe.mc[n_mc:]), 10, "a holding motor_cmd after the e-stop")
    n_cmd_latch = len(probe.cmd)
    probe.wait_for(lambda: len(probe.cmd) - n_cmd_latch >= 5, 10, "joint commands still streaming after the e-stop")
    k_hold = next(k for k in range(n_mc, len(probe.mc)) if probe.mc[k][2])
    after = probe.mc[k_hold:]
    following = [m for m in probe.mc[n_mc:] if not m[2] and m[4] > t_pub_ns]
    assert all(m[2] for m in after), "a motor_cmd after the e-stop follows the commands"
    assert max(np.abs(m[3] - after[0][3]).max() for m in after) < 1e-6
    print(
        f"e-stop: {len(following)} following motor_cmd sent after the e-stop was published, the first holding "
        f"one {(after[0][4] - t_pub_ns) * 1e-6:.1f} ms after it (DDS source times)"
    )
    assert len(following) <= 4  # two control ticks, doubled: headroom for a machine twice as slow
    probe.estop_pub.publish(Bool(data=False))
    probe.quiet_for(0.5, 20)
    t_clear = time.monotonic()
    probe.spin_for(0.5)
    assert all(m[2] for m in probe.mc if m[0] > t_clear), "clearing /robot/estop resumed motion"
    assert probe.rearm.wait_for_service(timeout_sec=10)
    future = probe.rearm.call_async(Trigger.Request())
    probe.wait_for(future.done, 10, "the /robot/rearm response")
    assert future.result().success, future.result().message
