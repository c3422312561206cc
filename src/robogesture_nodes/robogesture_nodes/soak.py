"""The soak run's driver and judge: loops speech into a running graph and measures it (scripts/soak.sh).

``python -m robogesture_nodes.soak --run-dir RUN --audio FILE --minutes N --out DIR/soak.json``
publishes FILE as AudioChunks on /audio/input at real time (the tokenizer's topic source), again and
again with ``--gap`` s of silence between repetitions, for N minutes; it counts /robot/joint_cmd,
reads every node's last /diagnostics and samples each node's CPU time and RSS from /proc (the pids in
RUN, every ``--sample`` s). soak.json:

- ``messages``: /robot/joint_cmd frames received; ``rate_hz``: their mean arrival rate within
  stretches of consecutive frames (``robogesture.demo_summary.arrival_rate_hz``);
- ``late_chunks``: mpc_filter's count; ``dropped_chunks``: chunks lost on the way, the generator's
  ``missing_chunks`` plus mpc_filter's ``rejected_chunks``;
- ``nodes``: {name: ``rss_start_mb``, ``rss_end_mb``, ``rss_slope_mb_per_10min`` (least-squares slope
  over the samples after the first minute, when caches have warmed up), ``cpu_percent`` (of one
  core, over the run)}; a node whose pid changed (restarted) has ``restarted: true`` and figures of
  its last process only;
- ``minutes``, ``utterances``, ``audio_seconds``, ``samples``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
import soundfile as sf
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState

from robogesture.audio.resample import resample
from robogesture.demo_summary import arrival_rate_hz, process_sample
from robogesture_msgs.msg import AudioChunk
from robogesture_nodes.common import QOS_DIAGNOSTICS, QOS_JOINT_CMD, audio_block, diagnostic_values, pub_qos, to_sec

SR = 16000
BLOCK = 320  # 20 ms, a microphone's block
FPS = 30.0
WARMUP_S = 60.0  # RSS slope: samples after the first minute only


class SoakProbe(Node):
    def __init__(self) -> None:
        super().__init__("soak_probe")
        self.recv: list[float] = []
        self.stamps: list[float] = []
        self.diag: dict[str, dict[str, str]] = {}
        self.audio_pub = self.create_publisher(AudioChunk, "/audio/input", pub_qos("/audio/chunk"))
        self.create_subscription(JointState, "/robot/joint_cmd", self._on_cmd, QOS_JOINT_CMD)
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, QOS_DIAGNOSTICS)

    def _on_cmd(self, m: JointState) -> None:
        self.recv.append(time.monotonic())
        self.stamps.append(to_sec(m.header.stamp))

    def _on_diag(self, m: DiagnosticArray) -> None:
        for st in m.status:
            self.diag[st.name] = diagnostic_values(st)

    def block(self, x: np.ndarray, i: int, n: int, utt: str) -> None:
        self.audio_pub.publish(audio_block(x, i, utt, SR, BLOCK))


def _diag_int(diag: dict[str, dict[str, str]], node: str, key: str) -> int:
    try:
        return int(float(diag.get(node, {}).get(key, 0)))
    except ValueError:
        return 0


def node_figures(samples: list[tuple[float, dict]]) -> dict[str, dict]:
    """Per node: RSS at the start and end, its slope (MB per 10 min, after the warm-up), %CPU."""
    out: dict[str, dict] = {}
    names = sorted({n for _, s in samples for n in s})
    for name in names:
        series = [(t, s[name]) for t, s in samples if name in s]
        last_pid = series[-1][1]["pid"]
        restarted = any(p["pid"] != last_pid for _, p in series)
        series = [(t, p) for t, p in series if p["pid"] == last_pid]
        t = np.array([t for t, _ in series])
        rss = np.array([p["rss_mib"] for _, p in series])
        late = t >= t[0] + WARMUP_S
        slope = float(np.polyfit(t[late], rss[late], 1)[0] * 600.0) if late.sum() >= 3 else None
        span = t[-1] - t[0]
        cpu = 100.0 * (series[-1][1]["cpu_s"] - series[0][1]["cpu_s"]) / span if span > 0 else None
        out[name] = {
            "rss_start_mb": round(float(rss[0]), 1),
            "rss_end_mb": round(float(rss[-1]), 1),
            "rss_slope_mb_per_10min": None if slope is None else round(slope, 3),
            "cpu_percent": None if cpu is None else round(cpu, 1),
            "restarted": restarted,
        }
    return out


def run(run_dir: Path, audio: Path, minutes: float, gap: float, sample_every: float, log=print) -> dict:
    x, sr = sf.read(audio, dtype="float32", always_2d=True)
    x = resample(x.mean(axis=1), sr, SR).astype(np.float32)
    n = (len(x) + BLOCK - 1) // BLOCK
    rclpy.init()
    probe = SoakProbe()
    samples: list[tuple[float, dict]] = []
    t0 = time.monotonic()
    end = t0 + 60.0 * minutes
    next_sample = t0
    utterances = 0
    try:
        while time.monotonic() < end:
            utt = f"soak-{utterances}"
            start = time.monotonic()
            for i in range(n):  # a block exists once its audio does: real time
                while time.monotonic() < start + (i + 1) * BLOCK / SR:
                    rclpy.spin_once(probe, timeout_sec=0.002)
                probe.block(x, i, n, utt)
            utterances += 1
            resume = time.monotonic() + gap
            while time.monotonic() < resume:
                rclpy.spin_once(probe, timeout_sec=0.01)
            if time.monotonic() >= next_sample:
                samples.append((time.monotonic(), process_sample(run_dir)))
                next_sample += sample_every
                done = (time.monotonic() - t0) / 60.0
                log(f"soak: {done:.1f}/{minutes:g} min, {utterances} utterances, {len(probe.recv)} joint_cmd")
        settle = time.monotonic() + 8.0  # the last utterance plays out (playout delay + a chunk)
        while time.monotonic() < settle:
            rclpy.spin_once(probe, timeout_sec=0.01)
        samples.append((time.monotonic(), process_sample(run_dir)))
    finally:
        probe.destroy_node()
        rclpy.try_shutdown()
    d = probe.diag
    return {
        "minutes": minutes,
        "utterances": utterances,
        "audio_seconds": round(utterances * len(x) / SR, 1),
        "messages": len(probe.recv),
        "rate_hz": round(arrival_rate_hz(probe.recv, probe.stamps, FPS), 3),
        "late_chunks": _diag_int(d, "mpc_filter", "late_chunks"),
        "dropped_chunks": _diag_int(d, "generator", "missing_chunks") + _diag_int(d, "mpc_filter", "rejected_chunks"),
        "samples": len(samples),
        "nodes": node_figures(samples),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m robogesture_nodes.soak", description=__doc__.split("\n")[0])
    ap.add_argument("--run-dir", required=True, type=Path, help="the running graph's run folder (pids)")
    ap.add_argument("--audio", required=True, type=Path)
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--gap", type=float, default=1.5, help="s of silence between repetitions")
    ap.add_argument("--sample", type=float, default=30.0, help="s between process samples")
    ap.add_argument("--out", required=True, type=Path, help="soak.json")
    args = ap.parse_args(argv)
    if not args.audio.is_file() or args.minutes <= 0:
        print("soak: need an existing --audio file and --minutes > 0", file=sys.stderr)
        return 2
    result = run(args.run_dir, args.audio, args.minutes, args.gap, args.sample, log=lambda m: print(m, file=sys.stderr))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps({k: v for k, v in result.items() if k != "nodes"}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
