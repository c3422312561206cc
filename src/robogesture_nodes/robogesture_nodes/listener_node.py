"""listener: audio -> endpointing (T_idle) -> faster-whisper -> /dialogue/utterance.

Thin adapter over :class:`robogesture.dialogue.endpoint.StreamEndpointer` and
:class:`robogesture.dialogue.asr.SpeechRecognizer`; parameters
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

import queue
import threading
from collections import deque

import numpy as np
from rclpy.node import Node
from std_msgs.msg import String

from robogesture.audio.source_runner import ChunkRejected, SourceClock, SourceRunner, TopicIntake, file_utterances
from robogesture.audio.sources import AudioBlock, MicrophoneSource
from robogesture.dialogue.asr import SpeechRecognizer
from robogesture.dialogue.endpoint import Endpointer, Segment, StreamEndpointer
from robogesture.node_params import ListenerParams
from robogesture.params import string_list
from robogesture.timing import summarize_ms
from robogesture_msgs.msg import AudioChunk
from robogesture_nodes import dialogue_topics as dt
from robogesture_nodes.common import ERROR, OK, WARN, DiagnosticsPublisher, now_sec, run_node, sub_qos, to_sec
from robogesture_nodes.params import NodeParams


class ListenerNode(Node):
    def __init__(self) -> None:
        super().__init__("listener")
        prm = NodeParams(self, ListenerParams).values
        self.source = prm.source
        ecfg, acfg = prm.endpoint_config(), prm.asr_config()
        utterances = []
        if self.source == "file":
            try:  # now: a wrong path is a configuration error (exit 2), not a runtime one
                utterances = file_utterances(string_list(prm.audio_path), prm.block_s)
            except ValueError as exc:
                raise ValueError(f"parameter audio_path: {exc}") from None

        self.endpointer = Endpointer(ecfg)
        self.speaking_until = 0.0  # the robot's own reply plays until then (/dialogue/speech)
        mute = prm.ignore_own_speech and self.source != "file"  # the robot's own voice is not a user
        self.stream = StreamEndpointer(
            self.endpointer, lambda: now_sec(self), muted=(lambda t0: t0 < self.speaking_until) if mute else None
        )
        try:
            self.asr = SpeechRecognizer(acfg)
        except RuntimeError as exc:  # weights missing: a setup error, not a crash loop
            raise ValueError(f"speech recognizer: {exc}") from None
        self.pub = self.create_publisher(String, dt.UTTERANCE, dt.QOS_DIALOGUE)
        self.create_subscription(String, dt.SPEECH, self._on_speech, dt.QOS_DIALOGUE)

        self.lock = threading.Lock()  # the endpointer is fed from the source thread or the executor
        self.counts = {
            "published": 0,
            "unintelligible": 0,
            "no_speech": 0,
            "asr_errors": 0,
            "dropped_segments": 0,
            "failed_chunks": 0,
        }
        self.asr_ms: deque[float] = deque(maxlen=200)
        self.last_text = ""
        self.recognizing = False  # the worker is transcribing an utterance
        self.intake = TopicIntake(lambda: now_sec(self), prm.max_chunk_s)
        self._segments: queue.Queue = queue.Queue(maxsize=8)
        self._n_utt = 0
        self._stop = threading.Event()
        self._asr_thread = threading.Thread(target=self._run_asr, name="asr", daemon=True)
        self._asr_thread.start()
        self.runner: SourceRunner | None = None
        if self.source == "topic":
            self.create_subscription(AudioChunk, prm.input_topic, self._on_chunk, sub_qos("/audio/chunk"))
        else:
            mic = (
                None
                if self.source != "mic"
                else MicrophoneSource(
                    prm.mic_device or None,
                    prm.mic_sample_rate,
                    1,
                    prm.mic_block_size,
                    clock=lambda: now_sec(self),
                    utterance_id="mic",
                )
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
            f"{acfg.cpu_threads} threads (loaded in {self.asr.load_s:.2f} s from {self.asr.model_dir})"
        )

    # ------------------------------------------------------------------ audio in (any thread)
    def _feed(self, samples: np.ndarray, sample_rate: int, t0: float | None, final: bool = False) -> None:
        with self.lock:
            rejected = self.stream.rejected
            segs = self.stream.push(samples, sample_rate, t0, final)
            if self.stream.rejected > rejected:
                self.get_logger().warn("audio block with NaN/Inf ignored", throttle_duration_sec=2.0)
        for s in segs:
            self._queue_segment(s)

    def _queue_segment(self, seg: Segment) -> None:
        try:
            self._segments.put_nowait(seg)
        except queue.Full:
            self.counts["dropped_segments"] += 1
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
            self.counts["failed_chunks"] += 1
            self.get_logger().error(f"audio chunk seq {msg.seq} failed: {exc!r}", throttle_duration_sec=1.0)

    def _on_speech(self, msg: String) -> None:
        try:
            until = float(dt.from_msg(msg).get("speaking_until") or 0.0)
        except (ValueError, TypeError):
            return
        self.speaking_until = max(self.speaking_until, until)

    # ------------------------------------------------------------------ recognition (worker thread)
    def _run_asr(self) -> None:
        while not self._stop.is_set():
            try:
                seg = self._segments.get(timeout=0.1)
            except queue.Empty:
                continue
            self.recognizing = True
            try:
                self._recognize(seg)
            except Exception as exc:  # noqa: BLE001 - one bad utterance must not stop listening
                self.counts["asr_errors"] += 1
                self.get_logger().error(f"speech recognition failed: {type(exc).__name__}: {exc}")
            finally:
                self.recognizing = False

    def _recognize(self, seg: Segment) -> None:
        t_start = now_sec(self)
        tr = self.asr.transcribe(seg.samples, seg.sample_rate)
        self.asr_ms.append(tr.compute_s * 1e3)
        self._n_utt += 1
        uid = f"user#{self._n_utt}"
        if tr.status == "no_speech":
            self.counts["no_speech"] += 1
            self.get_logger().info(
                f"{uid}: {seg.voiced_s:.2f} s of sound, no speech recognized "
                f"(no_speech_prob {tr.no_speech_prob:.2f}): no reply"
            )
            return
        self.counts["unintelligible" if tr.status == "unintelligible" else "published"] += 1
        self.last_text = tr.text
        now = now_sec(self)
        payload = {
            "utterance_id": uid,
            "text": tr.text,
            "status": tr.status,
            "t_speech_start": seg.t_speech_start,
            "t_speech_end": seg.t_speech_end,
            "t_endpoint": seg.t_endpoint,
            "t_asr_start": t_start,
            "t_published": now,
            "audio_s": seg.seconds,
            "voiced_s": seg.voiced_s,
            "asr_s": tr.compute_s,
            "avg_logprob": tr.avg_logprob,
            "no_speech_prob": tr.no_speech_prob,
            "endpoint_reason": seg.reason,
        }
        self.pub.publish(dt.to_msg(payload))
        self.get_logger().info(
            f"{uid} ({tr.status}, {now - seg.t_speech_end:.2f} s after the speech ended, "
            f"ASR {tr.compute_s:.2f} s): {tr.text!r}"
        )

    # ------------------------------------------------------------------ diagnostics
    def _status(self):
        asr = summarize_ms(list(self.asr_ms))
        r = self.runner
        state = "listening" if r is None or (self.source == "mic" and r.state == "streaming") else r.state
        rejected = self.intake.rejected
        values = {
            "source": self.source,
            "state": state,
            **self.counts,
            "muted_blocks": self.stream.muted_blocks,
            "rejected_chunks": self.stream.rejected + sum(rejected.values()) + self.counts["failed_chunks"],
            **{f"rejected_{k}": v for k, v in rejected.items()},
            **self.endpointer.stats,
            "noise_floor_dbfs": round(self.endpointer.noise_dbfs, 1),
            "in_speech": self.endpointer.in_speech,
            "asr_ms_median": asr["median"],
            "asr_ms_p99": asr["p99"],
            "queued": self._segments.qsize(),
            "recognizing": self.recognizing,
            "file_t0": r.t0 if r else 0.0,
            "last_text": self.last_text[:120],
        }
        if r is not None and r.error:
            return ERROR, f"audio source failed: {r.error}", values
        if self.counts["asr_errors"] or self.counts["dropped_segments"]:
            return WARN, "recognizer errors or dropped utterances", values
        return OK, f"{self.source}: {state}", values

    def destroy_node(self) -> None:
        self._stop.set()
        if self.runner is not None:
            self.runner.stop(timeout=3.0)
        self._asr_thread.join(timeout=3.0)
        super().destroy_node()


def main(args=None) -> int:
    return run_node(ListenerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
