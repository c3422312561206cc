"""generator: /gesture/features -> streaming DiT (flow matching) -> /gesture/motion_raw (one chunk each).

Thin adapter around :class:`robogesture.generator_stream.GeneratorStream` (which runs
:class:`robogesture.models.inference.GeneratorStage`; the rules are in its module doc):

1. each AlignerFeatures is checked (frames = T, shapes, beat T x 2, finite values); a bad message
   is counted with its reason on /diagnostics and ignored, the stream goes on;
2. a new utterance (another ``utterance_id``, or any message after an ``end_of_utterance``) resets
   the history (``reset_pose`` rest or last); within an utterance a ``chunk_seq`` that does not
   increase is dropped;
3. one MotionChunk per features message: header.stamp = the features' stamp (audio time of frame
   0), seq = chunk_seq, fps, joint names in config order, frames x D positions (radians); an
   empty end-of-utterance marker from the aligner is forwarded as an empty MotionChunk;
4. the reply's gesture style (``style_topic``, from the responder) scales the upper body's motion
   about rest for that reply's speech (robogesture.dialogue.style);
5. graceful degradation (robogesture.models.degrade): fewer ODE steps, then one guidance pass,
   when a chunk would miss its deadline (audio start + ``playout_delay`` - ``deadline_margin``).

Parameters: robogesture.node_params.GeneratorParams, set in config/generator.yaml; ``guidance``,
``history_scale``, ``audio_scale`` and ``amplitude`` can change while it runs (from the next
chunk). Topics and timing: docs/GRAPH.md.
"""

from __future__ import annotations

import numpy as np
from rclpy.node import Node
from std_msgs.msg import String

from robogesture.dialogue.style import GestureStyle
from robogesture.generator_stream import (
    FEATURE_ARRAYS,
    GUIDANCE_FIELDS,
    GeneratorDiagnostics,
    GeneratorStream,
    degrade_levels,
    setup_generator,
    stage_features,
)
from robogesture.node_params import GeneratorParams
from robogesture.utterance import InputRejected
from robogesture_msgs.msg import AlignerFeatures, MotionChunk
from robogesture_nodes import dialogue_topics as dt
from robogesture_nodes.common import DiagnosticsPublisher, now_sec, pub_qos, run_node, sub_qos, to_sec
from robogesture_nodes.params import NodeParams
from robogesture_nodes.pipeline_timing import PlayoutDelayFollower


class GeneratorNode(Node):
    def __init__(self) -> None:
        super().__init__("generator")
        self.params = NodeParams(self, GeneratorParams, self._apply_params)
        p = self.params.values
        self.setup = setup = setup_generator(p)
        self.delays = PlayoutDelayFollower(self, p.playout_delay, follow=p.playout_delay > 0)
        self.stream = GeneratorStream(
            setup.stage,
            setup.robot,
            setup.degrader,
            lambda: now_sec(self),
            self.delays.for_utterance,
            p.playout_delay,
            p.deadline_margin,
            p.reset_pose,
            p.noise,
            p.amplitude,
        )
        if (budget := setup.budget_warning(p)) is not None:  # said before the stream starts
            self.get_logger().warn(budget)
        self.T, self.fps = setup.stage.model.cfg.chunk_frames, float(setup.robot.fps)
        self.joint_names = list(setup.stage.joints.names)
        self.report = GeneratorDiagnostics(self.stream, setup)

        self.pub = self.create_publisher(MotionChunk, "/gesture/motion_raw", pub_qos("/gesture/motion_raw"))
        self.sub = self.create_subscription(
            AlignerFeatures, "/gesture/features", self._on_features, sub_qos("/gesture/features")
        )
        if p.style_topic:
            self.create_subscription(String, p.style_topic, self._on_style, dt.QOS_DIALOGUE)
        self.diagnostics = DiagnosticsPublisher(self, self._status, p.diagnostics_period)
        self.get_logger().info(setup.summary(p))

    def _apply_params(self, new: GeneratorParams, changed: frozenset[str]) -> str | None:
        """The run-time parameters, from the next chunk (chunks are made in this executor's thread):
        guidance mode and scales ("unset" = the checkpoint's; the degradation ladder follows) and amplitude."""
        st = self.stream
        if changed & set(GUIDANCE_FIELDS):
            g = {**self.setup.checkpoint_guidance, **new.guidance_overrides()}
            st.stage.set_guidance(g["guidance"], g["history_scale"], g["audio_scale"])  # ValueError: refused
            st.degrader.set_levels(degrade_levels(st.stage, new.degrade, new.degrade_steps, new.playout_delay))
        st.amplitude = new.amplitude
        return None

    # ------------------------------------------------------------------ input
    def _on_style(self, msg: String) -> None:
        try:
            rid, style = GestureStyle.from_payload(dt.from_msg(msg))
        except ValueError as exc:
            text = self.report.style_rejected(msg.data, exc)
            self.get_logger().warn(f"gesture style ignored: {text}", throttle_duration_sec=1.0)
            return
        self.report.stats["styles_received"] += 1
        self.stream.styles.add(rid, style)

    def _reject(self, reason: str, detail: str, msg: AlignerFeatures) -> None:
        text = self.report.reject(reason, detail, msg.chunk_seq, msg.utterance_id)
        self.get_logger().warn(f"AlignerFeatures ignored: {text}", throttle_duration_sec=1.0)

    def _on_features(self, msg: AlignerFeatures) -> None:
        self.report.stats["features_received"] += 1
        try:
            arrival = self.stream.arrive(str(msg.utterance_id), int(msg.chunk_seq))  # joining one in flight: a new id
            marker = int(msg.frames) == 0 and msg.end_of_utterance
            arrays = {n: (getattr(msg, n), getattr(msg, f"{n}_shape")) for n in FEATURE_ARRAYS}
            feats = (
                None
                if marker
                else stage_features(
                    self.T,
                    msg.chunk_seq,
                    msg.frames,
                    arrays,
                    msg.beat,
                    msg.global_semantic,
                    msg.semantic_class,
                    msg.semantic_confidence,
                    msg.topk_ids,
                    msg.topk_probs,
                    msg.end_of_utterance,
                )
            )
            out = self.stream.step(arrival, feats, to_sec(msg.header.stamp), bool(msg.end_of_utterance))
            if out is not None and not out.valid:
                self.get_logger().error(
                    f"chunk_seq {msg.chunk_seq} ({arrival.utterance_id!r}): non-finite network output, last pose held"
                )
            if out is not None:
                self._publish(msg, out.positions)
        except InputRejected as exc:
            self._reject(exc.reason, str(exc), msg)
        except Exception as exc:  # noqa: BLE001 - external input must never take the node down
            self.stream.stats["generation_errors"] += 1
            self._reject("processing_error", repr(exc), msg)
            self.stream.abort()  # the utterance state is unknown: the next message starts afresh

    # ------------------------------------------------------------------ output
    def _publish(self, src: AlignerFeatures, positions: np.ndarray | None) -> None:
        out = MotionChunk(
            seq=int(src.chunk_seq),
            utterance_id=src.utterance_id,
            fps=self.fps,
            joint_names=self.joint_names,
            end_of_utterance=bool(src.end_of_utterance),
        )
        out.header.stamp = src.header.stamp
        if positions is not None:
            out.frames = int(positions.shape[0])
            out.positions = np.ascontiguousarray(positions, dtype=np.float32).ravel()
            self.report.audio_lag_ms.add((now_sec(self) - (to_sec(src.header.stamp) + out.frames / self.fps)) * 1e3)
        self.pub.publish(out)

    def _status(self):
        return self.report.status(
            self.params.changes, self.sub.get_publisher_count(), self.pub.get_subscription_count()
        )


def main(args=None) -> int:
    return run_node(GeneratorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
