"""The foxglove node's bookkeeping (ROS-free): the inputs viewers need, the robot model, when /tf goes out, counters.

robogesture_nodes/foxglove_node.py serves the channels of :mod:`robogesture.live_view` (which
converts the messages) over foxglove-sdk's WebSocket server; what it decides besides the
conversions is here, tested on a simulated clock (test/test_live_view_state.py):

- **Inputs** (:func:`input_feeds`): each ROS topic the node reads and the Foxglove channels it
  feeds; the pose topic (``pose_topic``) feeds /tf too. The node subscribes to a ROS topic only
  while a viewer subscribes to one of its channels (:func:`wanted_inputs`, checked 4 times a
  second): with no viewer it costs next to nothing. /robot_description is always read.
- **The robot** (:class:`RobotModel`): the URDF the 3D view shows, first the committed file, then
  what /robot_description carries (a broken one is refused and the old one kept), with the joint
  angles kept across a change; the root link placed as the MJCF places the pelvis (:func:`root_placement`).
- **/tf** (:class:`TfThrottle`): on the node's ``tf_rate`` timer, only when the pose is new, but at
  least every :data:`IDLE_TF_PERIOD` s, so a viewer that joins a still robot sees it.
- **Counters** (:class:`ChannelStats`): messages sent and not converted per channel, names in the
  pose that the URDF lacks, the Foxglove subscriptions; the node's /diagnostics status
  (docs/GRAPH.md "Live view (Foxglove)").
- **Channels** (:class:`LiveChannels`): the foxglove-sdk channels of ``live_view.CHANNELS``, which
  log a conversion's result (JSON for the dicts) and count it, or say why it did not convert.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Mapping, Sequence

from robogesture import live_view as lv
from robogesture.node_status import OK, WARN

FEATURES = "/gesture/features"
POSE_TOPICS = (lv.JOINT_STATES, lv.JOINT_CMD)
IDLE_TF_PERIOD = 1.0  # s: /tf goes out at least this often, so a viewer that joins a still robot sees it


# ---------------------------------------------------------------------------------------------- inputs
def input_feeds(pose_topic: str) -> dict[str, tuple[str, ...]]:
    """ROS topic -> the Foxglove channels it feeds; ``pose_topic`` (a JointState topic) feeds /tf too."""
    if pose_topic not in POSE_TOPICS:
        raise ValueError(f"pose_topic must be one of {list(POSE_TOPICS)}, got {pose_topic!r}")
    feeds = {
        lv.JOINT_STATES: (lv.JOINT_STATES,),
        lv.JOINT_CMD: (lv.JOINT_CMD,),
        lv.AUDIO: (lv.AUDIO, lv.AUDIO_LEVEL),
        FEATURES: (lv.GESTURE_CLASS, lv.BEAT),
        lv.DIAGNOSTICS: (lv.DIAGNOSTICS,),
    }
    feeds[pose_topic] += (lv.TF,)
    return feeds


def wanted_inputs(feeds: Mapping[str, Sequence[str]], viewed: Callable[[str], bool]) -> set[str]:
    """The ROS topics to subscribe to: those feeding a channel that ``viewed(channel)`` says a viewer reads."""
    return {topic for topic, channels in feeds.items() if any(viewed(c) for c in channels)}


# ---------------------------------------------------------------------------------------------- the robot
def xyzw(wxyz: Sequence[float]) -> tuple[float, float, float, float]:
    """An MJCF quaternion (w, x, y, z) as (x, y, z, w)."""
    w, x, y, z = (float(v) for v in wxyz)
    return (x, y, z, w)


def root_placement(root_body: Mapping, root_frame: str, suffix: str) -> dict[str, object]:
    """:class:`~robogesture.live_view.UrdfKinematics` keywords placing the root link in ``root_frame``
    as the MJCF's first body (robot.yaml's description ``bodies[0]``, the pelvis) is placed in the world;
    ``suffix``: robot.yaml's ``ros_joint_suffix`` (config names are the URDF's without it)."""
    return {
        "root_frame": root_frame,
        "root_xyz": root_body.get("pos", (0, 0, 0)),
        "root_rotation": xyzw(root_body.get("quat", (1, 0, 0, 0))),
        "suffix": suffix,
    }


class RobotModel:
    """The URDF the view shows: its kinematics, the /robot_description message and the asset bytes."""

    def __init__(self, urdf: str, source: str, placement: Mapping[str, object]) -> None:
        self.placement = dict(placement)
        self.source = source  # where the URDF came from (/diagnostics ``urdf``)
        self._set(urdf)

    def _set(self, text: str) -> None:
        self.kin = lv.UrdfKinematics(text, **self.placement)  # raises on a broken URDF, changing nothing
        self.description = json.dumps(lv.robot_description(text)).encode()
        self.urdf_bytes = text.encode()

    def replace(self, text: str, source: str) -> bool:
        """Show the URDF ``text`` from ``source``; False when it is the one shown already.

        The joint angles carry over. A broken URDF raises ValueError (or SyntaxError: ET.ParseError)
        and the model stays as it was.
        """
        if text.encode() == self.urdf_bytes:
            return False
        q = dict(self.kin.q)
        self._set(text)
        self.kin.update(list(q), list(q.values()))
        self.source = source
        return True

    def urdf_name(self, name: str) -> str:
        """A joint's URDF name given either name (unknown names as they are)."""
        return self.kin.joint_name(name) or name


# ---------------------------------------------------------------------------------------------- /tf
class TfThrottle:
    """The latest pose message and when /tf goes out with it (``now``: monotonic seconds)."""

    def __init__(self, idle_period: float = IDLE_TF_PERIOD) -> None:
        self.idle_period = idle_period
        self.pose: object | None = None
        self.new = False
        self.last = -math.inf

    def update(self, pose: object) -> None:
        """A new message of the pose topic."""
        self.pose, self.new = pose, True

    def take(self, now: float, viewed: bool) -> tuple[bool, object | None]:
        """(whether /tf goes out at ``now``, the pose for it: None before the first, then the model's
        current angles). Only while a viewer reads /tf; when the pose is new or ``idle_period`` passed."""
        if not viewed or (not self.new and now - self.last < self.idle_period):
            return False, None
        self.new, self.last = False, now
        return True, self.pose


# ---------------------------------------------------------------------------------------------- counters
class ChannelStats:
    """Per-channel counters and the node's /diagnostics status."""

    def __init__(self, channels: Iterable[str]) -> None:
        self.sent: dict[str, int] = dict.fromkeys(channels, 0)
        self.errors: dict[str, int] = {}
        self.last_error = ""
        self.unknown_joints: set[str] = set()
        self.subscriptions = 0  # Foxglove channel subscriptions of all clients

    def error(self, topic: str, text: str) -> str:
        """A message for ``topic`` that did not convert; returns the line to log."""
        self.errors[topic] = self.errors.get(topic, 0) + 1
        self.last_error = f"{topic}: {text}"
        return self.last_error

    def status(self, url: str, port: int, pose_topic: str, urdf: str, ros_inputs: Iterable[str]):
        """(level, message, values): WARN once a message did not convert."""
        values: dict[str, object] = {
            "url": url,
            "port": port,
            "pose_topic": pose_topic,
            "urdf": urdf,
            "subscriptions": self.subscriptions,
            "ros_inputs": ",".join(sorted(ros_inputs)),
            "unknown_joints": ",".join(sorted(self.unknown_joints)),
            "last_error": self.last_error,
            **{f"sent{t.replace('/', '_')}": n for t, n in self.sent.items()},
            **{f"errors{t.replace('/', '_')}": n for t, n in self.errors.items()},
        }
        if self.errors:
            return WARN, f"{sum(self.errors.values())} message(s) not converted ({self.last_error})", values
        return OK, f"serving {url}, {self.subscriptions} subscription(s)", values


# ---------------------------------------------------------------------------------------------- channels
class LiveChannels:
    """The Foxglove channels of :data:`robogesture.live_view.CHANNELS` (foxglove-sdk) and their :class:`ChannelStats`.

    Protobuf channels (a foxglove.messages schema name) take SDK messages, JSON ones dicts (sent
    as JSON) or bytes. The channels live in foxglove-sdk's default context: a server started
    afterwards serves them.
    """

    def __init__(self) -> None:
        import foxglove
        from foxglove import channels as fox_channels

        self.channels = {}
        for topic, (schema, _source) in lv.CHANNELS.items():
            if isinstance(schema, str):
                self.channels[topic] = getattr(fox_channels, f"{schema}Channel")(topic)
            else:
                self.channels[topic] = foxglove.Channel(topic, schema=schema)
        self.stats = ChannelStats(self.channels)

    def wanted(self, topic: str) -> bool:
        """Whether a viewer subscribes to ``topic`` now."""
        return self.channels[topic].has_sinks()

    def log(self, topic: str, item, sink_id: int | None = None) -> None:
        """Send ``item`` on ``topic`` (to one client only with ``sink_id``: JSON / bytes channels)."""
        channel = self.channels[topic]
        if isinstance(item, dict):
            item = json.dumps(item).encode()
        if isinstance(item, bytes):
            channel.log(item, sink_id=sink_id)
        else:
            channel.log(item)
        self.stats.sent[topic] += 1

    def convert(self, topic: str, make: Callable[[], object]) -> str | None:
        """Log ``make()`` on ``topic`` (a list: each element); None, or why the message did not
        convert (ValueError, TypeError; the caller counts it with ``stats.error``)."""
        try:
            out = make()
        except (ValueError, TypeError) as exc:
            return str(exc)
        for item in out if isinstance(out, list) else [out]:
            self.log(topic, item)
        return None
