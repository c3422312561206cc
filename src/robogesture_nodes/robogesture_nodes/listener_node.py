"""listener: audio -> endpointing (T_idle) -> faster-whisper -> /dialogue/utterance.

Thin adapter over :class:`robogesture.dialogue.listener_stream.ListenerStream` (which runs
:class:`robogesture.dialogue.endpoint.StreamEndpointer` and
:class:`robogesture.dialogue.asr.SpeechRecognizer`; the rules are in its module doc); parameters
:class:`robogesture.node_params.ListenerParams` (config/listener.yaml; docs/DIALOGUE.md). Sources
(``source``): ``mic`` (``mic_device``; a missing device is reported on /diagnostics) and ``file``
(``audio_path``; the end of the file ends the utterance in progress; ``scripts/graph.sh up
--profile converse --listen FILE.wav``), streamed on the ROS clock by
:class:`robogesture.audio.source_runner.SourceRunner` (``realtime``, ``start_delay``,
``wait_for_subscribers`` on /dialogue/utterance); ``topic``: AudioChunks on ``input_topic``
(:class:`~robogesture.audio.source_runner.TopicIntake`).

Audio is resampled to 16 kHz, endpointed on its own timeline, and each utterance is recognized in
a worker thread, so the audio intake never waits for the recognizer. Recognized utterances are
published with status ``ok`` or ``unintelligible`` (the responder asks again); silence, noise and
too-short sounds (``no_speech``) are logged and counted, not published. With
``ignore_own_speech`` (mic/topic) audio heard while the robot's own reply plays (the speaker's
``speaking_until`` on /dialogue/speech) is not listened to.
"""

from __future__ import annotations

import numpy as np
from rclpy.node import Node
from std_msgs.msg import String

from robogesture.audio.source_runner import (
    ChunkRejected,
    SourceClock,
    SourceRunner,
    TopicIntake,
    microphone,
    source_utterances,
)
from robogesture.audio.sources import AudioBlock
from robogesture.dialogue.asr import SpeechRecognizer
from robogesture.dialogue.endpoint import Endpointer
from robogesture.dialogue.listener_stream import ListenerStream
from robogesture.node_params import ListenerParams
from robogesture_msgs.msg import AudioChunk
from robogesture_nodes import dialogue_topics as dt
from robogesture_nodes.common import DiagnosticsPublisher, now_sec, run_node, sub_qos, to_sec
from robogesture_nodes.params import NodeParams


class ListenerNode(Node):
    def __init__(self) -> None:
        super().__init__("listener")
        prm = NodeParams(self, ListenerParams).values
        self.source = prm.source
        ecfg, acfg = prm.endpoint_config(), prm.asr_config()
        # now: a wrong path is a configuration error (exit 2), not a runtime one
        utterances = source_utterances(self.source, prm.audio_path, block_s=prm.block_s)
        self.endpointer = Endpointer(ecfg)
        try:
            asr = SpeechRecognizer(acfg)
        except RuntimeError as exc:  # weights missing: a setup error, not a crash loop
            raise ValueError(f"speech recognizer: {exc}") from None
        self.pub = self.create_publisher(String, dt.UTTERANCE, dt.QOS_DIALOGUE)
        self.create_subscription(String, dt.SPEECH, self._on_speech, dt.QOS_DIALOGUE)

        mute = prm.ignore_own_speech and self.source != "file"  # the robot's own voice is not a user
        self.listening = ListenerStream(
            self.endpointer, asr, self._publish, lambda: now_sec(self), mute, self.get_logger()
        ).start()
        self.intake = TopicIntake(lambda: now_sec(self), prm.max_chunk_s)
        self.runner: SourceRunner | None = None
        if self.source == "topic":
            self.create_subscription(AudioChunk, prm.input_topic, self._on_chunk, sub_qos("/audio/chunk"))
        else:
            mic = microphone(
                self.source, prm.mic_device, prm.mic_sample_rate, 1, prm.mic_block_size, lambda: now_sec(self), "mic"
            )
            self.runner = SourceRunner(
                self._on_block,
                SourceClock(lambda: now_sec(self)),
                utterances=utterances,
                live=mic,
                realtime=prm.realtime,
                start_delay=prm.start_delay,
                wait_for_subscribers=prm.wait_for_subscribers,
                wait_timeout=prm.wait_timeout,
                subscribers=self.pub.get_subscription_count,
                topic=dt.UTTERANCE,
                logger=self.get_logger(),
            )
        self.diagnostics = DiagnosticsPublisher(self, self._status, prm.diagnostics_period)
        if self.runner is not None:
            self.runner.start(self.source)
        self.get_logger().info(
            f"listener: source {self.source}, T_idle {ecfg.idle_s} s, whisper-base {acfg.compute_type} "
            f"{acfg.cpu_threads} threads (loaded in {asr.load_s:.2f} s from {asr.model_dir})"
        )

    # ------------------------------------------------------------------ audio in (any thread)
    def _feed(self, samples: np.ndarray, sample_rate: int, t0: float | None, final: bool = False) -> None:
        nonfinite, dropped = self.listening.feed(samples, sample_rate, t0, final)
        if nonfinite:
            self.get_logger().warn("audio block with NaN/Inf ignored", throttle_duration_sec=2.0)
        if dropped:
            self.get_logger().warn("recognizer busy: an utterance was dropped", throttle_duration_sec=2.0)

    def _on_block(self, block: AudioBlock, received_wall: float) -> None:
        self._feed(block.samples, block.sample_rate, block.t0, final=block.end_of_utterance)

    def _on_chunk(self, msg: AudioChunk) -> None:
        try:
            _, t0 = self.intake.admit(
                len(msg.samples),
                msg.sample_rate,
                str(msg.utterance_id),
                int(msg.seq),
                to_sec(msg.header.stamp),
                bool(msg.end_of_utterance),
            )
        except ChunkRejected as exc:  # dropped before any copy; the utterance in progress is untouched
            self.get_logger().warn(f"audio chunk seq {msg.seq} dropped: {exc}", throttle_duration_sec=1.0)
            return
        try:
            self._feed(np.asarray(msg.samples, np.float32), int(msg.sample_rate), t0, final=bool(msg.end_of_utterance))
        except Exception as exc:  # noqa: BLE001 - external input must never take the node down
            self.listening.counts["failed_chunks"] += 1
            self.get_logger().error(f"audio chunk seq {msg.seq} failed: {exc!r}", throttle_duration_sec=1.0)

    def _on_speech(self, msg: String) -> None:
        try:
            until = float(dt.from_msg(msg).get("speaking_until") or 0.0)
        except (ValueError, TypeError):
            return
        self.listening.heard_speaker(until)

    # ------------------------------------------------------------------ out (the recognition thread)
    def _publish(self, payload: dict) -> None:
        self.pub.publish(dt.to_msg(payload))

    def _status(self):
        return self.listening.status(self.source, self.runner, self.intake)

    def destroy_node(self) -> None:
        if self.runner is not None:
            self.runner.stop(timeout=3.0)
        self.listening.stop(timeout=3.0)
        super().destroy_node()


def main(args=None) -> int:
    return run_node(ListenerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
