"""A picture of the live view: what a Foxglove viewer receives from `graph.sh up --foxglove`.

    python scripts/diagnostics/live_view_picture.py [--text TEXT] [--out PNG] [--run-dir DIR]

Starts the `sim` profile with the foxglove node (shipped models, the port chosen by the system),
connects as a Foxglove WebSocket viewer (test/foxglove_client.py, the client test_foxglove.py uses),
subscribes to the channels of config/foxglove_layout.json, speaks TEXT (Piper, seed 0) into
/audio/input at real time, records what arrives until the motion has played out, stops the graph
and draws one sheet from the received messages alone: the robot in 3D from /tf (each URDF joint's
frame origin, composed from the transforms the 3D panel poses the URDF with; the pose where a
wrist is highest, over the first pose in grey), /robot/joint_cmd positions, the aligner's class and
confidence (/gesture/class), its beat (/gesture/beat) and the audio level (/audio/level), each at
its message's own stamp (audio time; playout time for the joint commands). It stands in for a
screenshot of the Foxglove app, which this offline machine cannot install (docs/GRAPH.md, "Live
view (Foxglove)"). Needs `. scripts/env.sh`. Prints the counts received per channel as JSON.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
BLOCK, SR = 320, 16000
PLOTTED_JOINTS = ("right_shoulder_pitch_joint", "right_elbow_joint", "left_shoulder_pitch_joint", "left_elbow_joint")


def graph(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", str(REPO / "scripts/graph.sh"), *args], capture_output=True, text=True, timeout=300)


def link_origins(tf) -> dict[str, np.ndarray]:
    """World positions of every frame of one ``foxglove.FrameTransforms`` (parents listed first)."""
    from robogesture.live_view import quaternion_to_matrix

    poses: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for t in tf.transforms:
        R = quaternion_to_matrix((t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w))
        p = np.array([t.translation.x, t.translation.y, t.translation.z])
        R0, p0 = poses.get(t.parent_frame_id, (np.eye(3), np.zeros(3)))
        poses[t.child_frame_id] = (R0 @ R, R0 @ p + p0)
    return {name: p for name, (_, p) in poses.items()}


def record(text: str, run: Path, tail_s: float) -> tuple[dict, dict[str, str]]:
    """Run the graph, speak ``text``, return the messages per channel and each frame's parent."""
    import rclpy

    from foxglove_client import FoxgloveClient
    from robogesture import live_view as lv
    from robogesture.audio.resample import resample
    from robogesture.audio.tts import synthesize
    from robogesture_msgs.msg import AudioChunk
    from robogesture_nodes.common import audio_block, pub_qos

    utt = synthesize(text, engine="piper", seed=0)
    x = resample(utt.samples, utt.sample_rate, SR).astype(np.float32)
    up = graph("up", "--profile", "sim", "--foxglove", "--run-dir", str(run), "--set", "foxglove:port:=0")
    if up.returncode != 0:
        raise SystemExit(f"the graph did not come up:\n{up.stderr[-2000:]}")
    client = None
    rclpy.init()
    try:
        # the last address logged: a run directory used before keeps the older logs
        port = int(re.findall(r"ws://127\.0\.0\.1:(\d+)", (run / "logs/foxglove.log").read_text())[-1])
        client = FoxgloveClient("127.0.0.1", port)
        topics = [lv.TF, lv.JOINT_CMD, lv.GESTURE_CLASS, lv.BEAT, lv.AUDIO_LEVEL]
        client.wait_channels(topics, 30)
        client.subscribe(*topics)
        node = rclpy.create_node("live_view_picture")
        # the foxglove node subscribes its ROS inputs once a viewer subscribes: wait until it has
        inputs = [lv.CHANNELS[t][1] for t in topics]
        deadline = time.monotonic() + 30

        def subscribed(topic: str) -> bool:
            return any(i.node_name.startswith("foxglove") for i in node.get_subscriptions_info_by_topic(topic))

        while not all(subscribed(t) for t in inputs):
            if time.monotonic() > deadline:
                raise SystemExit(f"the foxglove node did not subscribe {inputs} within 30 s")
            client.poll(0.1)
        client.poll(1.0)  # and the matching
        pub = node.create_publisher(AudioChunk, "/audio/input", pub_qos("/audio/chunk"))
        n = (len(x) + BLOCK - 1) // BLOCK
        start = time.monotonic()
        for i in range(n):
            while time.monotonic() < start + i * BLOCK / SR:
                client.poll(0.002)
            pub.publish(audio_block(x, i, "live-view", SR, BLOCK))
        end = time.monotonic() + tail_s
        while time.monotonic() < end:
            client.poll(0.05)
        node.destroy_node()
        parents = {t.child_frame_id: t.parent_frame_id for t in client.messages[lv.TF][0].decoded.transforms}
        return client.messages, parents
    finally:
        if client is not None:
            client.close()
        rclpy.try_shutdown()
        graph("down", "--run-dir", str(run))


def draw(messages: dict, parents: dict[str, str], out: Path, text: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from robogesture import live_view as lv

    def stamp(decoded) -> float:  # the ROS message's own stamp, as the node keeps it (s)
        if isinstance(decoded, dict):
            return decoded["header"]["stamp"]["sec"] + decoded["header"]["stamp"]["nsec"] * 1e-9
        ts = decoded.transforms[0].timestamp if hasattr(decoded, "transforms") else decoded.timestamp
        return ts.seconds + ts.nanos * 1e-9

    t0 = min(stamp(m.decoded) for m in messages[lv.AUDIO_LEVEL])

    def times(topic: str) -> np.ndarray:
        return np.array([stamp(m.decoded) - t0 for m in messages.get(topic, [])])

    tfs = [m.decoded for m in messages[lv.TF]]
    origins = [link_origins(tf) for tf in tfs]
    wrists = [n for n in origins[0] if "wrist" in n]
    top = int(np.argmax([max(o[n][2] for n in wrists) for o in origins]))

    fig = plt.figure(figsize=(13, 6.5))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    for k, (color, lw) in ((0, ("0.75", 1.5)), (top, ("tab:blue", 2.5))):
        for child, parent in parents.items():
            if parent in origins[k]:
                seg = np.stack([origins[k][parent], origins[k][child]])
                ax3.plot(seg[:, 0], seg[:, 1], seg[:, 2], color=color, lw=lw)
    pts = np.stack(list(origins[top].values()))
    mid, half = (pts.max(0) + pts.min(0)) / 2, float((pts.max(0) - pts.min(0)).max()) / 2
    ax3.set(xlim=mid[0] + [-half, half], ylim=mid[1] + [-half, half], zlim=mid[2] + [-half, half])
    ax3.set_box_aspect((1, 1, 1))
    ax3.view_init(elev=12, azim=15)
    n_tf = len(tfs[top].transforms)
    ax3.set_title(f"/tf: the {n_tf} frame transforms where a wrist is highest (grey: the first)", fontsize=9)

    ax = [fig.add_subplot(4, 2, 2 * r + 2) for r in range(4)]
    jt, states = times(lv.JOINT_CMD), [m.decoded for m in messages.get(lv.JOINT_CMD, [])]
    for name in PLOTTED_JOINTS:
        ax[0].plot(jt, [next(j.position for j in s.joints if j.name == name) for s in states], label=name)
    ax[0].set_ylabel("rad")
    ax[0].legend(fontsize=7, ncol=2, loc="upper left")
    ax[0].set_title("/robot/joint_cmd positions (stamped at playout: the playout delay after their audio)", fontsize=9)
    classes = [m.decoded for m in messages.get(lv.GESTURE_CLASS, [])]
    ct = times(lv.GESTURE_CLASS)
    ax[1].step(ct, [c["confidence"] for c in classes], where="post", color="tab:purple")
    for t, c in zip(ct, classes):
        if c["class_id"]:
            ax[1].annotate(c["label"], (t, c["confidence"]), fontsize=7, rotation=20)
    ax[1].set(ylim=(0, 1.15), ylabel="confidence")
    ax[1].set_title("/gesture/class (one per chunk; labels where a gesture class is chosen)", fontsize=9)
    beat = [m.decoded for m in messages.get(lv.BEAT, [])]
    bt = times(lv.BEAT)
    ax[2].plot(bt, [b["speed"] for b in beat], label="speed")
    ax[2].plot(bt, [b["onset"] for b in beat], label="onset", alpha=0.7)
    ax[2].legend(fontsize=7, loc="upper left")
    ax[2].set_title("/gesture/beat (the aligner's beat, per motion frame)", fontsize=9)
    lt = times(lv.AUDIO_LEVEL)
    ax[3].plot(lt, [m.decoded["rms"] for m in messages.get(lv.AUDIO_LEVEL, [])], color="tab:gray")
    ax[3].set(xlabel="s, by each message's stamp, since the first audio chunk", ylabel="RMS")
    ax[3].set_title("/audio/level", fontsize=9)
    xmax = max(float(s.max()) for s in (jt, ct, bt, lt) if len(s))
    for a in ax:
        a.set_xlim(0, xmax)
        a.tick_params(labelsize=7)
    fig.suptitle(f'What a Foxglove viewer receives from graph.sh up --foxglove while the robot says "{text}"')
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--text", default="Hello! It is so nice to see you all here today.")
    ap.add_argument("--out", type=Path, default=REPO / "docs/img/live_view.png")
    ap.add_argument("--run-dir", type=Path, default=REPO / "out/live_view")
    ap.add_argument("--tail", type=float, default=10.0, help="s to keep recording after the speech (the playout)")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(REPO / "test"))  # the standard-library Foxglove client of the tests
    messages, parents = record(args.text, args.run_dir.resolve(), args.tail)
    draw(messages, parents, args.out, args.text)
    print(json.dumps({"out": str(args.out), "received": {t: len(m) for t, m in messages.items()}}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
