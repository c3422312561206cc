"""Node parameters: declared from one dataclass each (robogesture.node_params), changed at run time.

First without ROS: the params files load into the dataclasses, every parameter has a description,
and the run-time ones are the expected few; list parameters (the responder's styles, the
tokenizer's paths) are typed and checked element by element. Then each of g1_bridge, mpc_filter,
generator, responder and aligner (which has no run-time parameters) runs as the installed executable with its params
file, and the test calls
its /<node>/set_parameters service from this process (rclpy's AsyncParameterClient): a value out of
range, of the wrong type or not among the choices is refused with a reason, and so is a read-only
parameter; a valid change is accepted, reported on /diagnostics and acts on the next control tick
(the bridge's gains and velocity cap on /robot/motor_cmd) or chunk (the filter's margin on
/robot/joint_cmd, equal to the offline filter with that margin; the generator's amplitude and
guidance on /gesture/motion_raw) or utterance (the responder's max_repeat_prompts). A bad value at
start (recorder, tokenizer, speaker, aligner, foxglove) ends the process with exit code 2 and one
line naming the parameter.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from robogesture.node_params import (
    DEFAULT_TOPICS,
    AlignerParams,
    FoxgloveParams,
    G1BridgeParams,
    GeneratorParams,
    ListenerParams,
    MpcFilterParams,
    RecorderParams,
    ResponderParams,
    SpeakerParams,
    TokenizerParams,
    load_params,
)
from robogesture.params import flat, specs, string_list
from robogesture_sim.node_params import SimParams

REPO = Path(__file__).resolve().parents[1]
BIN = REPO / "install/robogesture_nodes/lib/robogesture_nodes"
FPS = 30
RUNTIME = {
    "g1_bridge": (G1BridgeParams, {"vel_scale", "gain_scale"}),
    "mpc_filter": (MpcFilterParams, {"dist_th", "activation_margin"}),
    "generator": (GeneratorParams, {"guidance", "history_scale", "audio_scale", "amplitude"}),
    "tokenizer": (TokenizerParams, set()),
    "listener": (ListenerParams, set()),
    "recorder": (RecorderParams, set()),
    "responder": (ResponderParams, {"max_repeat_prompts"}),
    "speaker": (SpeakerParams, set()),
    "sim": (SimParams, set()),
    "aligner": (AlignerParams, set()),
    "foxglove": (FoxgloveParams, set()),
}
FILES = {"tokenizer": REPO / "config" / "tokenizer_node.yaml"}  # (config/tokenizer.yaml: the backend)


def params_file(node: str) -> Path:
    return FILES.get(node, REPO / "config" / f"{node}.yaml")


# ---------------------------------------------------------------------------------------------- ROS-free
def names_in(section: dict, prefix: str = "") -> set[str]:
    """The dotted parameter names a ROS params mapping sets (``unitree: {dds_domain: 0}``: unitree.dds_domain)."""
    out: set[str] = set()
    for key, value in section.items():
        out |= names_in(value, f"{prefix}{key}.") if isinstance(value, dict) else {f"{prefix}{key}"}
    return out


@pytest.mark.parametrize("node", sorted(RUNTIME))
def test_params_files_load_into_the_dataclasses(node, tmp_path):
    cls, runtime = RUNTIME[node]
    loaded = flat(load_params(cls, node, params_file(node)))
    defaults = flat(cls())
    # the files set the defaults, written with 4 digits where the default is one frame (1/30 s)
    differ = {k: (defaults[k], v) for k, v in loaded.items() if v != defaults[k]}
    assert all(k in ("delay", "max_lag") and v == pytest.approx(d, abs=1e-4) for k, (d, v) in differ.items()), differ
    all_specs = specs(cls)
    section = yaml.safe_load(params_file(node).read_text())[node]["ros__parameters"]
    assert names_in(section) == {s.name for s in all_specs}  # every parameter is set (and commented) in its file
    assert all(s.description for s in all_specs)
    assert {s.name for s in all_specs if s.runtime} == runtime
    assert all(s.lo is not None for s in all_specs if s.type in (int, float))  # every number has a range

    bad = tmp_path / "bad.yaml"
    for text, why in (
        (f"{node}: {{ros__parameters: {{no_such: 1}}}}", "unknown parameter"),
        (f"{node}: {{ros__parameters: {{diagnostics_period: fast}}}}", "must be a float"),
        (f"{node}: {{ros__parameters: {{diagnostics_period: 0}}}}", "must be > 0"),
    ):
        bad.write_text(text)
        with pytest.raises(ValueError, match=why):
            load_params(cls, node, bad)
    assert load_params(cls, node, params_file(node), overrides={"diagnostics_period": 2}).diagnostics_period == 2.0


def test_load_params_overrides_keep_dataclass_checks():
    """A run-time value out of a dataclass's range is refused offline too (the same spec)."""
    with pytest.raises(ValueError, match=r"vel_scale must be in \(0, 1\]"):
        load_params(G1BridgeParams, "g1_bridge", overrides={"vel_scale": 2.0})
    p = load_params(G1BridgeParams, "g1_bridge", overrides={"unitree.interface": "eth0"})
    assert p.unitree.interface == "eth0" and dataclasses.is_dataclass(p.unitree)


def test_list_parameters_are_typed_and_checked_element_by_element():
    tok = TokenizerParams
    file = params_file("tokenizer")
    responder = load_params(ResponderParams, "responder", overrides={"style_amplitude": [1, 2, 1, 1, 1, 1, 1, 1]})
    assert responder.style_amplitude == (1.0, 2.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0)  # integers taken as floats
    assert all(type(a) is float for a in responder.style_amplitude)
    assert responder.style_tags == ("chat", "excited", "warm", "angry", "sad", "surprised", "calm", "thinking")
    for name, value, why in (
        ("style_amplitude", [1.0, 5.0], r"a list of floats in \(0, 3\]"),
        ("style_amplitude", [0.0], "must be > 0"),
        ("style_tempo", [1.0, float("inf")], "in"),
        ("style_amplitude", [1.0, "big"], "must be a list of floats"),
        ("style_tags", "chat", "must be a list of strings"),
        ("style_tags", ["chat", 3], "must be a list of strings"),
    ):
        with pytest.raises(ValueError, match=why):
            load_params(ResponderParams, "responder", overrides={name: value})
    # one path or several (one utterance each): both are fine, nothing else is
    assert load_params(tok, "tokenizer", file).audio_path == "" and string_list("") == []
    several = load_params(tok, "tokenizer", file, overrides={"audio_path": ["a.wav", "", "b.wav"]}).audio_path
    assert several == ("a.wav", "", "b.wav") and string_list(several) == ["a.wav", "b.wav"]
    assert string_list(load_params(tok, "tokenizer", file, overrides={"text": "Hello."}).text) == ["Hello."]
    with pytest.raises(ValueError, match="audio_path must be a string or a list of strings, got 5"):
        load_params(tok, "tokenizer", file, overrides={"audio_path": 5})
    assert load_params(RecorderParams, "recorder").topics == DEFAULT_TOPICS
    with pytest.raises(ValueError, match=r"timestep must be in \(0, 0.002\]"):
        load_params(SimParams, "sim", overrides={"timestep": 0.005})
    with pytest.raises(ValueError, match="must be one of"):
        load_params(tok, "tokenizer", file, overrides={"source": "radio"})


# ---------------------------------------------------------------------------------------------- processes
rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from robogesture.robot import RobotConfig
from robogesture_msgs.msg import AlignerFeatures, MotionChunk, MotorCommand
from robogesture_nodes import dialogue_topics as dt
from robogesture_nodes.common import (
    QOS_CHUNKS,
    QOS_DIAGNOSTICS,
    QOS_JOINT_CMD,
    QOS_STATE_PUB,
    QOS_STATE_SUB,
    diagnostic_values,
    to_sec,
    to_stamp,
)
from ros_wait import wait_for as spin_wait


class Probe(Node):
    """The other process: a parameter client of ``target`` and recorders of its output topics."""

    def __init__(self, target: str) -> None:
        super().__init__(f"{target}_params_probe")
        self.target = target
        self.client = AsyncParameterClient(self, target)
        self.diag: list[dict[str, str]] = []
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, QOS_DIAGNOSTICS)

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_diag(self, msg: DiagnosticArray) -> None:
        self.diag += [diagnostic_values(st) for st in msg.status if st.name == self.target]

    def wait_for(self, cond, timeout: float, what: str, procs=()) -> None:
        spin_wait(self, cond, timeout, what, procs)

    def set(self, *pairs: tuple[str, object]) -> list:
        """One SetParameters service call; the per-parameter results."""
        assert self.client.wait_for_services(timeout_sec=30), f"no parameter services on /{self.target}"
        future = self.client.set_parameters([Parameter(name, value=value) for name, value in pairs])
        self.wait_for(future.done, 10, "the set_parameters response")
        return list(future.result().results)

    def get(self, *names: str) -> list:
        future = self.client.get_parameters(list(names))
        self.wait_for(future.done, 10, "the get_parameters response")
        return list(future.result().values)  # rcl_interfaces/ParameterValue

    def refused(self, name: str, value: object, why: str) -> None:
        (result,) = self.set((name, value))
        assert not result.successful, f"{name} = {value!r} was accepted"
        assert why in result.reason, f"{name} = {value!r}: {result.reason!r}"

    def diag_with(self, **values: str):
        """Wait for a /diagnostics report with these values; returns it."""

        def found():
            return next((d for d in reversed(self.diag) if all(d.get(k) == v for k, v in values.items())), None)

        self.wait_for(lambda: found() is not None, 10, f"/diagnostics with {values}")
        return found()


@pytest.fixture
def ros():
    rclpy.init()
    yield
    rclpy.try_shutdown()


def read_only(probe: Probe, *names_values: tuple[str, object]) -> None:
    for name, value in names_values:
        probe.refused(name, value, "read-only")


@pytest.mark.ros
@pytest.mark.slow
def test_g1_bridge_caps_and_gains_change_at_run_time(launch_node, ros):
    cfg = RobotConfig.load()
    proc = launch_node("robogesture_nodes", "g1_bridge")
    probe = Probe("g1_bridge")
    motor: list[tuple[float, MotorCommand]] = []  # (stamp, message)
    probe.create_subscription(
        MotorCommand, "/robot/motor_cmd", lambda m: motor.append((to_sec(m.header.stamp), m)), QOS_STATE_SUB
    )
    js_pub = probe.create_publisher(JointState, "/joint_states", QOS_STATE_PUB)
    cmd_pub = probe.create_publisher(JointState, "/robot/joint_cmd", QOS_JOINT_CMD)
    names = list(cfg.ros_joint_names)
    probe.create_timer(0.02, lambda: js_pub.publish(JointState(name=names, position=cfg.rest.tolist())))
    target = None  # the joint command the probe streams at 30 Hz while set

    def send() -> None:
        if target is not None:
            msg = JointState(name=names, position=target.tolist())
            msg.header.stamp = probe.get_clock().now().to_msg()
            cmd_pub.publish(msg)

    probe.create_timer(1.0 / FPS, send)
    try:
        probe.wait_for(lambda: motor and probe.diag, 60, "the bridge holding the measured pose", (proc,))
        probe.refused("vel_scale", 1.5, "out of range")
        probe.refused("vel_scale", 0.0, "must be > 0")  # the open bound: no descriptor says it
        probe.refused("vel_scale", "fast", "Wrong parameter type")
        probe.refused("gain_scale", float("nan"), "out of range")
        read_only(
            probe, ("backend", "unitree"), ("control_rate", 100.0), ("unitree.dds_domain", 5), ("return_to_rest", True)
        )
        assert [v.double_value for v in probe.get("vel_scale", "gain_scale")] == [1.0, 1.0]

        results = probe.set(("gain_scale", 0.25), ("vel_scale", 0.2))
        assert all(r.successful for r in results), results
        applied = probe.now()
        assert [v.double_value for v in probe.get("vel_scale", "gain_scale")] == [0.2, 0.25]
        # the next tick: every motor command stamped after the response has the new gains
        probe.wait_for(lambda: sum(s > applied for s, _ in motor) >= 5, 5, "motor commands after the change", (proc,))
        for s, m in motor:
            if s > applied:
                np.testing.assert_allclose(m.kp, cfg.kp * 0.25, rtol=1e-6)
                np.testing.assert_allclose(m.kd, cfg.kd * 0.5, rtol=1e-6)
        d = probe.diag_with(vel_scale="0.2", gain_scale="0.25", parameter_changes="2")
        assert d["state"] == "HOLD", d

        # a 1 rad move of the left shoulder: blended in within the new cap (0.2 x 5 rad/s), up to it
        j = cfg.index("left_shoulder_pitch")
        target = cfg.rest.copy()
        target[j] -= 1.0
        start = probe.now()
        probe.wait_for(lambda: motor[-1][0] > start + 2.2, 10, "2.2 s of following", (proc,))
        target = None
        dq = np.array([m.dq for s, m in motor if s > start], np.float64)
        assert np.all(np.abs(dq) <= cfg.cap_vel * 0.2 * (1 + 1e-5) + 1e-6), np.abs(dq).max(axis=0)
        assert np.abs(dq[:, j]).max() > 0.8 * cfg.cap_vel[j] * 0.2  # the motion reached the cap

        (result,) = probe.set(("vel_scale", 1))  # an integer for a float, as `ros2 param set ... 1` sends it
        assert result.successful, result.reason
        (value,) = probe.get("vel_scale")
        assert value.type == Parameter.Type.DOUBLE.value and value.double_value == 1.0
        probe.diag_with(vel_scale="1", parameter_changes="3")
        assert proc.poll() is None
    finally:
        probe.destroy_node()


def left_arm_through_the_torso(cfg: RobotConfig, frames: int) -> np.ndarray:
    """The left arm swept from beside the body across the chest (the raw motion collides)."""
    q = cfg.rest.copy()
    q[cfg.index("left_shoulder_pitch")], q[cfg.index("left_elbow")] = -0.3, 1.5
    Q = np.repeat(q[None], frames, axis=0)
    Q[:, cfg.index("left_shoulder_roll")] = np.linspace(0.3, -1.2, frames)
    Q[:, cfg.index("left_shoulder_yaw")] = np.linspace(0.0, 0.5, frames)
    return Q.astype(np.float32).astype(np.float64)  # as sent


@pytest.mark.ros
@pytest.mark.slow
def test_mpc_filter_margins_change_at_run_time(launch_node, ros):
    from robogesture.collision import CollisionModel
    from robogesture.safety import FilterConfig, SafetyFilter

    delay = 1.0
    proc = launch_node(
        "robogesture_nodes", "mpc_filter", "-p", f"playout_delay:={delay}", "-p", "adaptive_playout:=false"
    )
    collision = CollisionModel()
    cfg = collision.cfg
    Q = left_arm_through_the_torso(cfg, FPS)
    base = FilterConfig.load().with_overrides(velocity_caps=True)  # as the node runs it
    wide = SafetyFilter(base.with_overrides(dist_th=0.03), collision).filter_trajectory(Q, cfg.rest)[0]
    narrow = SafetyFilter(base, collision).filter_trajectory(Q, cfg.rest)[0]
    assert np.abs(wide - narrow).max() > 1e-3  # the margin matters for this motion

    probe = Probe("mpc_filter")
    cmds: list[tuple[float, np.ndarray]] = []
    probe.create_subscription(
        JointState,
        "/robot/joint_cmd",
        lambda m: cmds.append((to_sec(m.header.stamp), np.array(m.position))),
        QOS_JOINT_CMD,
    )
    motion_pub = probe.create_publisher(MotionChunk, "/gesture/motion_raw", QOS_CHUNKS)
    try:
        probe.wait_for(
            lambda: motion_pub.get_subscription_count() >= 1 and probe.diag, 60, "the mpc_filter node", (proc,)
        )
        assert probe.diag[-1]["dist_th"] == f"{base.dist_th:g}"
        probe.refused("dist_th", -2.0, "out of range")
        probe.refused("activation_margin", "wide", "Wrong parameter type")
        probe.refused("dist_th", 0.045, "dist_th < activation_margin")  # the filter's own check (0.04)
        probe.refused("activation_margin", 0.08, "collision.margin")  # beyond robot.yaml's distances
        read_only(probe, ("playout_delay", 2.0), ("filter_config", "/tmp/filter.yaml"), ("velocity_caps", False))

        (result,) = probe.set(("dist_th", 0.03))
        assert result.successful, result.reason
        probe.diag_with(dist_th="0.03", activation_margin=f"{base.activation_margin:g}", parameter_changes="1")

        t0 = probe.now() + 0.05  # the next chunk: frame k plays at t0 + k / fps + delay
        msg = MotionChunk(
            seq=0,
            utterance_id="params-1",
            fps=float(FPS),
            joint_names=list(cfg.joint_names),
            frames=len(Q),
            positions=Q.astype(np.float32).ravel(),
            end_of_utterance=True,
        )
        msg.header.stamp = to_stamp(t0)
        motion_pub.publish(msg)
        probe.wait_for(
            lambda: cmds and cmds[-1][0] >= t0 + delay + (FPS - 1.5) / FPS, 10, "the chunk's frames", (proc,)
        )
        got = {round((s - t0 - delay) * FPS): q for s, q in cmds}
        assert len(got) >= FPS - 3, sorted(got)  # a frame or two may be late on a loaded machine
        for k, q in got.items():
            np.testing.assert_allclose(q, wide[k], atol=1e-9, err_msg=f"frame {k}")

        (result,) = probe.set(("dist_th", -1.0))  # back to filter.yaml's
        assert result.successful, result.reason
        probe.diag_with(dist_th=f"{base.dist_th:g}", parameter_changes="2")
        assert proc.poll() is None
    finally:
        probe.destroy_node()


@pytest.mark.ros
@pytest.mark.slow
def test_generator_amplitude_and_guidance_change_at_run_time(tiny_gesture_model, launch_node, ros):
    from robogesture.audio.tokenizer import make_tokenizer
    from robogesture.models.inference import AlignerStage
    from robogesture_nodes.aligner_node import features_msg

    model = tiny_gesture_model
    proc = launch_node(
        "robogesture_nodes",
        "generator",
        "-p",
        f"checkpoint:={model['generator']}",
        "-p",
        "threads:=1",
        "-p",
        "playout_delay:=0.0",
    )
    cfg = RobotConfig.load()
    tok = make_tokenizer()
    aligner = AlignerStage.from_dir(model["aligner"], num_threads=1)
    feats = aligner.push(np.zeros((int(2 * tok.frame_rate), tok.num_codebooks), np.int64))
    assert feats
    steps, mode = model["cfg"].inference.steps, model["cfg"].inference.guidance
    other = "history" if mode == "none" else "none"  # the guidance to switch to
    passes = {"none": 1, "history": 2, "history_audio": 3}

    probe = Probe("generator")
    motion: list[MotionChunk] = []
    probe.create_subscription(MotionChunk, "/gesture/motion_raw", motion.append, QOS_CHUNKS)
    features_pub = probe.create_publisher(AlignerFeatures, "/gesture/features", QOS_CHUNKS)
    t0 = probe.now()

    def chunk(seq: int) -> np.ndarray:
        msg = features_msg(feats[0], model["cfg"].aligner.chunk_frames, model["names"])
        msg.header.stamp, msg.chunk_seq, msg.utterance_id = to_stamp(t0 + seq), seq, "params-1"
        features_pub.publish(msg)
        probe.wait_for(lambda: any(m.seq == seq for m in motion), 30, f"motion chunk {seq}", (proc,))
        m = next(m for m in motion if m.seq == seq)
        return np.asarray(m.positions, np.float64).reshape(m.frames, -1)

    body = cfg.upper_body_indices
    try:
        probe.wait_for(lambda: features_pub.get_subscription_count() >= 1 and probe.diag, 60, "the generator", (proc,))
        assert probe.diag[-1]["degrade_levels"] == f"{steps}x{passes[mode]}", probe.diag[-1]
        first = chunk(0)
        assert np.abs(first[:, body] - cfg.rest[body]).max() > 1e-3  # the model gestures

        probe.refused("amplitude", 5.0, "out of range")
        probe.refused("amplitude", "big", "Wrong parameter type")
        probe.refused("guidance", "fancy", "must be one of")
        probe.refused("history_scale", -3.0, "out of range")
        read_only(probe, ("steps", 2), ("checkpoint", "models/generator"), ("noise", "fixed"))

        results = probe.set(("amplitude", 0.0), ("guidance", other))
        assert all(r.successful for r in results), [r.reason for r in results]
        # the next chunk of the same utterance: no upper-body motion about rest, the other guidance
        second = chunk(1)
        np.testing.assert_allclose(second[:, body], np.repeat(cfg.rest[None, body], len(second), 0), atol=1e-6)
        d = probe.diag_with(amplitude="0", guidance=other, parameter_changes="2")
        assert d["degrade_levels"] == f"{steps}x{passes[other]}", d

        (result,) = probe.set(("guidance", ""))  # back to the checkpoint's
        assert result.successful, result.reason
        d = probe.diag_with(guidance=mode, parameter_changes="3")
        assert d["degrade_levels"] == f"{steps}x{passes[mode]}", d
        assert proc.poll() is None
    finally:
        probe.destroy_node()


@pytest.mark.ros
@pytest.mark.slow
def test_aligner_parameters_are_typed_ranged_and_read_only(tiny_gesture_model, launch_node, ros):
    """The aligner reads every parameter once at start: each is read-only, typed and ranged."""
    model = tiny_gesture_model
    # text_weight: an integer for a float parameter, as a params file or `-p` may give it
    proc = launch_node(
        "robogesture_nodes",
        "aligner",
        "-p",
        f"checkpoint:={model['aligner']}",
        "-p",
        "threads:=1",
        "-p",
        "text_weight:=1",
    )
    probe = Probe("aligner")
    try:
        probe.wait_for(lambda: probe.diag, 60, "the aligner", (proc,))
        assert probe.diag[-1]["threads"] == "1" and probe.diag[-1]["semantics"] == "audio"
        # every one is read-only (rclpy says so before it looks at the value's type)
        read_only(
            probe,
            ("topk", 3),
            ("semantics", "fused"),
            ("max_gap_s", 2.0),
            ("checkpoint", "models/aligner"),
            ("lookahead_s", "soon"),
        )
        values = probe.get("lookahead_s", "topk", "semantics", "text_weight")
        assert [v.type for v in values] == [
            Parameter.Type.DOUBLE.value,
            Parameter.Type.INTEGER.value,
            Parameter.Type.STRING.value,
            Parameter.Type.DOUBLE.value,
        ]
        assert values[0].double_value == -1.0 and values[1].integer_value == 5 and values[3].double_value == 1.0
        assert proc.poll() is None
    finally:
        probe.destroy_node()


@pytest.mark.ros
def test_foxglove_parameters_are_typed_ranged_and_read_only(launch_node, ros):
    """The live view reads every parameter once at start (FoxgloveParams): read-only and typed."""
    proc = launch_node("robogesture_nodes", "foxglove", "-p", "port:=0", "-p", "tf_rate:=20")  # an int for a float
    probe = Probe("foxglove")
    try:
        probe.wait_for(lambda: probe.diag, 60, "the foxglove node", (proc,))
        assert int(probe.diag[-1]["port"]) > 0 and probe.diag[-1]["pose_topic"] == "/joint_states"
        read_only(
            probe,
            ("port", 9000),
            ("pose_topic", "/robot/joint_cmd"),
            ("tf_rate", "fast"),
            ("root_frame", "map"),
            ("diagnostics_period", 2.0),
        )
        values = probe.get("port", "pose_topic", "tf_rate", "root_frame")
        assert [v.type for v in values] == [
            Parameter.Type.INTEGER.value,
            Parameter.Type.STRING.value,
            Parameter.Type.DOUBLE.value,
            Parameter.Type.STRING.value,
        ]
        assert values[0].integer_value == 0 and values[2].double_value == 20.0 and values[3].string_value == "world"
        assert proc.poll() is None
    finally:
        probe.destroy_node()


@pytest.mark.ros
@pytest.mark.slow
def test_responder_max_repeat_prompts_changes_at_run_time(launch_node, ros):
    proc = launch_node("robogesture_nodes", "responder")
    probe = Probe("responder")
    replies: list[dict] = []
    probe.create_subscription(String, dt.REPLY, lambda m: replies.append(dt.from_msg(m)), dt.QOS_DIALOGUE)
    utt_pub = probe.create_publisher(String, dt.UTTERANCE, dt.QOS_DIALOGUE)

    def say(uid: str, status: str = "unintelligible") -> None:
        utt_pub.publish(
            dt.to_msg({"utterance_id": uid, "text": "hm blr" if status != "ok" else "hello", "status": status})
        )

    try:
        probe.wait_for(lambda: utt_pub.get_subscription_count() >= 1 and probe.diag, 60, "the responder", (proc,))
        deadline = time.monotonic() + 20  # a greeting until one comes back: matched both ways
        while not replies:
            assert time.monotonic() < deadline, "no reply to the greeting"
            say("hello", "ok")
            end = time.monotonic() + 0.5
            while time.monotonic() < end and not replies:
                rclpy.spin_once(probe, timeout_sec=0.02)
        assert probe.diag[-1]["max_repeat_prompts"] == "2"
        probe.refused("max_repeat_prompts", -1, "out of range")
        probe.refused("max_repeat_prompts", "many", "Wrong parameter type")
        probe.refused("max_repeat_prompts", 1.5, "Wrong parameter type")
        read_only(
            probe,
            ("backend", "chat_endpoint"),
            ("seed", 3),
            ("style_tags", ["chat"]),
            ("style_amplitude", [1.0] * 8),
            ("endpoint_timeout", 5.0),
        )
        (value,) = probe.get("max_repeat_prompts")
        assert value.integer_value == 2

        (result,) = probe.set(("max_repeat_prompts", 0))  # never ask again: silence from the next utterance
        assert result.successful, result.reason
        probe.diag_with(max_repeat_prompts="0", parameter_changes="1")
        n = len(replies)
        say("mumble0")
        probe.diag_with(silent="1")
        (result,) = probe.set(("max_repeat_prompts", 5))
        assert result.successful, result.reason
        say("mumble1")  # the second in a row: 2 <= 5, asked again
        probe.wait_for(
            lambda: any(r["utterance_id"] == "mumble1" for r in replies), 10, "the reply to mumble1", (proc,)
        )
        asked = [r for r in replies[n:] if r["utterance_id"].startswith("mumble")]  # (not a late greeting's)
        assert [r["utterance_id"] for r in asked] == ["mumble1"] and asked[0]["intent"] == "unintelligible"
        probe.diag_with(max_repeat_prompts="5", parameter_changes="2", silent="1")
        assert proc.poll() is None
    finally:
        probe.destroy_node()


@pytest.mark.ros
@pytest.mark.parametrize(
    "node,args,why",
    [
        ("recorder", ["-p", "bag_version:=7"], "parameter bag_version must be in [8, 9], got 7"),
        ("recorder", ["-p", "depth:=fast"], "parameter depth must be an int, got 'fast'"),
        ("tokenizer", ["-p", "audio_path:=5"], "parameter audio_path must be a string or a list of strings, got 5"),
        (
            "speaker",
            ["-p", "tts_engine:=radio"],
            "parameter tts_engine must be one of ['piper', 'espeak'], got 'radio'",
        ),
        (
            "aligner",
            ["-p", "semantics:=words"],
            "parameter semantics must be one of ['audio', 'text', 'fused'], got 'words'",
        ),
        ("aligner", ["-p", "text_weight:=1.5"], "parameter text_weight must be in [0, 1], got 1.5"),
        ("aligner", ["-p", "topk:=0"], "parameter topk must be in [1, inf], got 0"),
        ("foxglove", ["-p", "port:=70000"], "parameter port must be in [0, 65535], got 70000"),
        (
            "foxglove",
            ["-p", "pose_topic:=/tf"],
            "parameter pose_topic must be one of ['/joint_states', '/robot/joint_cmd'], got '/tf'",
        ),
    ],
)
def test_a_bad_value_at_start_exits_2_with_one_line(node, args, why, tmp_path):
    proc = subprocess.run(
        [str(BIN / node), "--ros-args", "--params-file", str(params_file(node)), *args],
        capture_output=True,
        text=True,
        timeout=120,
        env=os.environ.copy(),
        cwd=tmp_path,
    )
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    err = proc.stderr.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1 and err.endswith(why), err
