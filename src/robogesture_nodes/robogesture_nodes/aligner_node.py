"""aligner: /audio/tokens -> semantic-acoustic aligner -> /gesture/features (one per motion chunk).

Thin adapter around :class:`robogesture.aligner_stream.AlignerStream` (which runs
:class:`robogesture.models.inference.AlignerStage`; the rules are in its module doc):

1. every AudioTokens message is checked against the checkpoint's tokenizer geometry (tokenizer
   name, num_codebooks, frame_rate, code range, codes = frames x codebooks); a mismatch is an
   ERROR on /diagnostics and the message is ignored, the stream goes on;
2. a new ``utterance_id`` (or any message after an ``end_of_utterance``) resets the stage; within
   an utterance a seq that does not increase is dropped, and a stamp gap of whole token frames is
   filled by holding the last code frame;
3. whenever the audio of a motion chunk is complete one AlignerFeatures is published, stamped with
   the audio time of the chunk's motion frame 0; at the end of the utterance the partial last
   chunk is flushed, or an empty end-of-utterance marker (``frames: 0``) says it is over.

Labels: :func:`robogesture.aligner_stream.class_labels`. ``semantics`` text / fused: the words on
/dialogue/speech steer a chunk's class (robogesture.dialogue.text_semantics). Parameters:
robogesture.node_params.AlignerParams, set in config/aligner.yaml; topics and timing: docs/GRAPH.md.
"""

from __future__ import annotations

import numpy as np
from rclpy.node import Node
from std_msgs.msg import String

from robogesture.aligner_stream import (
    SPEC_REASONS,
    AlignerDiagnostics,
    AlignerStream,
    ChunkOut,
    setup_aligner,
    token_codes,
)
from robogesture.models.inference import AlignerFeatures as StageFeatures
from robogesture.node_params import AlignerParams
from robogesture.utterance import InputRejected
from robogesture_msgs.msg import AlignerFeatures, AudioTokens
from robogesture_nodes import dialogue_topics as dt
from robogesture_nodes.common import DiagnosticsPublisher, now_sec, pub_qos, run_node, sub_qos, to_sec, to_stamp
from robogesture_nodes.params import NodeParams


def features_msg(f: StageFeatures, frames: int, labels: list[str]) -> AlignerFeatures:
    """The stage's features as a message (header, chunk_seq and utterance_id left for the caller)."""
    msg = AlignerFeatures()
    msg.frames = int(frames)
    for name in ("shallow", "deep", "first"):
        a = np.ascontiguousarray(getattr(f, name), dtype=np.float32)
        setattr(msg, f"{name}_shape", [int(a.shape[0]), int(a.shape[1])])
        setattr(msg, name, a.ravel())
    msg.beat = np.ascontiguousarray(f.beat, dtype=np.float32).ravel()
    msg.semantic_class = int(f.class_id)
    msg.semantic_label = labels[int(f.class_id)]
    msg.semantic_confidence = float(f.confidence)
    msg.topk_ids = np.asarray(f.topk_ids, dtype=np.int32)
    msg.topk_probs = np.asarray(f.topk_probs, dtype=np.float32)
    msg.global_semantic = np.ascontiguousarray(f.global_semantic, dtype=np.float32)
    msg.end_of_utterance = bool(f.end_of_utterance)
    return msg


class AlignerNode(Node):
    def __init__(self) -> None:
        super().__init__("aligner")
        self.params = NodeParams(self, AlignerParams)
        p = self.params.values
        warn = self.get_logger().warn
        self.setup = setup_aligner(p, warn)
        self.cfg, self.labels, self.steering = self.setup.stage.cfg, self.setup.labels, self.setup.steering
        self.stream = AlignerStream(
            self.setup.stage, self._publish, lambda: now_sec(self), p.max_gap_s, self.steering, warn
        )
        self.report = AlignerDiagnostics(self.stream, self.setup)

        self.pub = self.create_publisher(AlignerFeatures, "/gesture/features", pub_qos("/gesture/features"))
        self.create_subscription(AudioTokens, "/audio/tokens", self._on_tokens, sub_qos("/audio/tokens"))
        if self.steering is not None:
            self.create_subscription(String, dt.SPEECH, self._on_speech, dt.QOS_DIALOGUE)
        self.diagnostics = DiagnosticsPublisher(self, self.report.status, p.diagnostics_period)
        self.get_logger().info(self.setup.summary())
        if (lookahead := self.setup.lookahead_warning()) is not None:
            warn(lookahead)

    # ------------------------------------------------------------------ input
    def _on_speech(self, msg: String) -> None:
        """A speaker event: a sentence's words with their audio-timeline times (semantics text/fused)."""
        try:
            added = self.steering.add_event(dt.from_msg(msg))
        except (ValueError, TypeError) as exc:
            self.get_logger().warn(self.report.words_rejected(exc), throttle_duration_sec=1.0)
            return
        if added is None:
            return
        self.report.stats["word_sentences"] += 1
        utt, gestures = added
        for g in gestures:
            self.get_logger().info(f"{utt!r}: {'/'.join(g.classes)} on {g.trigger!r} at {g.keyword_start:.2f} s")

    def _reject(self, exc: InputRejected, msg: AudioTokens) -> None:
        text = f"AudioTokens ignored: {self.report.reject(exc.reason, str(exc), msg.seq, msg.utterance_id)}"
        if exc.reason in SPEC_REASONS:  # (rclpy: one severity per logging call site)
            self.get_logger().error(text, throttle_duration_sec=1.0)
        else:
            self.get_logger().warn(text, throttle_duration_sec=1.0)

    def _on_tokens(self, msg: AudioTokens) -> None:
        self.report.stats["messages"] += 1
        try:
            codes = token_codes(
                self.cfg, self.setup.tokenizer, msg.tokenizer, msg.num_codebooks, msg.frame_rate, msg.frames, msg.codes
            )
        except InputRejected as exc:
            self._reject(exc, msg)
            return
        stamp = to_sec(msg.first_frame_stamp) or to_sec(msg.header.stamp)
        try:
            self.stream.push(str(msg.utterance_id), int(msg.seq), stamp, codes, bool(msg.end_of_utterance))
        except InputRejected as exc:
            self._reject(exc, msg)
        except Exception as exc:  # noqa: BLE001 - external input must never take the node down
            self.get_logger().error(
                self.report.processing_error(msg.seq, msg.utterance_id, exc), throttle_duration_sec=1.0
            )
            self.stream.abort()  # the stage state is unknown: the next message starts afresh

    # ------------------------------------------------------------------ output
    def _publish(self, out: ChunkOut) -> None:
        if out.features is None:  # the empty end-of-utterance marker
            msg = AlignerFeatures(frames=0, end_of_utterance=True)
        else:
            msg = features_msg(out.features, self.cfg.chunk_frames, self.labels)
        msg.header.stamp, msg.chunk_seq, msg.utterance_id = to_stamp(out.stamp), out.chunk_seq, out.utterance_id
        self.pub.publish(msg)


def main(args=None) -> int:
    return run_node(AlignerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
