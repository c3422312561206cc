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
    for f in report["faults"]:
        assert f["detected_s"] is not None and f["detected_s"] >= 0, f
        assert f["limit_violations"] == 0 and f["max_velocity"] <= 1.001 and f["max_acceleration"] <= 1.001, f
        # back with the next utterance: faults.json judges 5 s; here headroom for a machine twice as slow
        assert f["recovered_s"] is not None and f["recovered_s"] <= 2 * (5.0 + speech_s), f
    estop = report["faults"][-1]
    assert estop["held"] and estop["detected_by"] == "hold" and estop["ok"]
    assert res.returncode == (0 if report["all_ok"] else 1), res.stderr[-2000:]
