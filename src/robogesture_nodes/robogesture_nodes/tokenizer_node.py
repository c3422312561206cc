"""tokenizer: audio source -> chunker + streaming tokenizer -> /audio/chunk, /audio/tokens, /pipeline/timing.

Thin adapter around :class:`robogesture.tokenizer_stream.TokenizerStream` (which runs
:class:`robogesture.audio.frontend.AudioFrontEnd`); parameters
:class:`robogesture.node_params.TokenizerParams` (config/tokenizer_node.yaml; docs/GRAPH.md).
``source`` file (``audio_path``: one or a list, one utterance each), tts (``text``) or mic: streamed
on the ROS clock by :class:`robogesture.audio.source_runner.SourceRunner`; topic: AudioChunks on
``input_topic``, their stamps, seq and ids kept (:class:`~robogesture.audio.source_runner.TopicIntake`).

Per tokenizer frame: one AudioChunk on /audio/chunk, one AudioTokens on /audio/tokens with the
codes the frame completed and one TimeReference on /pipeline/timing
(:mod:`robogesture.tokenizer_stream` says what each carries). Bad input is handled by the chunker
and counted on /diagnostics; it never stops the node. Optional speaker playback delays the audio by
``playout_delay``, or by the mpc_filter's adaptive delay from the first utterance it applies to.
"""

from __future__ import annotations

import time

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import TimeReference
from std_msgs.msg import Header

from robogesture.audio.chunker import ChunkerEvent
from robogesture.audio.frontend import AudioFrontEnd, TokenFrame
from robogesture.audio.source_runner import (
    ChunkRejected,
    SourceClock,
    SourceRunner,
    TopicIntake,
    microphone,
    source_utterances,
)
from robogesture.audio.sources import AudioBlock
from robogesture.audio.tokenizer import make_tokenizer
from robogesture.node_params import TokenizerParams
from robogesture.tokenizer_stream import TokenizerStream, chunker_options
from robogesture_msgs.msg import AudioChunk, AudioTokens
from robogesture_nodes.common import DiagnosticsPublisher, now_sec, pub_qos, run_node, sub_qos, to_sec, to_stamp
from robogesture_nodes.params import NodeParams
from robogesture_nodes.pipeline_timing import QOS_TIMING, PlayoutDelayFollower
from robogesture_nodes.pipeline_timing import TOPIC as TIMING_TOPIC


class TokenizerNode(Node):
    def __init__(self) -> None:
        super().__init__("tokenizer")
        self.params = prm = NodeParams(self, TokenizerParams).values
        self.source = prm.source
        chunker_opts = chunker_options(prm.audio_config or None)
        self.tokenizer = make_tokenizer(prm.tokenizer_config or None)
        self.frontend = AudioFrontEnd(self.tokenizer, chunker_opts)
        # now: a wrong path is a configuration error (exit 2), not a runtime one
        utterances = source_utterances(
            self.source, prm.audio_path, prm.text, prm.tts_engine, prm.tts_voice, prm.block_s
        )
        self.stream = TokenizerStream(self.frontend, self.source, self._publish, lambda: now_sec(self), self._log_event)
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
            mic = microphone(
                self.source,
                prm.mic_device,
                prm.mic_sample_rate,
                prm.mic_channels,
                prm.mic_block_size,
                lambda: now_sec(self),
                "mic#0",
            )
            self.runner = SourceRunner(
                self.stream.process,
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
            f"{self.stream.frame_s * 1e3:.0f} ms frames, {self.tokenizer.num_codebooks} codebooks), "
            f"realtime {prm.realtime}"
        )

    # ------------------------------------------------------------------ output (any thread, under the stream's lock)
    def _log_event(self, ev: ChunkerEvent) -> None:
        if ev.level == "error":  # (rclpy: one severity per logging call site)
            self.get_logger().error(f"audio input: {ev.message}", throttle_duration_sec=1.0)
        elif ev.level == "warn":
            self.get_logger().warn(f"audio input: {ev.message}", throttle_duration_sec=1.0)

    def _publish(self, tf: TokenFrame, received_wall: float) -> None:
        f, tok = tf.frame, self.tokenizer
        self.chunk_pub.publish(
            AudioChunk(
                header=Header(stamp=to_stamp(f.stamp)),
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
                    header=Header(stamp=to_stamp(tf.codes_stamp)),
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
        if f.valid:
            end = f.stamp + self.stream.frame_s
            self.timing_pub.publish(
                TimeReference(
                    header=Header(stamp=to_stamp(end)), time_ref=to_stamp(received_wall), source=f.utterance_id
                )
            )
            if self.playback is not None:
                if f.utterance_id != self._played_utt:  # the delay changes only at an utterance's start
                    self._played_utt = f.utterance_id
                    self.playback.delay_s = self.delays.for_utterance(f.stamp, f.utterance_id)
                self.playback.play(f.samples[: f.valid], f.stamp, f.sample_rate)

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
            self.stream.note(f"rejected_{exc.reason}: seq {msg.seq} ({msg.utterance_id!r}): {exc}")
            self.get_logger().warn(f"input chunk seq {msg.seq} dropped: {exc}", throttle_duration_sec=1.0)
            return
        samples = np.asarray(msg.samples, dtype=np.float32)
        try:
            self.stream.process(
                AudioBlock(samples, int(msg.sample_rate), t0, int(msg.seq), utt, bool(msg.end_of_utterance)), received
            )
        except Exception as exc:  # noqa: BLE001 - external input must never take the node down
            self.stream.processing_error(f"processing_error: {type(exc).__name__}: {exc}")
            self.get_logger().error(f"input chunk seq {msg.seq} failed: {exc!r}", throttle_duration_sec=1.0)

    def _status(self):
        return self.stream.status(self.intake, self.runner, self.playback, self.playback_error, self.delays.received)

    def destroy_node(self) -> None:
        if self.runner is not None:
            self.runner.stop()
        if self.playback is not None:
            self.playback.close()
        self.frontend.close()
        super().destroy_node()


def main(args=None) -> int:
    return run_node(TokenizerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
