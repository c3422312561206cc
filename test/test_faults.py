"""scripts/graph.sh faults, its short variant: a hung tokenizer (killed and restarted by the supervisor:
it joins the utterance in flight), a killed generator, a hung mpc_filter and an e-stop in a
running sim graph, judged from outside (the whole set runs by hand: reports/reliability.md)."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

pytestmark = [pytest.mark.ros, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[1]
SR = 16000


def test_faults_are_detected_and_recovered_within_the_caps(tmp_path, tiny_gesture_model):
    from robogesture.audio import tts
    from robogesture.audio.resample import resample
    from robogesture_nodes import faults

    u = tts.synthesize("Hello there, I wave my hands.", engine="espeak")
    wav = tmp_path / "speech.wav"
    sf.write(wav, resample(u.samples, u.sample_rate, SR).astype(np.float32), SR)
    out = tmp_path / "faults"
    args = [
        "bash",
        str(REPO / "scripts" / "graph.sh"),
        "faults",
        "--audio",
        str(wav),
        "--out",
        str(out),
        "--only",
        "tokenizer:hang,generator:kill,mpc_filter:hang,estop",
        "--set",
        f"aligner:checkpoint:={tiny_gesture_model['aligner']}",
        "--set",
        f"generator:checkpoint:={tiny_gesture_model['generator']}",
    ]
    env = {**os.environ, "ROBOGESTURE_STATE_DIR": str(tmp_path / "state")}
    res = subprocess.run(args, capture_output=True, text=True, timeout=600, env=env)
    report = json.loads((out / "faults.json").read_text())
    for f in report["faults"]:
        print("fault:", f)
    assert [(f["node"], f["fault"]) for f in report["faults"]] == [
        ("tokenizer", "hang"),
        ("generator", "kill"),
        ("mpc_filter", "hang"),
        ("g1_bridge", "estop"),
    ]
    speech_s = sf.info(wav).duration
    supervisor_log = (out / "graph" / "supervisor.log").read_text()
    for f in report["faults"]:
        assert f["detected_s"] is not None and f["detected_s"] >= 0, f
        assert f["limit_violations"] == 0 and f["max_velocity"] <= 1.001 and f["max_acceleration"] <= 1.001, f
        # back with the next utterance: faults.json judges 5 s; here headroom for a machine twice as
        # slow, and for one restart that came back deaf (Fast DDS, docs/GRAPH.md): that node leaves and
        # is restarted, which the supervisor logs, and costs the stream up to LEFT_GRAPH_COST_S more
        bound = 2 * (5.0 + speech_s)
        if f["left_graph"]:
            assert all(f"{n} left the graph" in supervisor_log for n in f["left_graph"]), supervisor_log
            bound += 2 * faults.LEFT_GRAPH_COST_S
        assert f["recovered_s"] is not None and f["recovered_s"] <= bound, (f, supervisor_log[-3000:])
    estop = report["faults"][-1]
    assert estop["held"] and estop["detected_by"] == "hold" and estop["ok"]
    assert res.returncode == (0 if report["all_ok"] else 1), res.stderr[-2000:]
