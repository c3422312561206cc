"""The live view: robogesture.live_view (transforms, conversions), the layout file, the foxglove node.

Unit tests (no ROS graph): the link transforms composed from what /tf would carry equal MuJoCo's
forward kinematics of the committed model; each conversion's output decodes (with the schema the
SDK advertises) to the ROS message's values; the committed layout is the generated one and names
only channels and joints that exist.

The node test starts the installed ``foxglove`` executable (port 0: any free port, read from its
/diagnostics), publishes /joint_states, /robot/joint_cmd, /gesture/features and /audio/chunk from
this process with real rclpy publishers, connects a Foxglove WebSocket client (test/foxglove_client.py,
standard library only), subscribes, and checks the decoded joint commands, the transforms (composed
into link poses and compared with MuJoCo at the published pose), the URDF, the class, beat, audio
level and diagnostics against what was published; and that the server listens on 127.0.0.1 only.
"""

from __future__ import annotations

import base64
import json
import math
import time

import numpy as np
import pytest

from foxglove_client import FoxgloveClient, make_decoder
from robogesture import foxglove_layout
from robogesture import live_view as lv
from robogesture.robot import RobotConfig

REPO_URDF = "src/robogesture_nodes/robogesture/sim/description/g1_brainco.urdf"
TOL = 1e-6  # m / rad: the same kinematics in double precision


@pytest.fixture(scope="module")
def cfg() -> RobotConfig:
    return RobotConfig.load()


@pytest.fixture(scope="module")
def urdf(repo_root) -> str:
    return (repo_root / REPO_URDF).read_text()


def kinematics(cfg: RobotConfig, urdf: str) -> lv.UrdfKinematics:
    """As the node builds it: the pelvis at robot.yaml's position in ``world``."""
    pos = cfg.description["bodies"][0]["pos"]
    return lv.UrdfKinematics(urdf, root_frame="world", root_xyz=pos, suffix=cfg.ros_joint_suffix)


def compose(transforms) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(parent, child, translation, rotation xyzw) in any order -> child -> pose in the root frame."""
    edges = {child: (parent, np.asarray(t, float), lv.quaternion_to_matrix(q)) for parent, child, t, q in transforms}
    roots = {parent for parent, _, _ in edges.values()} - set(edges)
    assert len(roots) == 1, f"transforms form {len(roots)} trees: {roots}"
    poses = {roots.pop(): (np.zeros(3), np.eye(3))}

    def pose(frame: str):
        if frame not in poses:
            parent, t, R = edges[frame]
            p0, R0 = pose(parent)
            poses[frame] = (p0 + R0 @ t, R0 @ R)
        return poses[frame]

    for child in edges:
        pose(child)
    return poses


def assert_matches_mujoco(cfg: RobotConfig, q_config: np.ndarray, poses: dict) -> None:
    import mujoco

    robot = cfg.mujoco_model()
    m, d = robot.model, mujoco.MjData(robot.model)
    robot.set_q(d, q_config)
    mujoco.mj_kinematics(m, d)
    for b in range(1, m.nbody):
        name = m.body(b).name
        p, R = poses[name]
        assert np.linalg.norm(p - d.xpos[b]) < 1e-5, f"{name}: {p} vs MuJoCo {d.xpos[b]}"
        angle = math.acos(np.clip((np.trace(R.T @ d.xmat[b].reshape(3, 3)) - 1) / 2, -1, 1))
        assert angle < 1e-5, f"{name}: orientation differs by {angle:.2e} rad"


def sdk_decode(msg) -> object:
    """Encode a foxglove SDK message and decode it the way a viewer does, from its advertised schema."""
    schema = type(msg).get_schema()
    channel = {
        "topic": "t",
        "encoding": "protobuf",
        "schemaName": schema.name,
        "schema": base64.b64encode(schema.data).decode(),
    }
    return make_decoder(channel)(msg.encode())


# ---------------------------------------------------------------------------------------------- kinematics
def test_transforms_compose_to_mujoco_forward_kinematics(cfg, urdf):
    """Every link's world pose from the /tf transforms (translation + quaternion) = MuJoCo's, 22 poses."""
    kin = kinematics(cfg, urdf)
    assert kin.root_link == "pelvis" and len(kin.moving) == cfg.dim
    rng = np.random.default_rng(3)
    poses = [np.zeros(cfg.dim), cfg.rest.copy()] + [rng.uniform(cfg.lower, cfg.upper) for _ in range(20)]
    for q in poses:
        assert kin.update(list(cfg.ros_joint_names), list(q)) == []
        tfs = kin.transforms()
        assert (tfs[0].parent, tfs[0].child) == ("world", "pelvis")
        assert tfs[0].translation == pytest.approx((0.0, 0.0, 0.793))
        assert len(tfs) == 1 + len(kin.joints) == len(kin.links)
        composed = compose([(t.parent, t.child, t.translation, t.rotation) for t in tfs])
        assert_matches_mujoco(cfg, q, composed)
        for link, (p, R) in kin.link_poses().items():  # link_poses is the same composition
            assert np.allclose(composed[link][0], p, atol=TOL) and np.allclose(composed[link][1], R, atol=TOL)


def test_joint_names_either_form_unknown_ignored(cfg, urdf):
    kin = kinematics(cfg, urdf)
    assert kin.update(["left_elbow", "right_elbow_joint", "nose_joint"], [0.5, -0.25, 1.0]) == ["nose_joint"]
    assert kin.q["left_elbow_joint"] == 0.5 and kin.q["right_elbow_joint"] == -0.25
    assert kin.update(["left_elbow"], [float("nan")]) == []
    assert kin.q["left_elbow_joint"] == 0.5  # a NaN keeps the last value
    with pytest.raises(ValueError, match="2 positions for 1 joint names"):
        kin.update(["left_elbow"], [0.1, 0.2])
    assert kin.joint_name("left_elbow") == "left_elbow_joint" and kin.joint_name("pelvis") is None


def test_prismatic_and_continuous_joints():
    urdf = """<robot name="r"><link name="a"/><link name="b"/><link name="c"/>
      <joint name="slide" type="prismatic"><parent link="a"/><child link="b"/>
        <origin xyz="1 0 0" rpy="0 0 1.5707963267948966"/><axis xyz="2 0 0"/></joint>
      <joint name="spin" type="continuous"><parent link="b"/><child link="c"/><axis xyz="0 0 1"/></joint></robot>"""
    kin = lv.UrdfKinematics(urdf, root_frame="map")
    kin.update(["slide", "spin"], [0.5, math.pi / 2])
    poses = kin.link_poses()
    assert np.allclose(poses["b"][0], [1.0, 0.5, 0.0])  # the axis turns with the origin's yaw, unit length
    assert np.allclose(poses["c"][1] @ [1, 0, 0], [-1, 0, 0], atol=1e-12)  # yaw 90 + spin 90
    with pytest.raises(ValueError, match="one root link"):
        lv.UrdfKinematics('<robot name="r"><link name="a"/><link name="b"/></robot>')
    with pytest.raises(ValueError, match="not supported"):
        lv.UrdfKinematics(
            '<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="floating">'
            '<parent link="a"/><child link="b"/></joint></robot>'
        )


def test_quaternions_round_trip_on_every_branch():
    rng = np.random.default_rng(0)
    angles = [0.0, 1e-9, 1.0, math.pi - 1e-6, math.pi]
    axes = [np.eye(3)[i] for i in range(3)] + [v / np.linalg.norm(v) for v in rng.normal(size=(30, 3))]
    for axis in axes:
        for angle in angles + list(rng.uniform(-math.pi, math.pi, 3)):
            R = lv.axis_angle_matrix(axis, angle)
            q = lv.matrix_to_quaternion(R)
            assert q[3] >= 0 and math.isclose(sum(c * c for c in q), 1.0, rel_tol=1e-12)
            assert np.allclose(lv.quaternion_to_matrix(q), R, atol=1e-9)
    assert np.allclose(
        lv.rpy_to_matrix([0.3, -0.2, 1.1]),
        lv.axis_angle_matrix(np.eye(3)[2], 1.1)
        @ lv.axis_angle_matrix(np.eye(3)[1], -0.2)
        @ lv.axis_angle_matrix(np.eye(3)[0], 0.3),
    )


# ---------------------------------------------------------------------------------------------- conversions
def test_frame_transforms_decode_to_the_transforms(cfg, urdf):
    kin = kinematics(cfg, urdf)
    kin.update(["left_elbow"], [0.7])
    decoded = sdk_decode(lv.frame_transforms(kin.transforms(), 12 * 10**9 + 345))
    assert len(decoded.transforms) == len(kin.transforms())
    for t, d in zip(kin.transforms(), decoded.transforms):
        assert (d.parent_frame_id, d.child_frame_id) == (t.parent, t.child)
        assert (d.timestamp.seconds, d.timestamp.nanos) == (12, 345)
        assert (d.translation.x, d.translation.y, d.translation.z) == t.translation
        assert (d.rotation.x, d.rotation.y, d.rotation.z, d.rotation.w) == t.rotation


def test_joint_state_to_foxglove_joint_states():
    from sensor_msgs.msg import JointState

    msg = JointState(name=["a", "b"], position=[0.25, -1.5], velocity=[1.0, float("nan")])
    msg.header.stamp.sec, msg.header.stamp.nanosec = 7, 9
    d = sdk_decode(lv.joint_states(msg, rename=lambda n: n + "_joint"))
    assert [(j.name, j.position) for j in d.joints] == [("a_joint", 0.25), ("b_joint", -1.5)]
    assert d.joints[0].velocity == 1.0 and not d.joints[1].HasField("velocity")  # NaN left out
    assert (d.timestamp.seconds, d.timestamp.nanos) == (7, 9)
    with pytest.raises(ValueError, match="velocity: 1 values for 2 names"):
        lv.joint_states(JointState(name=["a", "b"], position=[0.0, 0.0], velocity=[1.0]))


def test_features_to_class_and_beat_frames():
    from robogesture_msgs.msg import AlignerFeatures

    msg = AlignerFeatures(
        chunk_seq=3,
        utterance_id="u1",
        frames=30,
        semantic_class=7,
        semantic_label="wave",
        semantic_confidence=0.625,
        topk_ids=[7, 0],
        topk_probs=[0.625, 0.25],
    )
    msg.header.stamp.sec, msg.header.stamp.nanosec = 100, 0
    beat = np.stack([np.linspace(0, 1, 30), np.linspace(1, 0, 30)], axis=1).astype(np.float32)
    msg.beat = beat.ravel().tolist()
    c = lv.gesture_class(msg)
    assert (c["class_id"], c["label"], c["confidence"], c["chunk_seq"]) == (7, "wave", 0.625, 3)
    assert c["topk"] == [{"id": 7, "probability": 0.625}, {"id": 0, "probability": 0.25}]
    frames = lv.beat_frames(msg, fps=30.0)
    assert [f["frame"] for f in frames] == list(range(30))
    ns = [f["header"]["stamp"]["sec"] * 10**9 + f["header"]["stamp"]["nsec"] for f in frames]
    assert ns == [100 * 10**9 + round(k * 1e9 / 30) for k in range(30)]
    assert [f["onset"] for f in frames] == [float(v) for v in beat[:, 1]]
    assert [f["speed"] for f in frames] == [float(v) for v in beat[:, 0]]
    json.dumps(c), json.dumps(frames)  # JSON-ready
    msg.beat = [0.0] * 10
    with pytest.raises(ValueError, match="10 values for 30 frames"):
        lv.beat_frames(msg, 30.0)


def test_audio_chunk_to_raw_audio_and_level():
    from robogesture_msgs.msg import AudioChunk

    samples = np.array([0.0, 0.5, -0.5, 1.0, -1.0, 2.0], np.float32)
    msg = AudioChunk(seq=4, utterance_id="u", sample_rate=16000, samples=samples.tolist(), end_of_utterance=True)
    d = sdk_decode(lv.raw_audio(msg))
    assert (d.format, d.sample_rate, d.number_of_channels) == ("pcm-s16", 16000, 1)
    assert np.frombuffer(d.data, "<i2").tolist() == [0, 16384, -16384, 32767, -32767, 32767]  # clipped
    level = lv.audio_level(msg)
    assert level["peak"] == 2.0 and level["rms"] == pytest.approx(math.sqrt(np.mean(samples.astype(float) ** 2)))
    assert (level["seq"], level["samples"], level["end_of_utterance"]) == (4, 6, True)


def test_diagnostics_to_json_with_integer_levels():
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    st = DiagnosticStatus(
        level=DiagnosticStatus.ERROR,
        name="aligner",
        message="bad",
        hardware_id="h",
        values=[KeyValue(key="k", value="v")],
    )
    out = lv.diagnostic_array(DiagnosticArray(status=[st]))
    assert out["status"] == [
        {"level": 2, "name": "aligner", "message": "bad", "hardware_id": "h", "values": [{"key": "k", "value": "v"}]}
    ]
    json.dumps(out)


# ---------------------------------------------------------------------------------------------- layout
def _tree_ids(node) -> list[str]:
    return [node] if isinstance(node, str) else _tree_ids(node["first"]) + _tree_ids(node["second"])


def test_layout_file_is_the_generated_one_and_names_what_exists(cfg, urdf):
    assert foxglove_layout.layout_path().read_text() == foxglove_layout.layout_text(cfg), (
        "config/foxglove_layout.json is stale: python -m robogesture.foxglove_layout --write"
    )
    layout = json.loads(foxglove_layout.layout_path().read_text())
    panels = layout["configById"]
    shown = _tree_ids(layout["layout"])
    for pid in list(shown):
        shown += [t["layout"] for t in panels[pid].get("tabs", [])]
    assert sorted(shown) == sorted(panels), "every panel is placed once, and only those"
    assert {p.split("!")[0] for p in panels} >= {"3D", "Plot", "DiagnosticSummary", "StateTransitions"}
    urdf_layer = panels["3D!robot"]["layers"]["urdf"]
    assert (urdf_layer["layerId"], urdf_layer["sourceType"], urdf_layer["topic"]) == (
        "foxglove.Urdf",
        "topic",
        lv.ROBOT_DESCRIPTION,
    )
    moving = set(kinematics(cfg, urdf).moving)
    plotted = set()
    for pid, config in panels.items():
        for series in config.get("paths", []):
            topic = series["value"].split(".")[0]
            assert topic in lv.CHANNELS, f"{pid} plots {series['value']}: no such channel"
            if topic == lv.JOINT_CMD:
                plotted.add(series["value"].split('name=="')[1].split('"')[0])
    assert plotted <= moving and len(plotted) == 17 + 12  # arms and waist, the hands' proximal joints
    assert panels["DiagnosticSummary!graph"]["topicToRender"] == lv.DIAGNOSTICS


# ---------------------------------------------------------------------------------------------- the node
@pytest.mark.ros
def test_foxglove_node_serves_what_the_graph_publishes(launch_node, repo_root, cfg, urdf, tmp_path):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from robogesture_msgs.msg import AlignerFeatures, AudioChunk
    from robogesture_nodes.common import diagnostic_values, pub_qos, sub_qos, to_stamp

    proc = launch_node("robogesture_nodes", "foxglove", "-p", "port:=0", params=repo_root / "config/foxglove.yaml")
    rng = np.random.default_rng(7)
    q_meas, q_cmd = rng.uniform(cfg.lower, cfg.upper), rng.uniform(cfg.lower, cfg.upper)
    rclpy.init()
    node = Node("foxglove_probe")
    client = None
    try:
        pubs = {
            "state": node.create_publisher(JointState, "/joint_states", pub_qos("/joint_states")),
            "cmd": node.create_publisher(JointState, "/robot/joint_cmd", pub_qos("/robot/joint_cmd")),
            "features": node.create_publisher(AlignerFeatures, "/gesture/features", pub_qos("/gesture/features")),
            "audio": node.create_publisher(AudioChunk, "/audio/chunk", pub_qos("/audio/chunk")),
        }
        status: dict[str, str] = {}

        def on_diag(msg):
            for st in msg.status:
                if st.name == "foxglove":
                    status.update(diagnostic_values(st))

        node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, sub_qos("/diagnostics"))
        deadline = time.monotonic() + 60
        while "port" not in status:
            assert proc.poll() is None, f"foxglove exited ({proc.returncode}); see {tmp_path}/foxglove.log"
            assert time.monotonic() < deadline, "the foxglove node did not come up (no /diagnostics with its port)"
            rclpy.spin_once(node, timeout_sec=0.05)
        port = int(status["port"])
        assert port > 0 and status["url"] == f"ws://127.0.0.1:{port}"
        assert listening_addresses(port) == {"127.0.0.1"}, "the server must listen on localhost only"

        client = FoxgloveClient("127.0.0.1", port)
        topics = [
            lv.TF,
            lv.JOINT_CMD,
            lv.JOINT_STATES,
            lv.ROBOT_DESCRIPTION,
            lv.GESTURE_CLASS,
            lv.BEAT,
            lv.AUDIO_LEVEL,
            lv.AUDIO,
            lv.DIAGNOSTICS,
        ]
        client.wait_channels(topics, 20)
        assert client.subprotocol in ("foxglove.sdk.v1", "foxglove.websocket.v1")
        # read-only: no clientPublish, parameters, services or connectionGraph; assets: the URDF and nothing else
        assert client.server_info["capabilities"] == ["assets"]
        status_ok, _, data = client.fetch_asset("package://robogesture_nodes/description/g1_brainco.urdf", 10)
        assert (status_ok, data.decode()) == (0, urdf)
        for uri in ("file:///etc/passwd", "package://robogesture_nodes/../../../etc/passwd", "/etc/hostname"):
            status_err, error, data = client.fetch_asset(uri, 10)
            assert status_err == 1 and data == b"", f"{uri} was served"
        assert client.channels[lv.TF]["schemaName"] == "foxglove.FrameTransforms"
        assert client.channels[lv.JOINT_CMD]["schemaName"] == "foxglove.JointStates"
        assert status["ros_inputs"] == "", "no viewer, no ROS subscriptions but /robot_description"
        client.subscribe(*topics)
        deadline = time.monotonic() + 20  # the node subscribes to the ROS inputs of the channels viewed
        while not all(p.get_subscription_count() for p in pubs.values()):
            assert time.monotonic() < deadline, "the node did not subscribe to the inputs of the viewed channels"
            rclpy.spin_once(node, timeout_sec=0.05)
            client.poll(0.01)

        meas = JointState(name=list(cfg.ros_joint_names), position=q_meas.tolist())
        meas.header.stamp = to_stamp(1000.5)
        cmd = JointState(name=list(cfg.joint_names), position=q_cmd.tolist())  # config names: renamed
        cmd.header.stamp = to_stamp(2000.25)
        feats = AlignerFeatures(
            chunk_seq=2,
            utterance_id="utt",
            frames=30,
            semantic_class=5,
            semantic_label="point",
            semantic_confidence=0.75,
            topk_ids=[5, 1],
            topk_probs=[0.75, 0.125],
            beat=rng.uniform(0, 1, 60).astype(np.float32).tolist(),
        )
        feats.header.stamp = to_stamp(3000.0)
        audio = AudioChunk(
            seq=0,
            utterance_id="utt",
            sample_rate=16000,
            samples=(0.5 * np.sin(np.arange(320) / 5)).astype(np.float32).tolist(),
        )
        audio.header.stamp = to_stamp(3000.0)

        def tf_at_pose() -> bool:
            return any(
                m.decoded.transforms and m.decoded.transforms[0].timestamp.seconds == 1000
                for m in client.messages.get(lv.TF, [])
            )

        def whole_beat_chunk() -> bool:  # the subscription may have begun within a chunk's frames
            frames = [m.decoded["frame"] for m in client.messages.get(lv.BEAT, [])]
            return 0 in frames and len(frames) - frames.index(0) >= 30

        done = {
            lv.JOINT_CMD,
            lv.JOINT_STATES,
            lv.ROBOT_DESCRIPTION,
            lv.GESTURE_CLASS,
            lv.BEAT,
            lv.AUDIO_LEVEL,
            lv.AUDIO,
            lv.DIAGNOSTICS,
        }
        deadline = time.monotonic() + 30
        while not (done <= set(client.messages) and tf_at_pose() and whole_beat_chunk()):
            assert proc.poll() is None, f"foxglove exited ({proc.returncode})"
            assert time.monotonic() < deadline, (
                f"no messages on {sorted(done - set(client.messages))} "
                f"(tf at the pose: {tf_at_pose()}); node status {status}"
            )
            pubs["state"].publish(meas)
            pubs["cmd"].publish(cmd)
            pubs["features"].publish(feats)
            pubs["audio"].publish(audio)
            rclpy.spin_once(node, timeout_sec=0.02)
            client.poll(0.05)

        # joint commands: the published positions, URDF names, the published stamp
        js = client.messages[lv.JOINT_CMD][-1].decoded
        assert [j.name for j in js.joints] == list(cfg.ros_joint_names)
        assert [j.position for j in js.joints] == q_cmd.tolist()
        assert (js.timestamp.seconds, js.timestamp.nanos) == (2000, 250_000_000)
        measured = client.messages[lv.JOINT_STATES][-1].decoded
        assert [j.position for j in measured.joints] == q_meas.tolist()

        # transforms: stamped with the measured pose, composing to MuJoCo's forward kinematics at it
        tf = next(
            m.decoded for m in reversed(client.messages[lv.TF]) if m.decoded.transforms[0].timestamp.seconds == 1000
        )
        edges = [
            (
                t.parent_frame_id,
                t.child_frame_id,
                (t.translation.x, t.translation.y, t.translation.z),
                (t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w),
            )
            for t in tf.transforms
        ]
        assert len(edges) == 44 and edges[0][:2] == ("world", "pelvis")
        assert_matches_mujoco(cfg, q_meas, compose(edges))
        expected = kinematics(cfg, urdf)
        expected.update(list(cfg.ros_joint_names), q_meas.tolist())
        for (parent, child, t, q), e in zip(edges, expected.transforms()):
            assert (parent, child) == (e.parent, e.child)
            assert np.allclose(t, e.translation, atol=TOL) and np.allclose(q, e.rotation, atol=TOL)

        # the URDF, the class, the beat, the audio, the diagnostics
        assert client.messages[lv.ROBOT_DESCRIPTION][0].decoded == {"data": urdf}
        c = client.messages[lv.GESTURE_CLASS][-1].decoded
        assert (c["class_id"], c["label"], c["confidence"], c["chunk_seq"]) == (5, "point", 0.75, 2)
        beat = [m.decoded for m in client.messages[lv.BEAT]]
        first = [b["frame"] for b in beat].index(0)
        beat = beat[first : first + 30]
        assert [b["frame"] for b in beat] == list(range(30))
        assert [b["onset"] for b in beat] == pytest.approx(list(feats.beat[1::2]))
        assert beat[3]["header"]["stamp"] == {"sec": 3000, "nsec": 100_000_000}
        level = client.messages[lv.AUDIO_LEVEL][-1].decoded
        assert level["rms"] == pytest.approx(float(np.sqrt(np.mean(np.square(np.asarray(audio.samples, float))))))
        assert np.frombuffer(client.messages[lv.AUDIO][-1].decoded.data, "<i2").size == 320
        diag = [s for m in client.messages[lv.DIAGNOSTICS] for s in m.decoded["status"]]
        assert any(s["name"] == "foxglove" and s["level"] == 0 for s in diag)

        # the viewer leaves: the node drops its ROS subscriptions again
        client.close()
        client = None
        deadline = time.monotonic() + 20
        while any(p.get_subscription_count() for p in pubs.values()):
            assert time.monotonic() < deadline, "the node kept its ROS subscriptions after the viewer left"
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        if client is not None:
            client.close()
        node.destroy_node()
        rclpy.try_shutdown()


def listening_addresses(port: int) -> set[str]:
    """IPv4/IPv6 addresses with a socket in LISTEN state on ``port`` (from /proc/net/tcp, tcp6)."""
    found = set()
    for path, width in (("/proc/net/tcp", 8), ("/proc/net/tcp6", 32)):
        try:
            lines = open(path).read().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            local, state = line.split()[1], line.split()[3]
            addr, _, p = local.partition(":")
            if state == "0A" and int(p, 16) == port:
                if width == 8:
                    found.add(".".join(str(b) for b in reversed(bytes.fromhex(addr))))
                else:
                    found.add(addr)
    return found


# ---------------------------------------------------------------------------------------------- graph.sh up --foxglove
def test_graph_profiles_with_adds_a_node_to_the_first_wave():
    from robogesture.graph_profiles import load_profile, main

    plain, _ = load_profile("sim")
    specs, _ = load_profile("sim", extra=("foxglove",))
    assert [s.name for s in specs if s.name != "foxglove"] == [s.name for s in plain]  # the rest unchanged
    waves = {s.name: s.wave for s in specs}
    assert waves["foxglove"] == 0 and waves["tokenizer"] == 1
    assert [s.wave for s in specs] == sorted(s.wave for s in specs)  # graph.sh starts waves in list order
    assert [s.name for s in load_profile("bridge", extra=("sim",))[0]] == ["sim", "g1_bridge"]  # already there
    assert main(["sim", "--with"]) == 2


@pytest.mark.ros
@pytest.mark.slow
def test_graph_up_foxglove_serves_the_sims_robot(repo_root, urdf, tmp_path):
    """`graph.sh up --profile bridge --foxglove`: the node runs under the supervisor, /tf follows the sim."""
    import os
    import re
    import subprocess

    run = tmp_path / "graph"

    def graph(*args):
        return subprocess.run(
            ["bash", str(repo_root / "scripts/graph.sh"), *args],
            capture_output=True,
            text=True,
            timeout=180,
            env=os.environ.copy(),
        )

    up = graph("up", "--profile", "bridge", "--foxglove", "--run-dir", str(run), "--set", "foxglove:port:=0")
    assert up.returncode == 0, up.stderr
    client = None
    try:
        assert {p.stem for p in run.glob("*.pid")} >= {"sim", "g1_bridge", "foxglove", "supervisor"}
        port = int(re.search(r"ws://127\.0\.0\.1:(\d+)", (run / "logs/foxglove.log").read_text()).group(1))
        client = FoxgloveClient("127.0.0.1", port)
        client.wait_channels([lv.TF, lv.ROBOT_DESCRIPTION, lv.JOINT_STATES], 20)
        client.subscribe(lv.TF, lv.ROBOT_DESCRIPTION, lv.JOINT_STATES)
        deadline = time.monotonic() + 30
        while len(client.messages.get(lv.TF, [])) < 20 or lv.JOINT_STATES not in client.messages:
            assert time.monotonic() < deadline, f"{len(client.messages.get(lv.TF, []))} /tf messages in 30 s"
            client.poll(0.2)
        assert client.messages[lv.ROBOT_DESCRIPTION][0].decoded == {"data": urdf}
        tfs = [m.decoded for m in client.messages[lv.TF]]
        stamps = [t.transforms[0].timestamp.seconds + t.transforms[0].timestamp.nanos * 1e-9 for t in tfs]
        assert all(len(t.transforms) == 44 for t in tfs) and stamps == sorted(stamps) and stamps[-1] > stamps[0]
        names = {j.name for j in client.messages[lv.JOINT_STATES][-1].decoded.joints}
        assert names == set(RobotConfig.load().ros_joint_names)  # the sim's measured pose, URDF names
        assert (run / "foxglove.restarts").read_text().strip() == "0"
        assert (run / "foxglove.state").read_text().strip() == "running"
    finally:
        if client is not None:
            client.close()
        down = graph("down", "--run-dir", str(run))
    assert down.returncode == 0
