"""scripts/soak.sh, its short variant: the sim graph on looping speech for one minute, judged from outside."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[1]
FPS = 30.0
DELAY = 3.5  # s of playout delay on every node: headroom for a loaded machine (the soak judges rate, not latency)


def test_one_minute_soak_writes_its_figures(tmp_path, tiny_gesture_model):
    out = tmp_path / "soak"
    sets = [
        f"aligner:checkpoint:={tiny_gesture_model['aligner']}",
        f"generator:checkpoint:={tiny_gesture_model['generator']}",
        *[f"{n}:playout_delay:={DELAY}" for n in ("mpc_filter", "generator", "tokenizer")],
    ]
    args = ["bash", str(REPO / "scripts" / "soak.sh"), "--minutes", "1", "--out", str(out)]
    for kv in sets:
        args += ["--set", kv]
    env = {**os.environ, "ROBOGESTURE_STATE_DIR": str(tmp_path / "state")}
    res = subprocess.run(args, capture_output=True, text=True, timeout=400, env=env)
    assert res.returncode == 0, res.stderr[-3000:]
    soak = json.loads((out / "soak.json").read_text())
    print("soak:", {k: v for k, v in soak.items() if k != "nodes"})
    assert {"messages", "rate_hz", "late_chunks", "dropped_chunks", "nodes"} <= set(soak)
    assert soak["utterances"] >= 5 and soak["samples"] >= 2
    # every second of speech became 30 frames (one chunk of slack per utterance: the last is partial)
    assert abs(soak["messages"] - FPS * soak["audio_seconds"]) <= FPS * soak["utterances"]
    assert abs(soak["rate_hz"] - FPS) <= 1.5  # mean arrival rate; headroom for a loaded machine
    assert soak["dropped_chunks"] == 0
    nodes = soak["nodes"]
    assert {"sim", "g1_bridge", "mpc_filter", "generator", "aligner", "tokenizer", "recorder"} <= set(nodes)
    for name, fig in nodes.items():
        assert fig["rss_start_mb"] > 10 and fig["rss_end_mb"] > 10 and fig["cpu_percent"] >= 0, (name, fig)
        assert not fig["restarted"], name
    assert not (out / "graph" / "supervisor.pid").exists()  # the graph was stopped
