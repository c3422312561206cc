"""tokenizer: audio source -> chunker + streaming tokenizer -> /audio/chunk, /audio/tokens, /pipeline/timing.

Thin adapter around :class:`robogesture.audio.frontend.AudioFrontEnd`; parameters
:class:`robogesture.node_params.TokenizerParams` (config/tokenizer_node.yaml; docs/GRAPH.md).
``source`` file (``audio_path``: one or a list, one utterance each), tts (``text``) or mic: streamed
on the ROS clock by :class:`robogesture.audio.source_runner.SourceRunner`; topic: AudioChunks on
``input_topic``, their stamps, seq and ids kept (:class:`~robogesture.audio.source_runner.TopicIntake`).

Per tokenizer frame: one AudioChunk (stamp = audio time of its first sample, seq = frame index in
the utterance, only the real samples), one AudioTokens with the codes the frame completed (a block
tokenizer: one per block, with the block's first frame's seq and stamps; the last frame carries
the last partial block and ``end_of_utterance``), and one TimeReference on /pipeline/timing (audio
time of the frame's end, wall time its audio was received). Bad input is handled by the chunker
and counted on /diagnostics; it never stops the node. Optional speaker playback delays the audio by
``playout_delay``, or by the mpc_filter's adaptive delay from the first utterance it applies to.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from pathlib import Path

import numpy as np
import yaml
from rclpy.node import Node
from sensor_msgs.msg import TimeReference
from std_msgs.msg import Header

from robogesture import paths
from robogesture.audio.frontend import AudioFrontEnd, TokenFrame
from robogesture.audio.source_runner import (
    ChunkRejected,
    SourceClock,
    SourceRunner,
    TopicIntake,
    file_utterances,
    tts_utterances,
)
from robogesture.audio.sources import AudioBlock, MicrophoneSource
from robogesture.audio.tokenizer import make_tokenizer
from robogesture.node_params import TokenizerParams
from robogesture.params import string_list
from robogesture.timing import summarize_ms
from robogesture_msgs.msg import AudioChunk, AudioTokens
from robogesture_nodes.common import (
    ERROR,
    OK,
    WARN,
    DiagnosticsPublisher,
    now_sec,
    pub_qos,
    run_node,
    sub_qos,
    to_sec,
    to_stamp,
)
from robogesture_nodes.params import NodeParams
from robogesture_nodes.pipeline_timing import QOS_TIMING, PlayoutDelayFollower
from robogesture_nodes.pipeline_timing import TOPIC as TIMING_TOPIC

REJECT_COUNTERS = ("rejected_nonfinite", "out_of_order", "bad_input")


class TokenizerNode(Node):
    def __init__(self) -> None:
        super().__init__("tokenizer")
        self.params = prm = NodeParams(self, TokenizerParams).values
        self.source = prm.source
        audio_cfg = Path(prm.audio_config or paths.config_path("audio.yaml"))
        chunker_opts = (yaml.safe_load(audio_cfg.read_text()) or {}).get("chunker", {}) if audio_cfg.is_file() else {}
        self.tokenizer = make_tokenizer(prm.tokenizer_config or None)
        self.frontend = AudioFrontEnd(self.tokenizer, chunker_opts)
        self.frame_s = self.tokenizer.frame_size / self.tokenizer.sample_rate

        utterances = []  # now: a wrong path is a configuration error (exit 2), not a runtime one
        try:
            if self.source == "file":
                utterances = file_utterances(string_list(prm.audio_path), prm.block_s)
            elif self.source == "tts":
                utterances = tts_utterances(string_list(prm.text), prm.tts_engine, prm.tts_voice or None, prm.block_s)
        except ValueError as exc:
            raise ValueError(f"parameter {'audio_path' if self.source == 'file' else 'text'}: {exc}") from None

        self.lock = threading.Lock()  # the front end is fed from the source thread or the executor
        self.frames_published = 0
        self.realtime_lag_ms: deque[float] = deque(maxlen=500)  # publish (ROS clock) - audio time of the frame end
        self.events: deque[str] = deque(maxlen=5)
        self.event_counts: dict[str, int] = {}
        self._prev_rejects = 0
        self.processing_errors = 0
        self.intake = TopicIntake(lambda: now_sec(self), prm.max_chunk_s, join=True)  # joined mid-way: a new id

        self.chunk_pub = self.create_publisher(AudioChunk, "/audio/chunk", pub_qos("/audio/chunk"))
        self.tokens_pub = self.create_publisher(AudioTokens, "/audio/tokens", pub_qos("/audio/tokens"))
        self.timing_pub = self.create_publisher(TimeReference, TIMING_TOPIC, QOS_TIMING)
        self.playback = None
        self.playback_error = ""
        self._played_utt: str | None = None
        # the mpc_filter's adaptive playout delay (/pipeline/playout_delay), applied per utterance
        self.delays = PlayoutDelayFollower(self, prm.playout_delay, follow=prm.playback)
        if prm.playback:
            from robogesture.audio.playback import SpeakerPlayback

            self.playback = SpeakerPlayback(
                prm.playout_delay, self.tokenizer.sample_rate, prm.playback_device or None, clock=time.time
            )
            if not self.playback.start():
                self.playback_error = self.playback.error or "speaker playback unavailable"
                self.get_logger().warn(self.playback_error)
        self.diagnostics = DiagnosticsPublisher(self, self._status, prm.diagnostics_period)

        self.runner: SourceRunner | None = None
        if self.source == "topic":
            self.create_subscription(AudioChunk, prm.input_topic, self._on_input, sub_qos("/audio/chunk"))
        else:
            mic = (
                None
                if self.source != "mic"
                else MicrophoneSource(
                    prm.mic_device or None,
                    prm.mic_sample_rate,
                    prm.mic_channels,
                    prm.mic_block_size,
                    clock=lambda: now_sec(self),
                    utterance_id="mic#0",
                )
            )
            self.runner = SourceRunner(
                self._process,
                SourceClock(lambda: now_sec(self)),
                utterances=utterances,
                live=mic,
                realtime=prm.realtime,
                start_delay=prm.start_delay,
                utterance_gap=prm.utterance_gap,
                wait_for_subscribers=prm.wait_for_subscribers,
                wait_timeout=prm.wait_timeout,
                subscribers=self.tokens_pub.get_subscription_count,
                topic="/audio/tokens",
                logger=self.get_logger(),
            ).start(self.source)
        self.get_logger().info(
            f"tokenizer: source {self.source}, backend {self.tokenizer.name} ({self.tokenizer.sample_rate} Hz, "
            f"{self.frame_s * 1e3:.0f} ms frames, {self.tokenizer.num_codebooks} codebooks), realtime {prm.realtime}"
        )

    # ------------------------------------------------------------------ processing (any thread)
    def _process(self, block: AudioBlock, received_wall: float) -> None:
        with self.lock:
            frames = self.frontend.push_block(block)
            for ev in self.frontend.chunker.drain_events():
                self.event_counts[ev.code] = self.event_counts.get(ev.code, 0) + 1
                if ev.level == "error":  # (rclpy: one severity per logging call site)
                    self.get_logger().error(f"audio input: {ev.message}", throttle_duration_sec=1.0)
                elif ev.level == "warn":
                    self.get_logger().warn(f"audio input: {ev.message}", throttle_duration_sec=1.0)
                if ev.level != "info":
                    self.events.append(f"{ev.code}: {ev.message}")
            for f in frames:
                self._publish(f, received_wall)

    def _publish(self, tf: TokenFrame, received_wall: float) -> None:
        f, tok = tf.frame, self.tokenizer
        self.chunk_pub.publish(
            AudioChunk(
                header=_header(f.stamp),
                seq=f.index,
                utterance_id=f.utterance_id,
                sample_rate=f.sample_rate,
                samples=np.ascontiguousarray(f.samples[: f.valid], dtype=np.float32),
                end_of_utterance=f.end_of_utterance,
            )
        )
        if len(tf.codes) or f.end_of_utterance:  # a block tokenizer completes codes once per block
            self.tokens_pub.publish(
                AudioTokens(
                    header=_header(tf.codes_stamp),
                    first_frame_stamp=to_stamp(tf.codes_stamp),
                    seq=tf.codes_seq,
                    utterance_id=f.utterance_id,
                    tokenizer=tok.name,
                    frame_rate=float(tok.frame_rate),
                    num_codebooks=tok.num_codebooks,
                    frames=int(tf.codes.shape[0]),
                    codes=np.ascontiguousarray(tf.codes, dtype=np.int32).ravel(),
                    end_of_utterance=f.end_of_utterance,
                )
            )
        end = f.stamp + self.frame_s
        if f.valid:
            self.timing_pub.publish(
                TimeReference(header=_header(end), time_ref=to_stamp(received_wall), source=f.utterance_id)
            )
            if self.playback is not None:
                if f.utterance_id != self._played_utt:  # the delay changes only at an utterance's start
                    self._played_utt = f.utterance_id
                    self.playback.delay_s = self.delays.for_utterance(f.stamp)
                self.playback.play(f.samples[: f.valid], f.stamp, f.sample_rate)
        self.frames_published += 1
        self.realtime_lag_ms.append((now_sec(self) - end) * 1e3)

    # ------------------------------------------------------------------ topic source
    def _on_input(self, msg: AudioChunk) -> None:
        received = time.time()
        try:
            utt, t0 = self.intake.admit(
                len(msg.samples),
                msg.sample_rate,
                str(msg.utterance_id),
                int(msg.seq),
                to_sec(msg.header.stamp),
                bool(msg.end_of_utterance),
            )
        except ChunkRejected as exc:  # dropped before any copy
            self.events.append(f"rejected_{exc.reason}: seq {msg.seq} ({msg.utterance_id!r}): {exc}")
            self.get_logger().warn(f"input chunk seq {msg.seq} dropped: {exc}", throttle_duration_sec=1.0)
            return
        samples = np.asarray(msg.samples, dtype=np.float32)
        try:
            self._process(
                AudioBlock(samples, int(msg.sample_rate), t0, int(msg.seq), utt, bool(msg.end_of_utterance)), received
            )
        except Exception as exc:  # noqa: BLE001 - external input must never take the node down
            self.processing_errors += 1
            self.events.append(f"processing_error: {type(exc).__name__}: {exc}")
            self.get_logger().error(f"input chunk seq {msg.seq} failed: {exc!r}", throttle_duration_sec=1.0)

    # ------------------------------------------------------------------ diagnostics
    def _status(self):
        with self.lock:
            d = self.frontend.diagnostics()
            lags = list(self.realtime_lag_ms)
        lag = summarize_ms(lags)
        rejects = int(sum(d.get(k, 0) for k in REJECT_COUNTERS)) + sum(self.intake.rejected.values())
        r = self.runner
        state = "listening" if r is None else r.state
        values: dict[str, object] = {
            "source": self.source,
            "state": state,
            "tokenizer": self.tokenizer.name,
            "frames_published": self.frames_published,
            "utterances_streamed": r.utterances if r else 0,
            "rejected_chunks": rejects,
            **{f"rejected_{k}": v for k, v in self.intake.rejected.items()},
            "processing_errors": self.processing_errors,
            "joined_utterances": self.intake.joins,
            **{k: v for k, v in d.items() if k != "tokenizer"},
            "realtime_lag_ms_median": lag["median"],
            "realtime_lag_ms_p99": lag["p99"],
            "events": ",".join(f"{k}:{v}" for k, v in sorted(self.event_counts.items())),
            "last_event": self.events[-1] if self.events else "",
        }
        if self.playback is not None:
            values.update(
                playback_delay_s=self.playback.delay_s,
                playback_delay_updates=self.delays.received,
                playback_enabled=self.playback.enabled,
                playback_error=self.playback_error,
                **{f"playback_{k}": v for k, v in self.playback.stats.items()},
            )
        new_rejects, self._prev_rejects = rejects - self._prev_rejects, rejects
        if r is not None and r.error:
            return ERROR, f"audio source failed: {r.error}", values
        if new_rejects:
            return WARN, f"{new_rejects} audio chunk(s) rejected since the last report", values
        return OK, f"{self.source}: {state}", values

    def destroy_node(self) -> None:
        if self.runner is not None:
            self.runner.stop()
        if self.playback is not None:
            self.playback.close()
        self.frontend.close()
        super().destroy_node()


def _header(t: float) -> Header:
    return Header(stamp=to_stamp(t))


def main(args=None) -> int:
    return run_node(TokenizerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
