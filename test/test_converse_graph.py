"""The interactive loop as real processes: listener -> responder -> speaker -> gesture graph.

1. the responder node alone: tagged replies to utterances, "say it again" to unintelligible ones
   (at most max_repeat_prompts in a row, then silence), broken input ignored and counted;
2. the speaker node alone: a reply becomes AudioChunks on /audio/input (one utterance, stamps
   contiguous per sentence, end_of_utterance on the last block) and /dialogue/speech events;
2b. the listener node alone on a file (noise, then a question): the question comes out on
   /dialogue/utterance once, its end of speech where it is in the file on the timeline the file
   started at, after T_idle of the file had played (real time); the noise gets nothing;
3. `graph.sh up --profile converse --listen FILE.wav` with the whole graph (MuJoCo sim, tiny
   aligner + generator trained here): the WAV, made here with espeak-ng, holds a burst of noise and
   then a spoken question. The noise gets no reply; the question's recognized text, the tagged reply
   and /robot/joint_cmd frames for the spoken reply come out, in that order. The responder is
   pointed at a chat endpoint that is down, so the reply is the embedded fallback, logged.

The end-to-end latency (end of the user's speech -> first /robot/joint_cmd frame) is printed and
written to $ROBOGESTURE_LATENCY_JSON when set (reports/latency.md); never asserted.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
import torch

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from robogesture.audio import tts
from robogesture.audio.resample import resample
from robogesture.dialogue.responder import TAGS
from robogesture.robot import RobotConfig
from robogesture_msgs.msg import AudioChunk
from robogesture_nodes import dialogue_topics as dt
from robogesture_nodes.common import QOS_DIAGNOSTICS, QOS_JOINT_CMD, diagnostic_values, sub_qos, to_sec

pytestmark = [pytest.mark.ros, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[1]
GRAPH = REPO / "scripts" / "graph.sh"
SR = 16000
FPS = 30.0
# s, set on every node that uses it (config: 1.5 s). Measured need here: p99 1.7 s (the 1 s chunk + TTS, ASR and the
# chain sharing 2 cores); headroom for a machine twice as slow
PLAYOUT = 3.5
# s, the replies' own delay ahead of real time (the profile's default is measured for the shipped models: see
# reports/latency.md); the tiny test models' first chunk needs less, this is headroom for a machine twice as slow
AHEAD = 1.2
# config/graph.yaml's converse profile: nodes started below the others in CPU priority (the rest at 0)
NICE_OF = {"sim": 10, "recorder": 10, "aligner": 0, "generator": 0, "tokenizer": 0, "g1_bridge": 0}
torch.set_num_threads(1)


class Probe(Node):
    """Publishes into and records the dialogue topics, /audio/input, /robot/joint_cmd and /diagnostics."""

    def __init__(self) -> None:
        super().__init__("converse_probe")
        self.got: dict[str, list[tuple[float, dict]]] = {t: [] for t in (dt.UTTERANCE, dt.REPLY, dt.STYLE, dt.SPEECH)}
        self.audio: list[AudioChunk] = []
        self.cmd: list[tuple[float, float, np.ndarray]] = []  # (ROS receipt time, stamp, q)
        self.diag: dict[str, dict[str, str]] = {}
        self.utt_pub = self.create_publisher(String, dt.UTTERANCE, dt.QOS_DIALOGUE)
        self.reply_pub = self.create_publisher(String, dt.REPLY, dt.QOS_DIALOGUE)
        for topic in self.got:
            self.create_subscription(String, topic, lambda m, t=topic: self._on_dialogue(t, m), dt.QOS_DIALOGUE)
        self.create_subscription(AudioChunk, "/audio/input", self.audio.append, sub_qos("/audio/chunk"))
        self.create_subscription(
            JointState,
            "/robot/joint_cmd",
            lambda m: self.cmd.append((self.now(), to_sec(m.header.stamp), np.array(m.position))),
            QOS_JOINT_CMD,
        )
        self.create_subscription(
            DiagnosticArray,
            "/diagnostics",
            lambda m: self.diag.update({s.name: diagnostic_values(s) for s in m.status}),
            QOS_DIAGNOSTICS,
        )

    def _on_dialogue(self, topic: str, msg: String) -> None:
        try:
            self.got[topic].append((self.now(), dt.from_msg(msg)))
        except ValueError:  # the broken input this probe sends itself
            pass

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def wait_for(self, cond, timeout: float, what: str, proc=None) -> None:
        deadline = time.monotonic() + timeout
        while not cond():
            assert proc is None or proc.poll() is None, f"the node exited (rc {proc.returncode}) waiting for {what}"
            assert time.monotonic() < deadline, f"timed out after {timeout} s waiting for {what}"
            rclpy.spin_once(self, timeout_sec=0.01)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(self, timeout_sec=0.01)

    def payloads(self, topic: str) -> list[dict]:
        return [p for _, p in self.got[topic]]

    def handshake(self, pub, payload: dict, topic: str, proc, timeout: float = 30, settle: float = 0.5) -> None:
        """Publish ``payload`` until something comes back on ``topic`` (discovery has finished both
        ways), then forget what was recorded."""
        deadline = time.monotonic() + timeout
        while not self.got[topic]:
            assert proc.poll() is None, f"the node exited (rc {proc.returncode})"
            assert time.monotonic() < deadline, f"no answer on {topic} after {timeout} s"
            pub.publish(dt.to_msg(payload))
            self.spin_for(1.0)
        self.spin_for(settle)  # the rest of the answer to the handshake
        for v in self.got.values():
            v.clear()
        self.audio.clear()


@pytest.fixture
def probe():
    rclpy.init()
    node = Probe()
    yield node
    node.destroy_node()
    rclpy.try_shutdown()


# ------------------------------------------------------------------------------------------ single nodes


def test_responder_node_replies_asks_again_and_then_stays_quiet(launch_node, probe):
    proc = launch_node(
        "robogesture_nodes", "responder", "-p", "max_repeat_prompts:=2", params=REPO / "config" / "responder.yaml"
    )
    probe.wait_for(
        lambda: probe.utt_pub.get_subscription_count() >= 1 and probe.count_publishers(dt.REPLY) >= 1,
        30,
        "the responder",
        proc,
    )

    probe.handshake(probe.utt_pub, {"utterance_id": "warmup", "text": "hello", "status": "ok"}, dt.REPLY, proc)

    def say(uid: str, text: str, status: str = "ok") -> None:
        probe.utt_pub.publish(
            dt.to_msg({"utterance_id": uid, "text": text, "status": status, "t_speech_end": probe.now()})
        )

    say("u1", "Hello robot, nice to meet you!")
    probe.wait_for(lambda: len(probe.got[dt.REPLY]) >= 1, 10, "the first reply", proc)
    probe.utt_pub.publish(String(data="this is not json"))
    probe.utt_pub.publish(String(data="[1, 2]"))
    for k in range(4):
        say(f"mumble{k}", "hm blr", "unintelligible")
        probe.spin_for(0.3)  # one at a time: the responder answers the newest of a pile-up
    say("u2", "Thank you so much")
    probe.wait_for(
        lambda: any(r["utterance_id"] == "u2" for r in probe.payloads(dt.REPLY)), 10, "the reply to u2", proc
    )
    probe.wait_for(
        lambda: (
            len(probe.got[dt.STYLE]) >= len(probe.got[dt.REPLY])
            and "responder" in probe.diag
            and int(probe.diag["responder"]["bad_input"]) >= 2
            and int(probe.diag["responder"]["silent"]) >= 2
        ),
        10,
        "styles and diagnostics",
        proc,
    )
    replies = probe.payloads(dt.REPLY)
    assert [r["utterance_id"] for r in replies] == ["u1", "mumble0", "mumble1", "u2"]  # mumble2, 3: silence
    assert [r["intent"] for r in replies] == ["greeting", "unintelligible", "unintelligible", "thanks"]
    for r in replies:
        assert r["tag"] in TAGS and r["text"] and r["tagged"] == f"[{r['tag']}] {r['text']}"
        assert r["backend"] == "embedded" and r["amplitude"] > 0 and r["tempo"] > 0
    assert replies[1]["text"] != replies[2]["text"]  # asking again in other words
    styles = probe.payloads(dt.STYLE)
    assert [(s["reply_id"], s["tag"]) for s in styles] == [(r["reply_id"], r["tag"]) for r in replies]
    d = probe.diag["responder"]
    assert int(d["silent"]) == 2 and int(d["replies"]) >= 4


def test_speaker_node_streams_a_reply_sentence_by_sentence(launch_node, probe):
    proc = launch_node(
        "robogesture_nodes",
        "speaker",
        "-p",
        "tts_engine:=espeak",
        "-p",
        f"playout_delay:={PLAYOUT}",
        params=REPO / "config" / "speaker.yaml",
    )
    probe.wait_for(
        lambda: probe.reply_pub.get_subscription_count() >= 1 and probe.count_publishers("/audio/input") >= 1,
        60,
        "the speaker",
        proc,
    )
    probe.handshake(probe.reply_pub, {"reply_id": "warmup", "tag": "chat", "text": "Hi."}, dt.SPEECH, proc, settle=3.0)
    text = "Let me check. Ah, yes! It is the third one from the left, right next to the blue binder."
    t_sent = probe.now()
    probe.reply_pub.publish(dt.to_msg({"reply_id": "reply#7", "tag": "chat", "text": text, "tempo": 1.0}))
    probe.wait_for(
        lambda: any(p["event"] == "end" for p in probe.payloads(dt.SPEECH)), 30, "the end of the reply", proc
    )
    probe.wait_for(lambda: probe.audio and probe.audio[-1].end_of_utterance, 5, "the last block", proc)
    ev = probe.payloads(dt.SPEECH)
    assert [e["event"] for e in ev] == ["start", "sentence", "sentence", "end"]
    assert [e.get("sentence") for e in ev[:3]] == [0, 1, 2]
    # each sentence's words, on the audio timeline (the aligner's text semantics reads them)
    spoken = [w[0] for e in ev[:3] for w in e["words"]]
    assert [re.sub(r"[^a-z]", "", w.lower()) for w in spoken] == re.findall(r"[a-z]+", text.lower())
    for e, nxt in zip(ev[:3], [*ev[1:3], None]):
        t = np.array([w[1:] for w in e["words"]])
        assert np.all(t[:, 1] >= t[:, 0]) and np.all(np.diff(t[:, 0]) >= 0) and t[0, 0] >= e["t_audio_start"] - 1e-3
        if nxt is not None:
            assert t[-1, 1] <= nxt["t_audio_start"] + 1e-3
    chunks = probe.audio
    assert {c.utterance_id for c in chunks} == {"reply#7"} and [c.seq for c in chunks] == list(range(len(chunks)))
    assert sum(c.end_of_utterance for c in chunks) == 1 and chunks[-1].end_of_utterance
    stamps = np.array([to_sec(c.header.stamp) for c in chunks])
    durs = np.array([len(c.samples) / c.sample_rate for c in chunks])
    assert stamps[0] == pytest.approx(ev[0]["t_audio_start"], abs=1e-6) and stamps[0] >= t_sent
    # contiguous inside a sentence; a sentence starts at least sentence_gap after the previous one
    steps = stamps[1:] - (stamps[:-1] + durs[:-1])
    assert np.all(steps > -1e-6)
    assert np.sum(steps > 1e-3) == 2 and np.all(steps[steps > 1e-3] >= 0.15 - 1e-6)
    x = np.concatenate([np.asarray(c.samples, np.float32) for c in chunks])
    assert np.all(np.isfinite(x)) and np.abs(x).max() > 0.05
    assert ev[-1]["speaking_until"] == pytest.approx(stamps[-1] + durs[-1] + PLAYOUT + 0.3, abs=0.05)
    # a reply without words, and broken input: nothing spoken, nothing stalls
    n = len(chunks)
    probe.reply_pub.publish(dt.to_msg({"reply_id": "reply#8", "tag": "chat", "text": "  ...  "}))
    probe.reply_pub.publish(String(data="{]"))
    probe.reply_pub.publish(dt.to_msg({"reply_id": "reply#9", "tag": "warm", "text": "Okay!"}))
    probe.wait_for(lambda: sum(p["event"] == "end" for p in probe.payloads(dt.SPEECH)) >= 2, 30, "reply#9", proc)
    assert {c.utterance_id for c in probe.audio[n:]} == {"reply#9"}
    probe.wait_for(lambda: "speaker" in probe.diag and int(probe.diag["speaker"]["bad_input"]) == 1, 10, "diagnostics")
    # reply#9's "end" event can come before its last audio block: count reply#10's blocks after that one
    probe.wait_for(lambda: probe.audio[-1].end_of_utterance, 5, "reply#9's last block", proc)
    # the speaker starved for 2.5 s in the middle of a reply (SIGSTOP): the reply stays one utterance,
    # its stamps contiguous but for the sentence gaps, the lost time filled with silence
    n, n_end = len(probe.audio), sum(p["event"] == "end" for p in probe.payloads(dt.SPEECH))
    fill0, late0 = float(probe.diag["speaker"]["silence_fill_s"]), int(probe.diag["speaker"]["late_sentences"])
    probe.reply_pub.publish(
        dt.to_msg({"reply_id": "reply#10", "tag": "chat", "text": "Let me check that for you, in the drawer. Left."})
    )
    probe.wait_for(
        lambda: any(p["event"] == "start" and p["reply_id"] == "reply#10" for p in probe.payloads(dt.SPEECH)),
        30,
        "reply#10 starts",
        proc,
    )
    probe.spin_for(1.0)  # the second sentence is made meanwhile
    proc.send_signal(signal.SIGSTOP)
    probe.spin_for(2.5)
    proc.send_signal(signal.SIGCONT)
    probe.wait_for(
        lambda: sum(p["event"] == "end" for p in probe.payloads(dt.SPEECH)) > n_end, 30, "reply#10 ends", proc
    )
    probe.wait_for(lambda: probe.audio[-1].end_of_utterance, 5, "reply#10's last block", proc)
    chunks = probe.audio[n:]
    assert {c.utterance_id for c in chunks} == {"reply#10"} and [c.seq for c in chunks] == list(range(len(chunks)))
    stamps = np.array([to_sec(c.header.stamp) for c in chunks])
    durs = np.array([len(c.samples) / c.sample_rate for c in chunks])
    steps = stamps[1:] - (stamps[:-1] + durs[:-1])
    assert np.all(steps > -1e-6) and np.all(steps <= 0.15 + 1e-3), steps.max()
    probe.wait_for(lambda: float(probe.diag["speaker"]["silence_fill_s"]) >= fill0 + 0.5, 10, "the silence fill", proc)
    assert int(probe.diag["speaker"]["late_sentences"]) > late0


# ------------------------------------------------------------------------------------------ the graph


@pytest.fixture(scope="module")
def model(tiny_gesture_model):
    """The tiny aligner + generator of conftest (fast to load; the motion is not what this test checks)."""
    return [
        f"aligner:checkpoint:={tiny_gesture_model['aligner']}",
        f"generator:checkpoint:={tiny_gesture_model['generator']}",
    ]


@pytest.fixture(scope="module")
def question_wav(tmp_path_factory) -> tuple[Path, float]:
    """Noise (1 s), silence, then "Hello robot, can you help me find my keys?" (espeak-ng); the speech end."""
    u = tts.synthesize("Hello robot, can you help me find my keys?", engine="espeak", voice="en-us")
    q = resample(u.samples, u.sample_rate, SR).astype(np.float32)
    rng = np.random.default_rng(0)
    noise = (0.05 * rng.standard_normal(SR)).astype(np.float32)
    x = np.concatenate(
        [np.zeros(SR // 2, np.float32), noise, np.zeros(SR, np.float32), q, np.zeros(int(1.5 * SR), np.float32)]
    )
    x += (1e-4 * rng.standard_normal(x.size)).astype(np.float32)
    frame = 320
    e = 10 * np.log10(np.mean(q[: len(q) // frame * frame].reshape(-1, frame) ** 2, axis=1) + 1e-12)
    speech_end = 2.5 + (np.nonzero(e > -45)[0][-1] + 1) * frame / SR  # in the file
    path = tmp_path_factory.mktemp("question") / "question.wav"
    sf.write(path, x, SR, subtype="PCM_16")
    return path, speech_end


def test_listener_node_hears_a_question_in_a_file(launch_node, probe, question_wav):
    wav, speech_end_in_file = question_wav
    proc = launch_node(
        "robogesture_nodes",
        "listener",
        "-p",
        "source:=file",
        "-p",
        f"audio_path:={wav}",
        "-p",
        "wait_for_subscribers:=1",
        params=REPO / "config" / "listener.yaml",
    )
    probe.wait_for(
        lambda: (
            probe.diag.get("listener", {}).get("state") == "done"
            and probe.got[dt.UTTERANCE]
            and probe.diag["listener"]["recognizing"] == "false"
            and probe.diag["listener"]["queued"] == "0"
        ),
        120,
        "the file heard and recognized",
        proc,
    )
    probe.spin_for(1.5)  # one more report, and anything else that would come (it must not)
    lst = probe.diag["listener"]
    assert len(probe.got[dt.UTTERANCE]) == 1, probe.got[dt.UTTERANCE]
    u = probe.payloads(dt.UTTERANCE)[0]
    assert u["status"] == "ok" and {"help", "find", "keys"} <= set(re.findall(r"[a-z]+", u["text"].lower())), u
    # the noise: heard, not published
    assert int(lst["no_speech"]) + int(lst["dropped_short"]) >= 1 and int(lst["published"]) == 1, lst
    # the file's timeline starts at file_t0 (ROS time); played in real time, the end of speech is
    # decided once T_idle of the file has played (at once, it would be published before that time)
    t0 = float(lst["file_t0"])
    assert u["t_speech_end"] == pytest.approx(t0 + speech_end_in_file, abs=0.05), (u, t0)
    assert u["t_endpoint"] == pytest.approx(u["t_speech_end"] + 0.5, abs=0.03)
    # recognition started speculatively during T_idle (speculate_s 0.15), published after the endpoint
    assert u["t_speech_end"] + 0.15 - 0.03 <= u["t_asr_start"] < u["t_endpoint"], u
    assert u["t_published"] >= u["t_endpoint"] and int(lst["speculative_used"]) >= 1, lst  # (the noise too)
    assert lst["source"] == "file" and int(lst["rejected_chunks"]) == 0 and proc.poll() is None


def test_question_in_tagged_reply_and_gestures_out(tmp_path, model, question_wav, probe):
    wav, speech_end_in_file = question_wav
    run = tmp_path / "run"
    sets = [a for kv in model for a in ("--set", kv)]
    cmd = [
        "bash",
        str(GRAPH),
        "up",
        "--profile",
        "converse",
        "--listen",
        str(wav),
        "--run-dir",
        str(run),
        *sets,
        "--set",
        "listener:wait_for_subscribers:=2",  # the responder and this probe
        "--set",
        "responder:backend:=chat_endpoint",
        "--set",
        "responder:endpoint_url:=http://127.0.0.1:9/v1",
        "--set",
        f"recorder:output:={tmp_path / 'bag'}",
        "--set",
        "speaker:ahead_delay:=0",  # the live path: real-time pace, the fixed delay (the command test: ahead)
        *[
            a
            for n in ("mpc_filter", "generator", "tokenizer", "speaker")
            for a in ("--set", f"{n}:playout_delay:={PLAYOUT}")
        ],
    ]
    up = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=os.environ.copy())
    try:
        assert up.returncode == 0, up.stderr[-3000:] + (run / "supervisor.log").read_text()[-3000:]
        # the profile's nice: the stand-in robot and the logger give way to the model nodes
        ours = os.getpriority(os.PRIO_PROCESS, 0)
        nice = {n: os.getpriority(os.PRIO_PROCESS, int((run / f"{n}.pid").read_text())) - ours for n in NICE_OF}
        assert nice == NICE_OF, nice
        listener_log = run / "logs" / "listener.log"
        probe.wait_for(
            lambda: probe.got[dt.SPEECH] and any(p["event"] == "end" for p in probe.payloads(dt.SPEECH)),
            90,
            "the spoken reply",
        )
        end = next(p for p in probe.payloads(dt.SPEECH) if p["event"] == "end")
        probe.wait_for(
            lambda: probe.cmd and probe.cmd[-1][1] >= end["t_audio_end"] + PLAYOUT - 1.5 / FPS,
            30,
            "/robot/joint_cmd up to the end of the reply",
        )
        probe.spin_for(2.0)  # anything else that would come (it must not)
        probe.wait_for(lambda: probe.diag.get("listener", {}).get("state") == "done", 10, "the listener's diagnostics")
        lst = probe.diag["listener"]
        utts, replies = probe.got[dt.UTTERANCE], probe.got[dt.REPLY]

        # the noise: heard, not answered
        assert int(lst["no_speech"]) + int(lst["dropped_short"]) >= 1, lst
        assert "no speech recognized" in listener_log.read_text() or int(lst["dropped_short"]) >= 1
        # the question: recognized, answered once, in a tagged reply
        assert len(utts) == 1 and len(replies) == 1, (utts, replies)
        (_, u), (_, r) = utts[0], replies[0]
        words = set(re.findall(r"[a-z]+", u["text"].lower()))
        assert u["status"] == "ok" and {"help", "find", "keys"} <= words, u
        assert r["utterance_id"] == u["utterance_id"] and r["tag"] in TAGS and r["intent"] in ("find", "help")
        assert r["backend"] == "embedded" and "URLError" in r["fallback"]  # the endpoint was down
        assert "chat endpoint failed" in (run / "logs" / "responder.log").read_text()
        # the end of speech the listener found is the one in the file (timeline: stream start + file time)
        t_stream_start = u["t_speech_end"] - speech_end_in_file
        assert u["t_endpoint"] == pytest.approx(u["t_speech_end"] + 0.5, abs=0.03)
        # in order: text, reply, speech, gestures
        ev = probe.payloads(dt.SPEECH)
        start = ev[0]
        assert start["event"] == "start" and start["reply_id"] == r["reply_id"]
        assert u["t_speech_end"] < u["t_endpoint"] <= u["t_published"] <= r["t_received"] <= r["t_published"]
        assert r["t_published"] <= start["t_audio_start"] <= start["t_published"]
        reply_cmd = [c for c in probe.cmd if c[1] >= start["t_audio_start"] + PLAYOUT - 0.5 / FPS]
        assert len(reply_cmd) == len(probe.cmd), "joint commands before the reply's speech"
        first = probe.cmd[0]
        assert first[0] > start["t_published"] and first[1] == pytest.approx(
            start["t_audio_start"] + PLAYOUT, abs=1.5 / FPS
        )
        stamps = np.array([c[1] for c in probe.cmd])
        assert np.all(np.diff(stamps) > 0)
        audio_s = end["t_audio_end"] - start["t_audio_start"]
        mpc = probe.diag.get("mpc_filter", {})
        assert abs(len(probe.cmd) - FPS * audio_s) <= FPS, (
            len(probe.cmd),
            audio_s,
            {k: v for k, v in mpc.items() if "late" in k or "playout" in k},
        )
        cfg = RobotConfig.load()
        q = np.stack([c[2] for c in probe.cmd])
        assert np.all(np.isfinite(q)) and np.all(q >= cfg.lower - 1e-6) and np.all(q <= cfg.upper + 1e-6)
        # the reply's audio reached the tokenizer as one utterance
        assert probe.diag["tokenizer"]["state"] == "listening" and int(probe.diag["tokenizer"]["frames_published"]) > 0
        # ... and the generator moved it in the reply tag's style
        g = probe.diag["generator"]
        assert g["utterance_id"] == r["reply_id"] and g["style_tag"] == r["tag"], g
        assert float(g["style_amplitude"]) == pytest.approx(r["amplitude"]) and int(g["styled_utterances"]) == 1, repr(
            (g, probe.diag.get("tokenizer"), probe.diag.get("aligner"))
        )

        lat = {
            "speech_end_to_text_s": u["t_published"] - u["t_speech_end"],
            "asr_compute_s": u["asr_s"],
            "responder_s": r["responder_s"],
            "text_to_reply_s": r["t_published"] - u["t_published"],
            "reply_to_first_audio_s": start["t_audio_start"] - r["t_published"],
            "tts_first_sentence_s": start["tts_s"],
            "speech_end_to_first_audio_s": start["t_audio_start"] - u["t_speech_end"],
            "playout_delay_s": PLAYOUT,
            "speech_end_to_first_joint_cmd_s": first[0] - u["t_speech_end"],
            "first_joint_cmd_lateness_s": first[0] - first[1],
            "reply_audio_s": audio_s,
            "joint_cmd_frames": len(probe.cmd),
            "stream_start": t_stream_start,
            "text": u["text"],
            "reply": r["tagged"],
        }
        print("converse latency:", json.dumps(lat, indent=1))
        if os.environ.get("ROBOGESTURE_LATENCY_JSON"):
            Path(os.environ["ROBOGESTURE_LATENCY_JSON"]).write_text(json.dumps(lat, indent=1) + "\n")
        assert lat["speech_end_to_first_joint_cmd_s"] >= 0.5 + PLAYOUT  # T_idle and the playout delay, causally
    finally:
        down = subprocess.run(
            ["bash", str(GRAPH), "down", "--run-dir", str(run)],
            capture_output=True,
            text=True,
            timeout=60,
            env=os.environ.copy(),
        )
        assert down.returncode == 0, down.stderr
    assert not list(run.glob("*.pid"))


@pytest.fixture(scope="module")
def two_turns_wav(tmp_path_factory) -> Path:
    """Two questions (espeak-ng), 4 s apart: two turns of a conversation."""
    rng = np.random.default_rng(1)
    parts = [np.zeros(SR // 2, np.float32)]
    for text in ("Hello robot, can you help me find my keys?", "Thank you so much. Goodbye!"):
        u = tts.synthesize(text, engine="espeak", voice="en-us")
        parts += [resample(u.samples, u.sample_rate, SR).astype(np.float32), np.zeros(4 * SR, np.float32)]
    x = np.concatenate(parts)
    x += (1e-4 * rng.standard_normal(x.size)).astype(np.float32)
    path = tmp_path_factory.mktemp("two_turns") / "two_turns.wav"
    sf.write(path, x, SR, subtype="PCM_16")
    return path


def violation_details(bag: Path) -> list[dict]:
    """Where the commanded frames break a limit (for the failure message): per stretch of frames."""
    from robogesture.demo_summary import _stretches, commanded_frames, read_bag
    from robogesture.safety.metrics import limit_violations

    cfg = RobotConfig.load()
    data = read_bag(bag)
    Q, st = commanded_frames(data, list(cfg.ros_joint_names)), np.asarray(data.cmd_stamp)
    out = []
    for s in _stretches(st, cfg.fps):
        lv = limit_violations(Q[s], cfg, stamps=st[s])
        if lv.total:
            step = np.abs(np.diff(Q[s], axis=0))
            k, j = (
                np.unravel_index(int(np.argmax(step - cfg.vel_limit * np.diff(st[s])[:, None])), step.shape)
                if len(step)
                else (0, 0)
            )
            out.append(
                {
                    "frames": [s.start, s.stop],
                    "position": lv.position,
                    "velocity": lv.velocity,
                    "max_position_excess": lv.max_position_excess,
                    "max_velocity_excess": lv.max_velocity_excess,
                    "worst_step": [
                        cfg.joint_names[j],
                        int(s.start + k),
                        float(st[s][k + 1] - st[s][k]) if len(step) else 0.0,
                    ],
                }
            )
    return out


def test_converse_command_writes_turns_video_and_bag(tmp_path, model, two_turns_wav):
    """`graph.sh converse --listen FILE --out DIR`: the whole converse graph on a recording, then
    DIR/summary.json (one turn per question, consistent with the bag), DIR/converse.mp4, DIR/bag."""
    from rosbags.highlevel import AnyReader

    from robogesture.gestures.library import load_library

    out = tmp_path / "conv"
    sets = [a for kv in model for a in ("--set", kv)]
    delay = [
        a
        for n in ("mpc_filter", "generator", "tokenizer", "speaker")
        for a in ("--set", f"{n}:playout_delay:={PLAYOUT}")
    ]
    delay += ["--set", "mpc_filter:adaptive_playout:=false"]  # the second reply keeps the headroom too
    # the replies go ahead of real time (the profile's default), with headroom for a slow machine
    delay += ["--set", f"speaker:ahead_delay:={AHEAD}"]
    res = subprocess.run(
        ["bash", str(GRAPH), "converse", "--listen", str(two_turns_wav), "--out", str(out), *sets, *delay],
        capture_output=True,
        text=True,
        timeout=400,
        env=os.environ.copy(),
    )
    assert res.returncode == 0, res.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) == {
        "turns",
        "latency_s",
        "joint_cmd_rate_hz",
        "limit_violations",
        "collision_frames",
        "late_chunks",
        "word_sync_max_s",
    }
    turns = summary["turns"]
    with AnyReader([out / "bag"]) as reader:
        conns = {c.topic: c for c in reader.connections}
        payloads = {
            t: [json.loads(reader.deserialize(raw, c.msgtype).data) for c, _, raw in reader.messages([c])]
            for t, c in conns.items()
            if t in (dt.UTTERANCE, dt.REPLY)
        }
        n_cmd = conns["/robot/joint_cmd"].msgcount
    utts, replies = payloads[dt.UTTERANCE], payloads[dt.REPLY]
    assert len(turns) == len(utts) == 2 and len(replies) == 2, (turns, utts)
    assert {"help", "keys"} <= set(re.findall(r"[a-z]+", turns[0]["user_text"].lower()))
    assert "goodbye" in turns[1]["user_text"].lower() or "thank" in turns[1]["user_text"].lower()
    names = set(load_library().names)
    for turn, u, r in zip(turns, utts, replies):
        assert turn["user_text"] == u["text"] and turn["reply_text"] == r["text"] and turn["reply_tag"] == r["tag"]
        assert turn["t_user_end"] == pytest.approx(u["t_speech_end"])
        assert turn["t_user_end"] < turn["t_first_reply_audio"] <= turn["t_first_motion"] + 1.5 / FPS
        assert turn["playout_delay_s"] == pytest.approx(AHEAD)  # the reply's own, not the live path's
        # every word as heard has a motion frame commanded with it (within half a frame), unless late
        assert turn["word_sync_max_s"] <= 0.5 / FPS + 1e-3 or summary["late_chunks"] > 0, turn
        # in sync: the reply's first frame plays with its first audio, unless the chain was late (counted
        # by the filter, which then drops the frames already past: CI once saw 2 frames dropped)
        lag = turn["t_first_motion"] - turn["t_first_reply_audio"]
        assert abs(lag) <= 1.5 / FPS or (summary["late_chunks"] > 0 and lag < 0.5), (lag, summary["late_chunks"])
        assert all(t["class"] in names and np.isfinite(t["t"]) for t in turn["triggers"])
        assert set(turn["gesture_hits"]) <= {t["class"] for t in turn["triggers"]}
    lat = [t["t_first_motion"] - t["t_user_end"] for t in turns]
    assert summary["latency_s"]["median"] == pytest.approx(np.median(lat)) and summary["latency_s"][
        "max"
    ] == pytest.approx(max(lat))
    assert abs(summary["joint_cmd_rate_hz"] - FPS) <= 1.5 and n_cmd > 0  # mean arrival rate; headroom
    if summary["limit_violations"]:
        print("violations:", json.dumps(violation_details(out / "bag")))  # in full (an assertion message is cut)
    assert summary["limit_violations"] == 0 and summary["collision_frames"] == 0
    import imageio_ffmpeg

    probe = subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(out / "converse.mp4")],
        capture_output=True,
        text=True,
    )
    assert "Video: h264" in probe.stderr and "Audio: aac" in probe.stderr, probe.stderr
    n_frames, _ = imageio_ffmpeg.count_frames_and_secs(str(out / "converse.mp4"))
    assert n_frames >= FPS * sf.info(two_turns_wav).duration  # the recording, then the last reply
    assert not list((out / "graph").glob("*.pid"))
