"""Figures, video and process statistics of a demo run, from its rosbag2 (ROS-free; `scripts/graph.sh demo`).

The bag is the recorder's (MCAP or sqlite3, full message definitions inside), read with rosbags'
``AnyReader`` without registering any type. ``summary.json`` has exactly the demo's keys:

- ``joint_cmd_msgs``: /robot/joint_cmd messages in the bag;
- ``joint_cmd_rate_hz``: their mean arrival rate at the recorder within each stretch of
  consecutive frames (stamps at most 1.5 frames apart): frames / arrival time span, summed over
  the stretches (``arrival_rate_hz``). A mean over seconds, not a median of intervals: a
  publisher that wakes late and then sends two due frames together keeps the rate, and a
  loaded machine's receipt jitter averages out;
- ``chunks``: non-empty /gesture/motion_raw chunks; ``late_chunks``: mpc_filter's count (its last
  /diagnostics);
- ``processing_latency_ms`` {median, p99}: mpc_filter's figures (last audio sample of a chunk at
  the tokenizer -> that chunk's safe motion ready; docs/GRAPH.md), None when it reported none;
- ``collision_frames``: commanded frames with a self-contact (``robogesture.safety.metrics``);
- ``limit_violations``: joint-limit + velocity-limit + non-finite entries of the commanded frames
  (velocity checked within each contiguous stretch of frames, each step against its own time step);
- ``playout_delay`` {``adaptive``, ``initial_s``, ``used_s`` (the last utterance's), ``next_s``
  (for utterances from now on), ``need_p99_ms`` (the chunks' measured need)}: mpc_filter's.

``details.json`` adds what the report needs: the speech start (audio time of the first
/audio/chunk sample), the end-to-end delay to the first /robot/joint_cmd frame, the first motion
chunk's delay, headroom and playout delay.

CLI::

    python -m robogesture.demo_summary summary --bag DIR/bag --out DIR [--audio speech.wav] [--video]
    python -m robogesture.demo_summary procs RUN_DIR     # one JSON line: cpu ticks and RSS per node pid
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

TOPICS = ("/robot/joint_cmd", "/joint_states", "/audio/chunk", "/gesture/motion_raw", "/diagnostics")


@dataclass
class DemoBag:
    """What the summary needs from a demo bag (times in s on the ROS clock)."""

    topics: set[str] = field(default_factory=set)
    cmd_recv: list[float] = field(default_factory=list)
    cmd_stamp: list[float] = field(default_factory=list)
    cmd_names: list[list[str]] = field(default_factory=list)
    cmd_pos: list[np.ndarray] = field(default_factory=list)
    js_stamp: list[float] = field(default_factory=list)
    js_names: list[str] = field(default_factory=list)
    js_pos: list[np.ndarray] = field(default_factory=list)
    audio_first_stamp: dict[str, float] = field(default_factory=dict)  # utterance id -> first sample time
    chunks: int = 0
    motion_recv: list[float] = field(default_factory=list)
    diagnostics: dict[str, list[dict[str, str]]] = field(default_factory=dict)  # node -> values, in order


def _sec(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def read_bag(bag: str | Path) -> DemoBag:
    """Read the demo's topics of ``bag`` (a rosbag2 directory)."""
    from rosbags.highlevel import AnyReader

    out = DemoBag()
    with AnyReader([Path(bag)]) as reader:
        out.topics = {c.topic for c in reader.connections}
        conns = [c for c in reader.connections if c.topic in TOPICS]
        for conn, t_ns, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            topic = conn.topic
            if topic == "/robot/joint_cmd":
                out.cmd_recv.append(t_ns * 1e-9)
                out.cmd_stamp.append(_sec(msg.header.stamp))
                out.cmd_names.append(list(msg.name))
                out.cmd_pos.append(np.asarray(msg.position, np.float64))
            elif topic == "/joint_states":
                out.js_names = list(msg.name)
                out.js_stamp.append(_sec(msg.header.stamp))
                out.js_pos.append(np.asarray(msg.position, np.float64))
            elif topic == "/audio/chunk":
                out.audio_first_stamp.setdefault(str(msg.utterance_id), _sec(msg.header.stamp))
            elif topic == "/gesture/motion_raw":
                if int(msg.frames) > 0:
                    out.chunks += 1
                    out.motion_recv.append(t_ns * 1e-9)
            elif topic == "/diagnostics":
                for st in msg.status:
                    out.diagnostics.setdefault(str(st.name), []).append({kv.key: kv.value for kv in st.values})
    return out


def _float(v) -> float | None:
    """A diagnostics value as a finite float, else None (NaN never goes into the JSON)."""
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _last(data: DemoBag, node: str, key: str):
    for values in reversed(data.diagnostics.get(node, [])):
        if key in values:
            return values[key]
    return None


def commanded_frames(data: DemoBag, joint_names: list[str]) -> np.ndarray:
    """(N, D) /robot/joint_cmd positions in ``joint_names`` order (NaN where a name is missing)."""
    Q = np.full((len(data.cmd_pos), len(joint_names)), np.nan)
    index = {n: i for i, n in enumerate(joint_names)}
    for k, (names, pos) in enumerate(zip(data.cmd_names, data.cmd_pos)):
        for n, p in zip(names, pos):
            if n in index:
                Q[k, index[n]] = p
    return Q


def _stretches(stamps: np.ndarray, fps: float) -> list[slice]:
    """Index ranges of frames at most 1.5 frames apart."""
    if len(stamps) == 0:
        return []
    breaks = np.flatnonzero(np.diff(stamps) > 1.5 / fps) + 1
    edges = [0, *breaks.tolist(), len(stamps)]
    return [slice(a, b) for a, b in zip(edges[:-1], edges[1:])]


def arrival_rate_hz(recv, stamps, fps: float) -> float:
    """Mean arrival rate of a frame stream: sum of (frames - 1) / sum of arrival spans over its
    stretches of consecutive stamps (``_stretches``); 0.0 when no stretch has two frames."""
    recv, stamps = np.asarray(recv, np.float64), np.asarray(stamps, np.float64)
    n = span = 0.0
    for s in _stretches(stamps, fps):
        t = recv[s]
        if len(t) >= 2 and t[-1] > t[0]:
            n, span = n + len(t) - 1, span + (t[-1] - t[0])
    return float(n / span) if span > 0 else 0.0


def summarize(data: DemoBag, cfg=None) -> dict:
    """The demo summary (exactly the keys listed in the module docstring)."""
    from robogesture.robot import RobotConfig
    from robogesture.safety.metrics import collision_frames, limit_violations

    cfg = cfg or RobotConfig.load()
    Q = commanded_frames(data, list(cfg.ros_joint_names))
    stamps = np.asarray(data.cmd_stamp)
    n_col = int(np.sum(collision_frames(Q))) if len(Q) else 0
    violations = sum(limit_violations(Q[s], cfg, stamps=stamps[s]).total for s in _stretches(stamps, cfg.fps))
    return {
        "joint_cmd_msgs": len(data.cmd_recv),
        "joint_cmd_rate_hz": arrival_rate_hz(data.cmd_recv, stamps, cfg.fps),
        "chunks": int(data.chunks),
        "late_chunks": int(_float(_last(data, "mpc_filter", "late_chunks")) or 0),
        "processing_latency_ms": {
            "median": _float(_last(data, "mpc_filter", "processing_latency_ms_median")),
            "p99": _float(_last(data, "mpc_filter", "processing_latency_ms_p99")),
        },
        "collision_frames": n_col,
        "limit_violations": int(violations),
        "playout_delay": {
            "adaptive": _last(data, "mpc_filter", "playout_adaptive") == "true",
            "initial_s": _float(_last(data, "mpc_filter", "playout_delay_initial_s")),
            "used_s": _float(_last(data, "mpc_filter", "playout_delay_s")),
            "next_s": _float(_last(data, "mpc_filter", "playout_delay_next_s")),
            "need_p99_ms": _float(_last(data, "mpc_filter", "playout_need_p99_ms")),
        },
    }


def details(data: DemoBag) -> dict:
    """Delays on the ROS clock: speech start -> first motion chunk / first /robot/joint_cmd frame."""
    starts = sorted(data.audio_first_stamp.values())
    t0 = starts[0] if starts else None
    first_cmd = data.cmd_recv[0] if data.cmd_recv else None
    first_motion = data.motion_recv[0] if data.motion_recv else None
    return {
        "utterances": len(starts),
        "speech_start": t0,
        "first_joint_cmd_recv": first_cmd,
        "speech_start_to_first_joint_cmd_s": None if t0 is None or first_cmd is None else first_cmd - t0,
        "speech_start_to_first_motion_chunk_s": None if t0 is None or first_motion is None else first_motion - t0,
        "playout_delay_s": _float(_last(data, "mpc_filter", "playout_delay_s")),
        "headroom_ms_min": _float(_last(data, "mpc_filter", "headroom_ms_min")),
        "processing_latency_n": _float(_last(data, "mpc_filter", "processing_latency_n")),
        "audio_lag_ms_median": _float(_last(data, "mpc_filter", "audio_lag_ms_median")),
        "aligner_ms_median": _float(_last(data, "aligner", "aligner_ms_median")),
        "generation_ms_median": _float(_last(data, "generator", "generation_ms_median")),
        "generation_ms_p99": _float(_last(data, "generator", "generation_ms_p99")),
        "joint_states_msgs": len(data.js_stamp),
    }


def render_frames(data: DemoBag, t0: float, t_end: float, fps: float = 30.0) -> tuple[np.ndarray, float]:
    """The measured robot (/joint_states, config joint order) resampled at ``fps`` over
    [t0, t_end] (clipped to the recorded span): (frames, D), fps."""
    from robogesture.robot import RobotConfig

    cfg = RobotConfig.load()
    if not data.js_stamp:
        raise ValueError("the bag has no /joint_states to render")
    index = {n: i for i, n in enumerate(data.js_names)}
    cols = [index[n] for n in cfg.ros_joint_names]
    ts = np.asarray(data.js_stamp)
    P = np.asarray(data.js_pos)[:, cols]
    order = np.argsort(ts, kind="stable")
    ts, P = ts[order], P[order]
    times = np.arange(max(t0, ts[0]), min(t_end, ts[-1]), 1.0 / fps)
    if times.size == 0:
        raise ValueError("no /joint_states inside the span to render")
    return np.stack([np.interp(times, ts, P[:, j]) for j in range(P.shape[1])], axis=1), fps


def render_demo(
    data: DemoBag,
    out: str | Path,
    audio: tuple[np.ndarray, int] | None,
    fps: float = 30.0,
    width: int = 640,
    height: int = 480,
) -> Path:
    """Video of the measured robot (/joint_states) from the speech start, with the speech delayed by the
    playout delay: what a speaker playing the audio ``playout_delay`` late hears is what the robot does."""
    from robogesture.sim.render import Renderer

    if not data.js_stamp:
        raise ValueError("the bag has no /joint_states to render")
    delay = _float(_last(data, "mpc_filter", "playout_delay_s")) or 0.0
    starts = sorted(data.audio_first_stamp.values())
    t0 = starts[0] if starts else min(data.js_stamp)  # the speech start
    t_end = max(data.cmd_stamp[-1] if data.cmd_stamp else max(data.js_stamp), t0 + delay) + 0.5
    Q, fps = render_frames(data, t0, t_end, fps)
    times = max(t0, min(data.js_stamp)) + np.arange(len(Q)) / fps
    track = None
    if audio is not None:
        samples, sr = audio
        lead = int(round((delay - (times[0] - t0)) * sr))
        track = (np.concatenate([np.zeros(max(0, lead), np.float32), np.asarray(samples, np.float32)]), sr)
    return Renderer(width, height).render_trajectory(Q, fps, out, audio=track, progress=sys.stderr.isatty())


# ---------------------------------------------------------------------------------------------- processes
def process_sample(run_dir: str | Path) -> dict[str, dict[str, float]]:
    """Per node (RUN_DIR/<node>.pid): pid, cumulative CPU seconds (utime + stime), RSS and peak RSS (MiB)."""
    import os

    tick = os.sysconf("SC_CLK_TCK")
    out: dict[str, dict[str, float]] = {}
    for pid_file in sorted(Path(run_dir).glob("*.pid")):
        if pid_file.stem == "supervisor":
            continue
        try:
            pid = int(pid_file.read_text())
            stat = Path(f"/proc/{pid}/stat").read_text()
            status = Path(f"/proc/{pid}/status").read_text()
        except (OSError, ValueError):
            continue
        fields = stat[stat.rindex(")") + 2 :].split()
        mem = {
            ln.split(":")[0]: float(ln.split()[1]) / 1024  # kB -> MiB
            for ln in status.splitlines()
            if ln.startswith(("VmRSS", "VmHWM"))
        }
        out[pid_file.stem] = {
            "pid": pid,
            "cpu_s": (int(fields[11]) + int(fields[12])) / tick,
            "rss_mib": mem.get("VmRSS", 0.0),
            "peak_rss_mib": mem.get("VmHWM", 0.0),
        }
    return out


def process_usage(before: dict, after: dict, seconds: float) -> dict:
    """%CPU per node between two samples (same pid only) and RSS at the second; with the totals."""
    nodes = {}
    for name, b in before.items():
        a = after.get(name)
        if a is None or a["pid"] != b["pid"] or seconds <= 0:
            continue
        nodes[name] = {
            "cpu_percent": 100.0 * (a["cpu_s"] - b["cpu_s"]) / seconds,
            "rss_mib": a["rss_mib"],
            "peak_rss_mib": a["peak_rss_mib"],
        }
    total = {k: sum(n[k] for n in nodes.values()) for k in ("cpu_percent", "rss_mib", "peak_rss_mib")}
    return {"seconds": seconds, "nodes": nodes, "total": total}


# ---------------------------------------------------------------------------------------------- CLI
def _write_json(path: Path, obj) -> None:
    path.write_text(json.dumps(obj, indent=2) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m robogesture.demo_summary", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("summary", help="summary.json + details.json (+ demo.mp4) from a demo bag")
    s.add_argument("--bag", required=True, type=Path)
    s.add_argument("--out", required=True, type=Path, help="output directory")
    s.add_argument("--audio", type=Path, help="the speech (muxed into the video)")
    s.add_argument("--video", action="store_true", help="render OUT/demo.mp4 from /joint_states")
    s.add_argument(
        "--usage",
        nargs=3,
        metavar=("BEFORE", "AFTER", "SECONDS"),
        help="process samples (json files) to turn into OUT/resources.json",
    )
    p = sub.add_parser("procs", help="print one process sample of a run dir as JSON")
    p.add_argument("run_dir", type=Path)
    args = ap.parse_args(argv)
    if args.cmd == "procs":
        print(json.dumps(process_sample(args.run_dir)))
        return 0
    if not args.bag.is_dir():
        print(f"demo_summary: no bag at {args.bag}", file=sys.stderr)
        return 2
    data = read_bag(args.bag)
    args.out.mkdir(parents=True, exist_ok=True)
    summary = summarize(data)
    _write_json(args.out / "summary.json", summary)
    _write_json(args.out / "details.json", details(data))
    if args.usage:
        before, after = (json.loads(Path(f).read_text()) for f in args.usage[:2])
        _write_json(args.out / "resources.json", process_usage(before, after, float(args.usage[2])))
    if args.video:
        audio = None
        if args.audio:
            import soundfile as sf

            x, sr = sf.read(args.audio, dtype="float32", always_2d=True)
            audio = (x.mean(axis=1), int(sr))
        render_demo(data, args.out / "demo.mp4", audio)
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
