"""The installed ``tokenizer`` executable as a real process with its params file.

1. ``source: file`` on speech the test makes with espeak-ng (16 kHz float wav, not a whole number of
   frames), once per backend: one /audio/chunk per 20 ms frame and one /audio/tokens per block of
   the tokenizer (rvq_mel: every frame; whisper_rvq: 50 frames), the same codes as the offline
   tokenizer, the same samples as the file, stamps 20 ms apart on a timeline starting at the ROS time
   streaming started, end_of_utterance on the last frame, /pipeline/timing per frame.
2. ``source: topic``: the test publishes AudioChunks with a NaN block and a repeated (out-of-order)
   seq in the first utterance, then a second utterance: the NaN block is rejected with a diagnostic
   (and replaced by silence: the stream goes on), the repeat is dropped, and the second utterance's
   codes are those of a fresh streaming state.
3. ``source: mic`` without such a device: reported on /diagnostics, the node stays up.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import TimeReference

from robogesture.audio import tts
from robogesture.audio.resample import resample
from robogesture.audio.tokenizer import make_tokenizer
from robogesture_msgs.msg import AudioChunk, AudioTokens
from robogesture_nodes.common import QOS_CHUNKS, QOS_DIAGNOSTICS, diagnostic_values, to_sec, to_stamp
from robogesture_nodes.pipeline_timing import QOS_TIMING

pytestmark = [pytest.mark.ros, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[1]
PARAMS = REPO / "config/tokenizer_node.yaml"
SR = 16000
FRAME = 320


@pytest.fixture(scope="module")
def tokenizer():
    return make_tokenizer()


BACKENDS = {
    "rvq_mel": "backend: rvq_mel\n",  # frame by frame
    "whisper_rvq": "backend: whisper_rvq\n",
}  # codes in 1 s blocks


class Listener(Node):
    def __init__(self) -> None:
        super().__init__("tokenizer_probe")
        self.chunks: list[AudioChunk] = []
        self.tokens: list[AudioTokens] = []
        self.timing: list[tuple[float, float]] = []  # (audio end, wall)
        self.chunk_recv: list[float] = []
        self.diag: list[dict[str, str]] = []
        self.create_subscription(AudioChunk, "/audio/chunk", self._on_chunk, QOS_CHUNKS)
        self.create_subscription(AudioTokens, "/audio/tokens", self.tokens.append, QOS_CHUNKS)
        self.create_subscription(TimeReference, "/pipeline/timing", self._on_timing, QOS_TIMING)
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, QOS_DIAGNOSTICS)
        self.input_pub = self.create_publisher(AudioChunk, "/test/audio_in", QOS_CHUNKS)

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_chunk(self, msg: AudioChunk) -> None:
        self.chunks.append(msg)
        self.chunk_recv.append(self.now())

    def _on_timing(self, msg: TimeReference) -> None:
        self.timing.append((to_sec(msg.header.stamp), to_sec(msg.time_ref)))

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name == "tokenizer":
                self.diag.append(
                    {"level": int.from_bytes(st.level, "little"), "message": st.message, **diagnostic_values(st)}
                )

    def wait_for(self, cond, timeout: float, what: str, proc=None) -> None:
        deadline = time.monotonic() + timeout
        while not cond():
            assert proc is None or proc.poll() is None, f"tokenizer exited ({proc.returncode}) waiting for {what}"
            assert time.monotonic() < deadline, f"timed out after {timeout} s waiting for {what}"
            rclpy.spin_once(self, timeout_sec=0.01)


@pytest.fixture
def listener():
    rclpy.init()
    node = Listener()
    yield node
    node.destroy_node()
    rclpy.try_shutdown()


def layout(frames: int, block: int, marker: bool) -> list[tuple[int, int, bool]]:
    """(seq, frames, end_of_utterance) of the AudioTokens for an utterance of ``frames`` frames with
    audio; ``marker``: its end came as an extra empty frame (the audio ended on a frame boundary)."""
    out = [(k * block, block, False) for k in range(frames // block)]
    rest = frames % block
    if rest:
        out.append((frames - rest, rest, True))
    elif marker:
        out.append((frames, 0, True))
    else:
        out[-1] = (out[-1][0], block, True)
    return out


def codes_of(tokens: list[AudioTokens]) -> np.ndarray:
    return np.concatenate([np.asarray(t.codes, np.int32).reshape(t.frames, t.num_codebooks) for t in tokens])


def speech_16k() -> np.ndarray:
    u = tts.synthesize("Hello there. I am streaming this sentence.", engine="espeak")
    x = resample(u.samples, u.sample_rate, SR).astype(np.float32)
    if len(x) % FRAME == 0:  # make the last frame a partial one
        x = x[:-100]
    return x


@pytest.mark.parametrize("backend", sorted(BACKENDS))
def test_file_source_streams_frames_with_the_offline_codes(launch_node, listener, tmp_path, backend):
    tok_cfg = tmp_path / "tokenizer.yaml"
    tok_cfg.write_text(BACKENDS[backend])
    tokenizer = make_tokenizer(tok_cfg)
    wav = speech_16k()
    path = tmp_path / "speech.wav"
    sf.write(str(path), wav, SR, subtype="FLOAT")
    wav = sf.read(str(path), dtype="float32")[0]  # exactly what the node reads
    n_frames = -(-len(wav) // FRAME)
    started_before = listener.now()
    proc = launch_node(
        "robogesture_nodes",
        "tokenizer",
        "-p",
        "source:=file",
        "-p",
        f"audio_path:={path}",
        "-p",
        f"tokenizer_config:={tok_cfg}",
        params=PARAMS,
        log_name=f"file_{backend}",
    )
    listener.wait_for(
        lambda: listener.tokens and listener.tokens[-1].end_of_utterance, 60, "the end of the utterance", proc
    )
    listener.wait_for(
        lambda: len(listener.timing) >= n_frames and len(listener.chunks) >= n_frames, 10, "every frame's timing", proc
    )
    n_diag = len(listener.diag)
    listener.wait_for(lambda: len(listener.diag) > n_diag, 5, "diagnostics", proc)

    chunks, tokens = listener.chunks, listener.tokens
    assert len(chunks) == n_frames and [c.seq for c in chunks] == list(range(n_frames))
    assert [(t.seq, t.frames, t.end_of_utterance) for t in tokens] == layout(n_frames, tokenizer.block_frames, False)
    assert len({c.utterance_id for c in chunks}) == 1 and chunks[0].utterance_id.startswith("speech")
    assert [c.end_of_utterance for c in chunks] == [False] * (n_frames - 1) + [True]
    # the same audio, sample for sample (the last frame carries only its real samples)
    assert all(c.sample_rate == SR for c in chunks)
    assert all(len(c.samples) == FRAME for c in chunks[:-1]) and len(chunks[-1].samples) == len(wav) % FRAME
    np.testing.assert_array_equal(np.concatenate([np.asarray(c.samples) for c in chunks]), wav)
    # the same codes as the offline tokenizer on the file's audio
    assert all(t.num_codebooks == tokenizer.num_codebooks for t in tokens)
    assert tokens[0].tokenizer == tokenizer.name and tokens[0].frame_rate == pytest.approx(50.0)
    np.testing.assert_array_equal(codes_of(tokens), tokenizer.encode(wav, pad_end=True))
    # stamps: one frame apart on a timeline that starts when streaming started
    stamps = np.array([to_sec(c.header.stamp) for c in chunks])
    assert started_before < stamps[0] < listener.chunk_recv[0]
    np.testing.assert_allclose(np.diff(stamps), FRAME / SR, atol=2e-6)
    np.testing.assert_array_equal(stamps[[t.seq for t in tokens]], [to_sec(t.header.stamp) for t in tokens])
    np.testing.assert_array_equal(stamps[[t.seq for t in tokens]], [to_sec(t.first_frame_stamp) for t in tokens])
    # realtime: a frame is published only once the audio of its last sample has been reached
    recv = np.array(listener.chunk_recv)
    assert np.all(recv[:-1] >= stamps[:-1] + FRAME / SR)
    # /pipeline/timing: audio end of each frame, and the wall time its audio arrived
    ends = np.array([t[0] for t in listener.timing[:n_frames]])
    np.testing.assert_allclose(ends, stamps + FRAME / SR, atol=2e-6)
    walls = np.array([t[1] for t in listener.timing[:n_frames]])
    assert np.all(np.diff(walls) >= 0) and walls[0] > started_before - 1.0
    d = listener.diag[-1]
    assert int(d["frames_published"]) == n_frames and int(d["rejected_chunks"]) == 0 and d["state"] == "done"
    assert float(d["encode_ms_median"]) > 0


def send(pub, samples, seq: int, stamp: float, utt: str, eou: bool = False, sr: int = SR) -> None:
    msg = AudioChunk()
    msg.header.stamp = to_stamp(stamp)
    msg.seq, msg.utterance_id, msg.sample_rate = seq, utt, sr
    msg.samples = np.asarray(samples, np.float32)
    msg.end_of_utterance = eou
    pub.publish(msg)


def test_topic_source_rejects_nan_and_out_of_order_and_keeps_streaming(launch_node, listener, tokenizer):
    rng = np.random.default_rng(3)
    block = 1600  # 100 ms blocks
    a = np.clip(0.3 * rng.standard_normal(10 * block) * np.hanning(10 * block), -0.9, 0.9).astype(np.float32)
    b = (0.3 * np.sin(2 * np.pi * 330 * np.arange(6 * block) / SR)).astype(np.float32)
    proc = launch_node(
        "robogesture_nodes",
        "tokenizer",
        "-p",
        "source:=topic",
        "-p",
        "input_topic:=/test/audio_in",
        params=PARAMS,
        log_name="topic",
    )
    listener.wait_for(
        lambda: listener.input_pub.get_subscription_count() >= 1 and listener.count_publishers("/audio/tokens") >= 1,
        60,
        "the tokenizer",
        proc,
    )
    # handshake: short utterances until one comes back, so both directions are matched
    deadline = time.monotonic() + 20
    n = 0
    while not any(t.utterance_id.startswith("warmup") for t in listener.tokens):
        assert time.monotonic() < deadline, "no warm-up utterance came back"
        send(listener.input_pub, np.zeros(FRAME), 0, listener.now(), f"warmup-{n}", eou=True)
        n += 1
        end = time.monotonic() + 0.3
        while time.monotonic() < end and not listener.tokens:
            rclpy.spin_once(listener, timeout_sec=0.01)
    t0 = listener.now() + 0.5
    for i in range(10):
        x = a[i * block : (i + 1) * block].copy()
        if i == 4:
            x[100] = np.nan
        send(listener.input_pub, x, i, t0 + i * 0.1, "ext-1", eou=(i == 9))
        if i == 6:  # a repeat of seq 3 arrives out of order
            send(listener.input_pub, a[3 * block : 4 * block], 3, t0 + 0.3, "ext-1")
        if i == 7:  # bounded input: 200 kHz, then 3 s in one message: both dropped before any copy
            send(listener.input_pub, np.zeros(block, np.float32), 50, t0 + 0.75, "ext-1", sr=200_000)
            send(listener.input_pub, np.zeros(3 * SR, np.float32), 51, t0 + 0.75, "ext-1")
    t1 = t0 + 1.5
    for i in range(6):
        send(listener.input_pub, b[i * block : (i + 1) * block], i, t1 + i * 0.1, "ext-2", eou=(i == 5))

    # the ends of both utterances (not of the warm-ups: a slow machine sends several of those)
    def both_ended() -> bool:
        return {"ext-1", "ext-2"} <= {t.utterance_id for t in listener.tokens if t.end_of_utterance}

    listener.wait_for(both_ended, 30, "both utterances", proc)
    listener.wait_for(
        lambda: listener.diag and int(listener.diag[-1]["rejected_chunks"]) >= 4,
        10,
        "the rejections on /diagnostics",
        proc,
    )

    first = [t for t in listener.tokens if t.utterance_id == "ext-1"]
    second = [t for t in listener.tokens if t.utterance_id == "ext-2"]
    # the utterances end on a frame boundary: their end is an empty end-of-utterance frame, which
    # carries the last partial block of a block tokenizer (else it is an empty marker)
    B = tokenizer.block_frames
    assert [(t.seq, t.frames, t.end_of_utterance) for t in first] == layout(10 * block // FRAME, B, True)
    assert [(t.seq, t.frames, t.end_of_utterance) for t in second] == layout(6 * block // FRAME, B, True)
    chunks1 = [c for c in listener.chunks if c.utterance_id == "ext-1"]
    assert len(chunks1[-1].samples) == 0 and chunks1[-1].end_of_utterance
    # the NaN block became silence of its length: the stream continued with the same timeline
    expected = a.copy()
    expected[4 * block : 5 * block] = 0.0
    np.testing.assert_array_equal(codes_of(first), tokenizer.encode(expected))
    samples = np.concatenate([np.asarray(c.samples) for c in chunks1])
    np.testing.assert_array_equal(samples, expected)
    stamps = np.array([to_sec(t.header.stamp) for t in first])
    np.testing.assert_allclose(stamps, t0 + np.array([t.seq for t in first]) * FRAME / SR, atol=2e-6)
    # a new utterance: fresh streaming state, seq from 0, its own timeline
    np.testing.assert_array_equal(codes_of(second), tokenizer.encode(b))
    assert to_sec(second[0].header.stamp) == pytest.approx(t1, abs=2e-6)
    assert second[-1].end_of_utterance and not any(t.end_of_utterance for t in second[:-1])
    d = listener.diag[-1]
    assert int(d["rejected_nonfinite"]) == 1 and int(d["out_of_order"]) == 1 and int(d["rejected_chunks"]) == 4
    assert int(d["rejected_sample_rate"]) == 1 and int(d["rejected_too_long"]) == 1
    assert "nonfinite:1" in d["events"] and "out_of_order:1" in d["events"]
    assert any(x["level"] == 1 and "rejected" in x["message"] for x in listener.diag)
    assert proc.poll() is None  # still running


def test_mic_source_without_a_device_is_reported_and_the_node_stays_up(launch_node, listener):
    """3. ``source: mic`` with a device that does not exist: an ERROR on /diagnostics that names it, no exit."""
    proc = launch_node(
        "robogesture_nodes",
        "tokenizer",
        "-p",
        "source:=mic",
        "-p",
        "mic_device:=no-such-microphone",
        params=PARAMS,
        log_name="mic",
    )
    listener.wait_for(lambda: any(d["state"] == "error" for d in listener.diag), 60, "the error on /diagnostics", proc)
    d = next(d for d in listener.diag if d["state"] == "error")
    assert d["level"] == 2 and d["message"].startswith("audio source failed: cannot open microphone"), d
    assert "no-such-microphone" in d["message"] and int(d["frames_published"]) == 0
    n = len(listener.diag)
    listener.wait_for(lambda: len(listener.diag) > n, 5, "the next report", proc)  # still running, still saying so
    assert listener.diag[-1]["state"] == "error" and proc.poll() is None
