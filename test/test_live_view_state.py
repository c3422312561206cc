"""The foxglove node's bookkeeping (robogesture.live_view_state), ROS-free, the /tf throttle on a simulated clock.

Which ROS inputs feed which Foxglove channels and which are needed for the channels a viewer
reads, the robot model across /robot_description changes, when /tf goes out, the counters and the
/diagnostics status, and the foxglove-sdk channels served by a real SDK server on localhost, read
with the test's own WebSocket client. The installed node is tested in test_foxglove.py.
"""

from __future__ import annotations

import json
import time

import foxglove
import pytest

from foxglove_client import FoxgloveClient
from robogesture import live_view as lv
from robogesture import live_view_state as lvs
from robogesture.node_params import POSE_TOPICS, FoxgloveParams
from robogesture.node_status import OK, WARN
from robogesture.robot import RobotConfig

REPO_URDF = "src/robogesture_nodes/robogesture/sim/description/g1_brainco.urdf"
TF_RATE = 30.0


@pytest.fixture(scope="module")
def cfg() -> RobotConfig:
    return RobotConfig.load()


@pytest.fixture(scope="module")
def urdf(repo_root) -> str:
    return (repo_root / REPO_URDF).read_text()


def test_inputs_feed_the_channels_live_view_names(cfg):
    assert lvs.POSE_TOPICS == POSE_TOPICS and FoxgloveParams().pose_topic == lv.JOINT_STATES
    feeds = lvs.input_feeds(lv.JOINT_STATES)
    assert feeds[lv.JOINT_STATES] == (lv.JOINT_STATES, lv.TF) and feeds[lv.JOINT_CMD] == (lv.JOINT_CMD,)
    # every channel but /robot_description (always read) has one input: the source live_view names
    fed = {c: topic for topic, channels in feeds.items() for c in channels}
    assert sorted(fed) == sorted(set(lv.CHANNELS) - {lv.ROBOT_DESCRIPTION})
    assert all(fed[c] == lv.CHANNELS[c][1] for c in fed)
    commanded = lvs.input_feeds(lv.JOINT_CMD)  # the 3D view follows the commanded pose
    assert commanded[lv.JOINT_CMD] == (lv.JOINT_CMD, lv.TF) and commanded[lv.JOINT_STATES] == (lv.JOINT_STATES,)
    with pytest.raises(ValueError, match="pose_topic must be one of"):
        lvs.input_feeds("/tf")


def test_only_the_inputs_of_viewed_channels_are_wanted():
    feeds = lvs.input_feeds(lv.JOINT_STATES)
    assert lvs.wanted_inputs(feeds, lambda c: False) == set()  # no viewer: no ROS subscriptions
    assert lvs.wanted_inputs(feeds, lambda c: c == lv.TF) == {lv.JOINT_STATES}
    assert lvs.wanted_inputs(feeds, lambda c: c == lv.AUDIO_LEVEL) == {lv.AUDIO}
    assert lvs.wanted_inputs(feeds, lambda c: c in (lv.BEAT, lv.DIAGNOSTICS)) == {lvs.FEATURES, lv.DIAGNOSTICS}
    assert lvs.wanted_inputs(feeds, lambda c: True) == set(feeds)


def test_root_placement_is_the_mjcf_pelvis(cfg):
    assert lvs.xyzw((1, 0, 0, 0)) == (0.0, 0.0, 0.0, 1.0) and lvs.xyzw((0.5, 0.1, 0.2, 0.3)) == (0.1, 0.2, 0.3, 0.5)
    place = lvs.root_placement(cfg.description["bodies"][0], "world", cfg.ros_joint_suffix)
    assert place["root_frame"] == "world" and place["suffix"] == cfg.ros_joint_suffix
    assert tuple(place["root_xyz"]) == pytest.approx((0.0, 0.0, 0.793))
    assert lvs.root_placement({}, "map", "")["root_rotation"] == (0.0, 0.0, 0.0, 1.0)


def test_robot_model_keeps_the_pose_across_a_new_urdf_and_refuses_a_broken_one(cfg, urdf):
    place = lvs.root_placement(cfg.description["bodies"][0], "world", cfg.ros_joint_suffix)
    model = lvs.RobotModel(urdf, "/share/g1_brainco.urdf", place)
    assert model.urdf_bytes == urdf.encode() and json.loads(model.description) == {"data": urdf}
    elbow = "left_elbow"
    assert model.urdf_name(elbow) == elbow + cfg.ros_joint_suffix and model.urdf_name("nope") == "nope"
    model.kin.update([elbow], [0.7])
    assert model.replace(urdf, lv.ROBOT_DESCRIPTION) is False and model.source == "/share/g1_brainco.urdf"
    kin = model.kin
    for broken, error in (("<robot><joint", SyntaxError), ("<model/>", ValueError)):
        with pytest.raises(error):
            model.replace(broken, lv.ROBOT_DESCRIPTION)
        assert model.kin is kin and model.urdf_bytes == urdf.encode()  # unchanged
    other = urdf.replace("<robot ", "<!-- from the sim -->\n<robot ", 1)
    assert model.replace(other, lv.ROBOT_DESCRIPTION) is True
    assert model.source == lv.ROBOT_DESCRIPTION and model.urdf_bytes == other.encode() and model.kin is not kin
    assert model.kin.q[elbow + cfg.ros_joint_suffix] == 0.7  # the angles carried over


def test_tf_goes_out_when_the_pose_is_new_and_at_least_once_a_second():
    throttle = lvs.TfThrottle()
    sent: list[tuple[float, object]] = []
    now, pose = 100.0, 0

    def tick(viewed: bool = True) -> None:
        due, p = throttle.take(now, viewed)
        if due:
            sent.append((now, p))

    for _ in range(int(TF_RATE)):  # a viewer, no pose yet: the model at its angles, once a second
        now += 1 / TF_RATE
        tick()
    assert [p for _, p in sent] == [None]
    for k in range(int(3 * TF_RATE)):  # no viewer of /tf: nothing, however new the pose
        now += 1 / TF_RATE
        if k % 3 == 0:
            pose += 1
            throttle.update(pose)
        tick(viewed=False)
    assert len(sent) == 1
    sent.clear()
    for k in range(int(2 * TF_RATE)):  # the pose at 10 Hz: /tf on the tick after each, not 30 Hz
        now += 1 / TF_RATE
        if k % 3 == 0:
            pose += 1
            throttle.update(pose)
        tick()
    assert len(sent) == 20 and [p for _, p in sent] == list(range(pose - 19, pose + 1))
    sent.clear()
    for _ in range(int(3.5 * TF_RATE)):  # the robot still: the last pose again once a second
        now += 1 / TF_RATE
        tick()
    assert [p for _, p in sent] == [pose] * 3
    assert all(b - a == pytest.approx(1.0, abs=1 / TF_RATE + 1e-9) for (a, _), (b, _) in zip(sent, sent[1:]))


def test_channel_stats_and_the_status():
    stats = lvs.ChannelStats(lv.CHANNELS)
    level, message, values = stats.status("ws://127.0.0.1:8765", 8765, lv.JOINT_STATES, "/share/x.urdf", {})
    assert (level, message) == (OK, "serving ws://127.0.0.1:8765, 0 subscription(s)")
    assert list(values)[:8] == [
        "url",
        "port",
        "pose_topic",
        "urdf",
        "subscriptions",
        "ros_inputs",
        "unknown_joints",
        "last_error",
    ]
    assert values["sent_tf"] == 0 and values["sent_gesture_beat"] == 0 and len(values) == 8 + len(lv.CHANNELS)
    stats.sent[lv.TF] += 3
    stats.subscriptions = 2
    stats.unknown_joints.update({"b", "a"})
    assert (
        stats.error(lv.BEAT, "beat has 3 values for 2 frames x 2")
        == "/gesture/beat: beat has 3 values for 2 frames x 2"
    )
    stats.error(lv.BEAT, "again")
    level, message, values = stats.status("u", 1, lv.JOINT_CMD, lv.ROBOT_DESCRIPTION, {lv.TF: 0, lv.AUDIO: 0})
    assert (level, message) == (WARN, "2 message(s) not converted (/gesture/beat: again)")
    assert values["ros_inputs"] == "/audio/chunk,/tf" and values["unknown_joints"] == "a,b"
    assert values["sent_tf"] == 3 and values["errors_gesture_beat"] == 2 and values["subscriptions"] == 2


def test_live_channels_count_convert_and_reach_a_viewer():
    live = lvs.LiveChannels()
    assert set(live.channels) == set(lv.CHANNELS) and not any(live.wanted(c) for c in lv.CHANNELS)
    assert live.convert(lv.BEAT, lambda: [{"frame": 0}, {"frame": 1}]) is None  # a list: each element
    assert live.stats.sent[lv.BEAT] == 2

    def broken():
        raise ValueError("beat has 3 values for 2 frames x 2")

    assert live.convert(lv.BEAT, broken) == "beat has 3 values for 2 frames x 2" and live.stats.sent[lv.BEAT] == 2
    server = foxglove.start_server(name="live-view-state-test", host="127.0.0.1", port=0, capabilities=[])
    client = FoxgloveClient("127.0.0.1", server.port)
    try:
        client.wait_channels([lv.AUDIO_LEVEL], 20)
        client.subscribe(lv.AUDIO_LEVEL)
        deadline = time.monotonic() + 20
        while not live.wanted(lv.AUDIO_LEVEL):
            assert time.monotonic() < deadline, "the subscription did not reach the channel"
            client.poll(0.05)
        assert not live.wanted(lv.TF)  # only the channel subscribed
        level = {"header": {"stamp": {"sec": 1, "nsec": 0}, "frame_id": ""}, "rms": 0.25, "peak": 0.5}
        assert live.convert(lv.AUDIO_LEVEL, lambda: level) is None
        deadline = time.monotonic() + 20
        while lv.AUDIO_LEVEL not in client.messages:
            assert time.monotonic() < deadline, "the viewer got nothing"
            client.poll(0.05)
        assert client.messages[lv.AUDIO_LEVEL][0].decoded == level  # JSON, as the viewer decodes it
    finally:
        client.close()
        server.stop()
