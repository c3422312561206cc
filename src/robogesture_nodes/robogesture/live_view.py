"""The live view's ROS-free half: link transforms from joint angles, and messages in Foxglove's schemas.

The foxglove node (robogesture_nodes/foxglove_node.py) serves the graph to the Foxglove app over
the Foxglove WebSocket protocol; everything it computes or converts is here, so it is tested
without ROS:

- :class:`UrdfKinematics` reads the URDF (the committed ``g1_brainco.urdf``, or what
  /robot_description carries) and turns joint angles into one parent -> child transform per URDF
  joint plus the root's placement in the world (``root_frame`` -> pelvis, 0.793 m up, as the MJCF
  places it). There is no tf2 or robot_state_publisher here: the 3D panel gets these transforms on
  /tf as ``foxglove.FrameTransforms`` and poses the URDF's links with them.
- The converters take ROS messages by their fields only (``msg.header.stamp.sec``, ``msg.name``
  ...; nothing here imports a ROS package) and return Foxglove SDK messages (protobuf channels) or
  JSON-ready dicts whose JSON schemas are below (JSON channels).

Foxglove channels (:data:`CHANNELS`): /tf (FrameTransforms), /robot_description (the URDF as
std_msgs/msg/String, for the 3D panel's URDF layer), /robot/joint_cmd and /joint_states
(foxglove.JointStates: plot ``/robot/joint_cmd.joints[:]{name=="left_elbow_joint"}.position``),
/audio/chunk (foxglove.RawAudio, 16-bit PCM), /audio/level (RMS and peak per audio chunk),
/gesture/class (the aligner's class, label, confidence and top-k per motion chunk), /gesture/beat
(the aligner's beat, one message per motion frame, stamped at that frame's audio time) and
/diagnostics (diagnostic_msgs/msg/DiagnosticArray in JSON, for the diagnostics panels).

Times: every message keeps the stamp of the ROS message it comes from (audio time for audio,
features and beat; playout time for joint commands; the sim's clock for /joint_states), as
``foxglove.Timestamp`` or ``{"sec", "nsec"}``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from robogesture.sim.urdf import quat_to_matrix

# ---------------------------------------------------------------------------------------------- channels
TF = "/tf"
ROBOT_DESCRIPTION = "/robot_description"
JOINT_CMD = "/robot/joint_cmd"
JOINT_STATES = "/joint_states"
AUDIO = "/audio/chunk"
AUDIO_LEVEL = "/audio/level"
GESTURE_CLASS = "/gesture/class"
BEAT = "/gesture/beat"
DIAGNOSTICS = "/diagnostics"

_TIME = {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}}
_HEADER = {"type": "object", "properties": {"stamp": _TIME, "frame_id": {"type": "string"}}}

STRING_SCHEMA = {  # the name the 3D panel's URDF layer looks for on a topic source
    "type": "object",
    "title": "std_msgs/msg/String",
    "properties": {"data": {"type": "string"}},
}
DIAGNOSTIC_ARRAY_SCHEMA = {  # the name the diagnostics panels look for
    "type": "object",
    "title": "diagnostic_msgs/msg/DiagnosticArray",
    "properties": {
        "header": _HEADER,
        "status": {
            "type": "array",
            "items": {
                "type": "object",
                "properties": {
                    "level": {"type": "integer", "description": "0 OK, 1 WARN, 2 ERROR, 3 STALE"},
                    "name": {"type": "string"},
                    "message": {"type": "string"},
                    "hardware_id": {"type": "string"},
                    "values": {
                        "type": "array",
                        "items": {
                            "type": "object",
                            "properties": {"key": {"type": "string"}, "value": {"type": "string"}},
                        },
                    },
                },
            },
        },
    },
}
AUDIO_LEVEL_SCHEMA = {
    "type": "object",
    "title": "robogesture.AudioLevel",
    "description": "loudness of one /audio/chunk (a tokenizer frame): the waveform's envelope",
    "properties": {
        "header": _HEADER,
        "utterance_id": {"type": "string"},
        "seq": {"type": "integer"},
        "sample_rate": {"type": "integer"},
        "samples": {"type": "integer"},
        "rms": {"type": "number"},
        "peak": {"type": "number", "description": "max |sample|, samples in [-1, 1]"},
        "end_of_utterance": {"type": "boolean"},
    },
}
GESTURE_CLASS_SCHEMA = {
    "type": "object",
    "title": "robogesture.GestureClass",
    "description": "the aligner's semantic class for one motion chunk (/gesture/features)",
    "properties": {
        "header": _HEADER,
        "utterance_id": {"type": "string"},
        "chunk_seq": {"type": "integer"},
        "class_id": {"type": "integer", "description": "0 = none"},
        "label": {"type": "string"},
        "confidence": {"type": "number"},
        "topk": {
            "type": "array",
            "items": {"type": "object", "properties": {"id": {"type": "integer"}, "probability": {"type": "number"}}},
        },
        "end_of_utterance": {"type": "boolean"},
    },
}
BEAT_SCHEMA = {
    "type": "object",
    "title": "robogesture.Beat",
    "description": "the aligner's beat for one motion frame, stamped at the frame's audio time",
    "properties": {
        "header": _HEADER,
        "utterance_id": {"type": "string"},
        "chunk_seq": {"type": "integer"},
        "frame": {"type": "integer"},
        "speed": {"type": "number", "description": "normalized joint speed, [0, 1]"},
        "onset": {"type": "number", "description": "normalized onset strength, [0, 1]"},
    },
}

# Foxglove topic -> (schema: a foxglove.messages class name, or a JSON schema; the ROS topic it comes from)
CHANNELS: dict[str, tuple[str | dict, str]] = {
    TF: ("FrameTransforms", JOINT_STATES),
    ROBOT_DESCRIPTION: (STRING_SCHEMA, ROBOT_DESCRIPTION),
    JOINT_CMD: ("JointStates", JOINT_CMD),
    JOINT_STATES: ("JointStates", JOINT_STATES),
    AUDIO: ("RawAudio", AUDIO),
    AUDIO_LEVEL: (AUDIO_LEVEL_SCHEMA, AUDIO),
    GESTURE_CLASS: (GESTURE_CLASS_SCHEMA, "/gesture/features"),
    BEAT: (BEAT_SCHEMA, "/gesture/features"),
    DIAGNOSTICS: (DIAGNOSTIC_ARRAY_SCHEMA, DIAGNOSTICS),
}


# ---------------------------------------------------------------------------------------------- rotations
def rpy_to_matrix(rpy: Sequence[float]) -> np.ndarray:
    """URDF roll, pitch, yaw -> Rz(yaw) @ Ry(pitch) @ Rx(roll)."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def axis_angle_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` about unit vector ``axis`` (Rodrigues)."""
    x, y, z = axis
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def matrix_to_quaternion(R: np.ndarray) -> tuple[float, float, float, float]:
    """Rotation matrix -> unit quaternion (x, y, z, w) with w >= 0 (the largest-component method)."""
    t = float(np.trace(R))
    if t > 0:
        s = 2.0 * math.sqrt(t + 1.0)
        q = ((R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s)
    elif R[0, 0] >= R[1, 1] and R[0, 0] >= R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = (0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s, (R[2, 1] - R[1, 2]) / s)
    elif R[1, 1] >= R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = ((R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s, (R[0, 2] - R[2, 0]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = ((R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s, (R[1, 0] - R[0, 1]) / s)
    n = math.sqrt(sum(c * c for c in q))
    sign = -1.0 if q[3] < 0 else 1.0
    return tuple(float(sign * c / n) for c in q)  # type: ignore[return-value]


def quaternion_to_matrix(q: Sequence[float]) -> np.ndarray:
    """Quaternion (x, y, z, w), Foxglove's order -> rotation matrix (normalised first)."""
    x, y, z, w = q
    return quat_to_matrix((w, x, y, z))


# ---------------------------------------------------------------------------------------------- kinematics
@dataclass(frozen=True)
class Transform:
    """The pose of frame ``child`` in frame ``parent``: translation (m) and rotation (x, y, z, w)."""

    parent: str
    child: str
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float]


@dataclass(frozen=True)
class UrdfJoint:
    name: str
    kind: str  # revolute, continuous, prismatic or fixed
    parent: str
    child: str
    xyz: np.ndarray  # origin translation in the parent link's frame
    R: np.ndarray  # origin rotation
    axis: np.ndarray  # unit axis in the child frame (revolute, continuous, prismatic)


MOVING = ("revolute", "continuous", "prismatic")


class UrdfKinematics:
    """Link transforms of a URDF for the latest joint positions.

    ``update(names, positions)`` takes a JointState's names (the URDF's joint names, or those names
    without ``suffix``: robot.yaml's config names) and positions; joints never given stay at 0.
    ``transforms()`` returns ``root_frame`` -> root link (``root_xyz``, ``root_rotation`` x, y, z, w)
    and one parent -> child :class:`Transform` per URDF joint: origin, then the joint's motion.
    """

    def __init__(
        self,
        urdf: str,
        root_frame: str = "world",
        root_xyz: Sequence[float] = (0.0, 0.0, 0.0),
        root_rotation: Sequence[float] = (0.0, 0.0, 0.0, 1.0),
        suffix: str = "_joint",
    ) -> None:
        robot = ET.fromstring(urdf)
        if robot.tag != "robot":
            raise ValueError(f"not a URDF: root element <{robot.tag}>")
        joints = []
        for el in robot.findall("joint"):
            kind = el.get("type", "")
            if kind not in (*MOVING, "fixed"):
                raise ValueError(f"joint {el.get('name')}: type {kind!r} is not supported")
            origin = el.find("origin")
            xyz = _vector(origin, "xyz")
            R = rpy_to_matrix(_vector(origin, "rpy"))
            axis = _vector(el.find("axis"), "xyz", "1 0 0")
            if kind in MOVING:
                norm = float(np.linalg.norm(axis))
                if not norm > 0:
                    raise ValueError(f"joint {el.get('name')}: zero axis")
                axis = axis / norm
            joints.append(
                UrdfJoint(
                    el.get("name", ""), kind, el.find("parent").get("link"), el.find("child").get("link"), xyz, R, axis
                )
            )
        children = {j.child for j in joints}
        roots = [link.get("name") for link in robot.findall("link") if link.get("name") not in children]
        if len(roots) != 1:
            raise ValueError(f"a URDF tree has one root link, this one has {roots}")
        self.root_frame = root_frame
        self.root_link = roots[0]
        self.root = Transform(root_frame, self.root_link, _floats(root_xyz), _floats(root_rotation))
        self.joints = _parents_first(joints, self.root_link)
        self.links = [self.root_link, *(j.child for j in self.joints)]
        self.moving = [j.name for j in self.joints if j.kind in MOVING]
        self._by_name = {j.name: j.name for j in self.joints if j.kind in MOVING}
        self._by_name.update({n[: -len(suffix)]: n for n in self.moving if suffix and n.endswith(suffix)})
        self.q: dict[str, float] = dict.fromkeys(self.moving, 0.0)

    def joint_name(self, name: str) -> str | None:
        """The URDF name of a moving joint given by either name, else None."""
        return self._by_name.get(name)

    def update(self, names: Sequence[str], positions: Sequence[float]) -> list[str]:
        """Set the positions given; returns the names that are no moving joint of the URDF (ignored).

        A non-finite position is ignored too (its joint keeps its last value); a length mismatch is a
        ``ValueError`` and changes nothing.
        """
        if len(names) != len(positions):
            raise ValueError(f"{len(positions)} positions for {len(names)} joint names")
        unknown = []
        for name, value in zip(names, positions):
            joint = self._by_name.get(name)
            if joint is None:
                unknown.append(name)
            elif math.isfinite(value):
                self.q[joint] = float(value)
        return unknown

    def local(self, joint: UrdfJoint) -> tuple[np.ndarray, np.ndarray]:
        """(translation, rotation matrix) of ``joint.child`` in ``joint.parent`` at the current position."""
        q = self.q.get(joint.name, 0.0)
        if joint.kind == "fixed":
            return joint.xyz, joint.R
        if joint.kind == "prismatic":
            return joint.xyz + joint.R @ (joint.axis * q), joint.R
        return joint.xyz, joint.R @ axis_angle_matrix(joint.axis, q)

    def transforms(self) -> list[Transform]:
        """root_frame -> root link, then every joint's parent -> child (parents before children)."""
        out = [self.root]
        for j in self.joints:
            p, R = self.local(j)
            out.append(Transform(j.parent, j.child, _floats(p), matrix_to_quaternion(R)))
        return out

    def link_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Link -> (position, rotation matrix) in ``root_frame``: the transforms composed."""
        poses = {self.root_link: (np.asarray(self.root.translation), quaternion_to_matrix(self.root.rotation))}
        for j in self.joints:
            p0, R0 = poses[j.parent]
            p, R = self.local(j)
            poses[j.child] = (p0 + R0 @ p, R0 @ R)
        return poses


def _vector(el: ET.Element | None, key: str, default: str = "0 0 0") -> np.ndarray:
    text = default if el is None else el.get(key, default)
    values = np.array([float(v) for v in text.split()])
    if values.shape != (3,):
        raise ValueError(f"{key}={text!r}: three numbers expected")
    return values


def _floats(values: Iterable[float]) -> tuple[float, ...]:
    return tuple(float(v) for v in values)


def _parents_first(joints: list[UrdfJoint], root: str) -> list[UrdfJoint]:
    by_parent: dict[str, list[UrdfJoint]] = {}
    for j in joints:
        by_parent.setdefault(j.parent, []).append(j)
    ordered, todo = [], [root]
    while todo:
        link = todo.pop(0)
        for j in by_parent.get(link, []):
            ordered.append(j)
            todo.append(j.child)
    if len(ordered) != len(joints):
        raise ValueError("the URDF's joints do not form one tree")
    return ordered


# ---------------------------------------------------------------------------------------------- time
def stamp_ns(stamp) -> int:
    """``builtin_interfaces/Time`` (``sec``, ``nanosec``) -> integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def json_time(ns: int) -> dict[str, int]:
    """Nanoseconds -> the ``{"sec", "nsec"}`` time of Foxglove's JSON messages."""
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _header(ns: int, frame_id: str = "") -> dict:
    return {"stamp": json_time(ns), "frame_id": frame_id}


def _timestamp(ns: int):
    from foxglove.messages import Timestamp

    return Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)


# ---------------------------------------------------------------------------------------------- conversions
def frame_transforms(transforms: Sequence[Transform], ns: int):
    """Transforms -> one ``foxglove.FrameTransforms`` stamped ``ns``."""
    from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, Vector3

    ts = _timestamp(ns)
    return FrameTransforms(
        transforms=[
            FrameTransform(
                timestamp=ts,
                parent_frame_id=t.parent,
                child_frame_id=t.child,
                translation=Vector3(x=t.translation[0], y=t.translation[1], z=t.translation[2]),
                rotation=Quaternion(x=t.rotation[0], y=t.rotation[1], z=t.rotation[2], w=t.rotation[3]),
            )
            for t in transforms
        ]
    )


def joint_states(msg, rename=None):
    """``sensor_msgs/JointState`` -> ``foxglove.JointStates`` (position, and velocity/effort where given).

    ``rename(name) -> name`` maps each name first (the node passes the URDF's names, so the plots
    and the 3D view use one naming); a length mismatch is a ``ValueError``.
    """
    from foxglove.messages import JointState, JointStates

    names = list(msg.name)
    columns = {}
    for field in ("position", "velocity", "effort"):
        values = list(getattr(msg, field))
        if values and len(values) != len(names):
            raise ValueError(f"JointState {field}: {len(values)} values for {len(names)} names")
        columns[field] = values
    joints = []
    for i, name in enumerate(names):
        kw = {f: float(v[i]) for f, v in columns.items() if v and math.isfinite(v[i])}
        joints.append(JointState(name=rename(name) if rename else name, **kw))
    return JointStates(timestamp=_timestamp(stamp_ns(msg.header.stamp)), joints=joints)


def pcm16(samples: Sequence[float]) -> bytes:
    """Samples in [-1, 1] -> 16-bit signed little-endian PCM (clipped; NaN as 0)."""
    a = np.nan_to_num(np.asarray(samples, dtype=np.float32), nan=0.0, posinf=1.0, neginf=-1.0)
    return (np.clip(a, -1.0, 1.0) * 32767.0).round().astype("<i2").tobytes()


def raw_audio(msg):
    """``robogesture_msgs/AudioChunk`` -> ``foxglove.RawAudio`` (mono ``pcm-s16``) for the Audio panel."""
    from foxglove.messages import RawAudio

    return RawAudio(
        timestamp=_timestamp(stamp_ns(msg.header.stamp)),
        data=pcm16(msg.samples),
        format="pcm-s16",
        sample_rate=int(msg.sample_rate),
        number_of_channels=1,
    )


def audio_level(msg) -> dict:
    """``AudioChunk`` -> its RMS and peak (robogesture.AudioLevel): the waveform's envelope, plottable."""
    a = np.nan_to_num(np.asarray(msg.samples, dtype=np.float64))
    return {
        "header": _header(stamp_ns(msg.header.stamp)),
        "utterance_id": str(msg.utterance_id),
        "seq": int(msg.seq),
        "sample_rate": int(msg.sample_rate),
        "samples": int(a.size),
        "rms": float(np.sqrt(np.mean(a * a))) if a.size else 0.0,
        "peak": float(np.max(np.abs(a))) if a.size else 0.0,
        "end_of_utterance": bool(msg.end_of_utterance),
    }


def gesture_class(msg) -> dict:
    """``robogesture_msgs/AlignerFeatures`` -> robogesture.GestureClass (class, label, confidence, top-k)."""
    ids, probs = list(msg.topk_ids), list(msg.topk_probs)
    return {
        "header": _header(stamp_ns(msg.header.stamp)),
        "utterance_id": str(msg.utterance_id),
        "chunk_seq": int(msg.chunk_seq),
        "class_id": int(msg.semantic_class),
        "label": str(msg.semantic_label),
        "confidence": float(msg.semantic_confidence),
        "topk": [{"id": int(i), "probability": float(p)} for i, p in zip(ids, probs)],
        "end_of_utterance": bool(msg.end_of_utterance),
    }


def beat_frames(msg, fps: float) -> list[dict]:
    """``AlignerFeatures`` -> one robogesture.Beat per motion frame k, stamped frame 0's time + k / fps.

    ``beat`` must hold ``frames`` x 2 values ([speed, onset] per frame, row-major), else ``ValueError``.
    """
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps}")
    frames, beat = int(msg.frames), np.asarray(msg.beat, dtype=np.float64)
    if beat.size != 2 * frames:
        raise ValueError(f"beat has {beat.size} values for {frames} frames x 2")
    beat = beat.reshape(frames, 2)
    t0 = stamp_ns(msg.header.stamp)
    return [
        {
            "header": _header(t0 + round(k * 1e9 / fps)),
            "utterance_id": str(msg.utterance_id),
            "chunk_seq": int(msg.chunk_seq),
            "frame": k,
            "speed": float(beat[k, 0]),
            "onset": float(beat[k, 1]),
        }
        for k in range(frames)
    ]


def _level(value) -> int:
    """DiagnosticStatus.level: bytes in rclpy (``b'\\x01'``), an int elsewhere."""
    return int.from_bytes(value, "little") if isinstance(value, (bytes, bytearray)) else int(value)


def diagnostic_array(msg) -> dict:
    """``diagnostic_msgs/DiagnosticArray`` -> the same message in JSON (levels as integers)."""
    return {
        "header": _header(stamp_ns(msg.header.stamp), str(msg.header.frame_id)),
        "status": [
            {
                "level": _level(s.level),
                "name": str(s.name),
                "message": str(s.message),
                "hardware_id": str(s.hardware_id),
                "values": [{"key": str(kv.key), "value": str(kv.value)} for kv in s.values],
            }
            for s in msg.status
        ],
    }


def robot_description(text: str) -> dict:
    """The URDF as std_msgs/msg/String."""
    return {"data": text}
