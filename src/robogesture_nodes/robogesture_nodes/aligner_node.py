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
    AlignerStream,
    ChunkOut,
    TextSteering,
    class_labels,
    expected_tokenizer,
    open_aligner,
    token_codes,
)
from robogesture.dialogue.text_semantics import TextSemantics
from robogesture.models.checkpoint import WEIGHTS, file_sha256, resolve_checkpoint
from robogesture.models.inference import AlignerFeatures as StageFeatures
from robogesture.models.inference import thread_choice
from robogesture.node_params import AlignerParams
from robogesture.timing import RollingStats
from robogesture.utterance import InputRejected
from robogesture_msgs.msg import AlignerFeatures, AudioTokens
from robogesture_nodes import dialogue_topics as dt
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
        ckpt = resolve_checkpoint(p.checkpoint, "aligner")
        warn = self.get_logger().warn
        stage, meta = open_aligner(ckpt, p.threads, p.topk, p.lookahead_s, p.runtime)
        self.cfg = c = stage.cfg
        self.threads_measured_ms: dict[int, float] = stage.calibrate_threads() if p.threads == 0 else {}
        self.checkpoint, self.checkpoint_sha = ckpt, file_sha256(ckpt / WEIGHTS)[:16]
        self.lookahead_trained = abs(c.lookahead_s - stage.lookahead_s) < 1e-6
        self.tokenizer_name = p.tokenizer or expected_tokenizer(meta, c, warn)
        self.labels, self.labels_source = class_labels(meta, p.labels, c, warn)
        self.steering: TextSteering | None = None
        if p.semantics != "audio":
            from robogesture.gestures.library import load_library

            class_ids = {n: i for i, n in enumerate(self.labels) if i > 0}
            text = TextSemantics(load_library(), class_ids, c.fps, c.chunk_frames, p.text_lead_s)
            self.steering = TextSteering(text, p.semantics, class_ids, p.text_weight, stage.topk)
        self.stream = AlignerStream(stage, self._publish, lambda: now_sec(self), p.max_gap_s, self.steering, warn)
        self.stats = {"messages": 0, "rejected": 0, "processing_errors": 0, "word_sentences": 0, "words_rejected": 0}
        self.rejected_by: dict[str, int] = {}
        self.last_reject = ""
        self.audio_lag_ms = RollingStats(100)  # publish (ROS clock) - audio time the chunk waited for
        self._prev = {"rejected": 0, "spec": 0, "gap_frames": 0, "processing_errors": 0}

        self.pub = self.create_publisher(AlignerFeatures, "/gesture/features", pub_qos("/gesture/features"))
        self.create_subscription(AudioTokens, "/audio/tokens", self._on_tokens, sub_qos("/audio/tokens"))
        if self.steering is not None:
            self.create_subscription(String, dt.SPEECH, self._on_speech, dt.QOS_DIALOGUE)
        self.diagnostics = DiagnosticsPublisher(self, self._status, p.diagnostics_period)
        self.get_logger().info(
            f"aligner: {ckpt} (sha256 {self.checkpoint_sha}), tokenizer {self.tokenizer_name or '?'} "
            f"{c.num_codebooks} x {c.codebook_size} at {c.frame_rate:g} Hz, window {c.window_frames} frames, "
            f"chunk {c.chunk_frames} frames, lookahead {stage.lookahead_s:g} s, labels from {self.labels_source}, "
            f"{stage.num_threads} thread(s) on {stage.runtime} ({thread_choice(self.threads_measured_ms)}), "
            f"semantics {p.semantics}"
        )
        if not self.lookahead_trained:
            warn(
                f"lookahead_s {stage.lookahead_s:g} but the aligner was trained with {c.lookahead_s:g}: "
                "its features are off its training distribution"
            )

    # ------------------------------------------------------------------ input
    def _on_speech(self, msg: String) -> None:
        """A speaker event: a sentence's words with their audio-timeline times (semantics text/fused)."""
        try:
            added = self.steering.add_event(dt.from_msg(msg))
        except (ValueError, TypeError) as exc:
            self.stats["words_rejected"] += 1
            self.last_reject = f"/dialogue/speech words ignored: {exc}"
            self.get_logger().warn(self.last_reject, throttle_duration_sec=1.0)
            return
        if added is None:
            return
        self.stats["word_sentences"] += 1
        utt, gestures = added
        for g in gestures:
            self.get_logger().info(f"{utt!r}: {'/'.join(g.classes)} on {g.trigger!r} at {g.keyword_start:.2f} s")

    def _reject(self, reason: str, detail: str, msg: AudioTokens) -> None:
        self.stats["rejected"] += 1
        self.rejected_by[reason] = self.rejected_by.get(reason, 0) + 1
        self.last_reject = f"seq {msg.seq} ({msg.utterance_id!r}): {reason}: {detail}"
        text = f"AudioTokens ignored: {self.last_reject}"
        if reason in SPEC_REASONS:  # (rclpy: one severity per logging call site)
            self.get_logger().error(text, throttle_duration_sec=1.0)
        else:
            self.get_logger().warn(text, throttle_duration_sec=1.0)

    def _on_tokens(self, msg: AudioTokens) -> None:
        self.stats["messages"] += 1
        try:
            codes = token_codes(
                self.cfg, self.tokenizer_name, msg.tokenizer, msg.num_codebooks, msg.frame_rate, msg.frames, msg.codes
            )
        except InputRejected as exc:
            self._reject(exc.reason, str(exc), msg)
            return
        stamp = to_sec(msg.first_frame_stamp) or to_sec(msg.header.stamp)
        try:
            self.stream.push(str(msg.utterance_id), int(msg.seq), stamp, codes, bool(msg.end_of_utterance))
        except InputRejected as exc:
            self._reject(exc.reason, str(exc), msg)
        except Exception as exc:  # noqa: BLE001 - external input must never take the node down
            self.stats["processing_errors"] += 1
            self.last_reject = f"seq {msg.seq} ({msg.utterance_id!r}): processing error: {exc!r}"
            self.get_logger().error(self.last_reject, throttle_duration_sec=1.0)
            self.stream.abort()  # the stage state is unknown: the next message starts afresh

    # ------------------------------------------------------------------ output
    def _publish(self, out: ChunkOut) -> None:
        if out.features is None:  # the empty end-of-utterance marker
            msg = AlignerFeatures(frames=0, end_of_utterance=True)
        else:
            msg = features_msg(out.features, self.cfg.chunk_frames, self.labels)
        msg.header.stamp, msg.chunk_seq, msg.utterance_id = to_stamp(out.stamp), out.chunk_seq, out.utterance_id
        self.pub.publish(msg)
        if out.features is not None:
            self.audio_lag_ms.add((now_sec(self) - out.waited_for) * 1e3)

    # ------------------------------------------------------------------ diagnostics
    def _status(self):
        st = self.stream
        s = {
            **self.stats,
            **st.stats,
            "utterances": st.utterances,
            **(self.steering.stats if self.steering else {"text_chunks": 0, "text_gesture_chunks": 0}),
        }
        spec = sum(self.rejected_by.get(r, 0) for r in SPEC_REASONS)
        ms, lag = st.aligner_ms.summary(), self.audio_lag_ms.summary()
        values: dict[str, object] = {
            **s,
            "joined_utterances": st.tracker.joins,
            "last_reject": self.last_reject,
            "rejected_by_reason": ",".join(f"{k}:{v}" for k, v in sorted(self.rejected_by.items())),
            "aligner_ms_median": ms["median"],
            "aligner_ms_p99": ms["p99"],
            "audio_lag_ms_median": lag["median"],
            "audio_lag_ms_p99": lag["p99"],
            "utterance_id": st.tracker.utterance_id or "",
            "checkpoint": str(self.checkpoint),
            "checkpoint_sha256": self.checkpoint_sha,
            "tokenizer_expected": self.tokenizer_name or "?",
            "num_codebooks": self.cfg.num_codebooks,
            "frame_rate": self.cfg.frame_rate,
            "lookahead_s": st.stage.lookahead_s,
            "runtime": st.stage.runtime,
            "threads": st.stage.num_threads,
            "threads_choice": thread_choice(self.threads_measured_ms),
            "lookahead_trained": self.lookahead_trained,
            "labels_source": self.labels_source,
            "semantics": self.params.values.semantics,
        }
        prev = self._prev
        self._prev = {
            "rejected": s["rejected"],
            "spec": spec,
            "gap_frames": s["gap_frames"],
            "processing_errors": s["processing_errors"],
        }
        if spec > prev["spec"]:
            return ERROR, f"{spec - prev['spec']} AudioTokens ignored: tokenizer does not fit the aligner", values
        if s["processing_errors"] > prev["processing_errors"]:
            return ERROR, "processing failed on AudioTokens (utterance restarted)", values
        new_rejects, new_gaps = s["rejected"] - prev["rejected"], s["gap_frames"] - prev["gap_frames"]
        if new_rejects or new_gaps:
            parts = [f"{new_rejects} AudioTokens dropped"] if new_rejects else []
            parts += [f"{new_gaps} missing token frame(s) held"] if new_gaps else []
            return WARN, ", ".join(parts) + " since the last report", values
        busy = st.tracker.in_progress
        return OK, ("streaming " + busy) if busy is not None else "idle: waiting for /audio/tokens", values


def main(args=None) -> int:
    return run_node(AlignerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
