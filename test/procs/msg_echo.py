"""Test helper process: subscribe to every robogesture_msgs type and dump what arrives as JSON.

usage: msg_echo.py OUT.json COUNT   (exits after COUNT messages of each type, or on SIGTERM)
"""

import json
import signal
import sys

import rclpy
from rclpy.node import Node

from robogesture_msgs.msg import AlignerFeatures, AudioChunk, AudioTokens, MotionChunk, MotorCommand

TYPES = {
    "/t/audio_chunk": AudioChunk,
    "/t/audio_tokens": AudioTokens,
    "/t/features": AlignerFeatures,
    "/t/motion": MotionChunk,
    "/t/motor": MotorCommand,
}


def to_jsonable(msg):
    out = {}
    for field in msg.get_fields_and_field_types():
        v = getattr(msg, field)
        if hasattr(v, "get_fields_and_field_types"):
            v = to_jsonable(v)
        elif hasattr(v, "tolist"):
            v = v.tolist()
        elif isinstance(v, (list, tuple)):
            v = list(v)
        out[field] = v
    return out


def main():
    out_path, count = sys.argv[1], int(sys.argv[2])
    rclpy.init()
    node = Node("msg_echo")
    got = {t: [] for t in TYPES}

    def make_cb(topic):
        def cb(msg):
            if len(got[topic]) < count:
                got[topic].append(to_jsonable(msg))

        return cb

    for topic, typ in TYPES.items():
        node.create_subscription(typ, topic, make_cb(topic), 10)
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    try:
        while rclpy.ok() and any(len(v) < count for v in got.values()):
            rclpy.spin_once(node, timeout_sec=0.05)
    except KeyboardInterrupt:
        pass
    with open(out_path, "w") as f:
        json.dump(got, f)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
