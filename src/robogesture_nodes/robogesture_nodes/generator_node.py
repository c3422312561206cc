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

import math

import numpy as np
from rclpy.node import Node
from std_msgs.msg import String

from robogesture.dialogue.style import GestureStyle
from robogesture.generator_stream import (
    FEATURE_ARRAYS,
    GUIDANCE_FIELDS,
    GeneratorStream,
    degrade_levels,
    open_generator,
    stage_features,
)
from robogesture.models.checkpoint import resolve_checkpoint
from robogesture.models.degrade import Degrader
from robogesture.models.inference import thread_choice
from robogesture.node_params import GeneratorParams
from robogesture.robot import RobotConfig
from robogesture.timing import RollingStats
from robogesture.utterance import InputRejected
from robogesture_msgs.msg import AlignerFeatures, MotionChunk
from robogesture_nodes import dialogue_topics as dt
from robogesture_nodes.common import ERROR, OK, WARN, DiagnosticsPublisher, now_sec, pub_qos, run_node, sub_qos, to_sec
from robogesture_nodes.params import NodeParams
from robogesture_nodes.pipeline_timing import PlayoutDelayFollower


class GeneratorNode(Node):
    def __init__(self) -> None:
        super().__init__("generator")
        self.params = NodeParams(self, GeneratorParams, self._apply_params)
        p = self.params.values
        ckpt = resolve_checkpoint(p.checkpoint, "generator")
        robot = RobotConfig.load(p.robot_config or None)
        stage, data, self.checkpoint_guidance = open_generator(ckpt, p.inference_overrides(), robot.joint_names)
        self.threads_measured_ms: dict[int, float] = stage.calibrate_threads() if p.threads == 0 else {}
        self.delays = PlayoutDelayFollower(self, p.playout_delay, follow=p.playout_delay > 0)
        degrader = Degrader(degrade_levels(stage, p.degrade, p.degrade_steps, p.playout_delay))
        self.stream = GeneratorStream(
            stage,
            robot,
            degrader,
            lambda: now_sec(self),
            self.delays.for_utterance,
            p.playout_delay,
            p.deadline_margin,
            p.reset_pose,
            p.noise,
            p.amplitude,
        )
        # say so before the stream starts if this machine cannot keep time at full quality
        chunk_s = stage.model.cfg.chunk_frames / robot.fps
        self.budget_ms = (p.playout_delay - chunk_s - p.deadline_margin) * 1e3
        best = min(self.threads_measured_ms.values(), default=0.0)
        if self.threads_measured_ms and p.playout_delay > 0 and best * 1.25 > self.budget_ms:
            self.get_logger().warn(
                f"a full-quality chunk takes {best:.0f} ms here, over the "
                f"{self.budget_ms:.0f} ms a chunk has after its audio (playout_delay {p.playout_delay:g} s - "
                f"{chunk_s:g} s chunk - margin {p.deadline_margin:g} s) with a 1.25 safety factor: chunks will be "
                f"degraded ({degrader.levels[-1].steps} steps x {degrader.levels[-1].passes} pass(es) at worst)"
            )
        self.checkpoint, self.aligner_sha = ckpt, str(data.get("aligner_sha256") or "")[:16]
        self.T, self.fps, self.joint_names = stage.model.cfg.chunk_frames, float(robot.fps), list(stage.joints.names)
        self.stats = {"features_received": 0, "rejected": 0, "styles_received": 0, "styles_rejected": 0}
        self.rejected_by: dict[str, int] = {}
        self.last_reject = ""
        self.audio_lag_ms = RollingStats(100)  # publish (ROS clock) - audio time of the chunk's end
        self._prev = {"rejected": 0, "invalid_outputs": 0, "generation_errors": 0}

        self.pub = self.create_publisher(MotionChunk, "/gesture/motion_raw", pub_qos("/gesture/motion_raw"))
        self.sub = self.create_subscription(
            AlignerFeatures, "/gesture/features", self._on_features, sub_qos("/gesture/features")
        )
        if p.style_topic:
            self.create_subscription(String, p.style_topic, self._on_style, dt.QOS_DIALOGUE)
        self.diagnostics = DiagnosticsPublisher(self, self._status, p.diagnostics_period)
        inf = stage.cfg
        self.get_logger().info(
            f"generator: {ckpt}, {len(self.joint_names)} joints, chunk {self.T} frames at {self.fps:g} fps, "
            f"{inf.steps} {inf.solver} step(s), guidance {stage.guidance.mode} (history {inf.history_scale:g}, "
            f"audio {inf.audio_scale:g}), noise {inf.noise_scale:g}, blend {inf.blend_frames}, seed {inf.seed}, "
            f"{inf.num_threads} thread(s) on {stage.runtime} ({thread_choice(self.threads_measured_ms)}), "
            f"reset to {p.reset_pose}"
        )

    def _apply_params(self, new: GeneratorParams, changed: frozenset[str]) -> str | None:
        """The run-time parameters, from the next chunk (chunks are made in this executor's thread):
        guidance mode and scales ("unset" = the checkpoint's; the degradation ladder follows) and amplitude."""
        st = self.stream
        if changed & set(GUIDANCE_FIELDS):
            g = {**self.checkpoint_guidance, **new.guidance_overrides()}
            st.stage.set_guidance(g["guidance"], g["history_scale"], g["audio_scale"])  # ValueError: refused
            st.degrader.set_levels(degrade_levels(st.stage, new.degrade, new.degrade_steps, new.playout_delay))
        st.amplitude = new.amplitude
        return None

    # ------------------------------------------------------------------ input
    def _on_style(self, msg: String) -> None:
        try:
            rid, style = GestureStyle.from_payload(dt.from_msg(msg))
        except ValueError as exc:
            self.stats["styles_rejected"] += 1
            self.last_reject = f"style {msg.data[:80]!r}: {exc}"
            self.get_logger().warn(f"gesture style ignored: {self.last_reject}", throttle_duration_sec=1.0)
            return
        self.stats["styles_received"] += 1
        self.stream.styles.add(rid, style)

    def _reject(self, reason: str, detail: str, msg: AlignerFeatures) -> None:
        self.stats["rejected"] += 1
        self.rejected_by[reason] = self.rejected_by.get(reason, 0) + 1
        self.last_reject = f"chunk_seq {msg.chunk_seq} ({msg.utterance_id!r}): {reason}: {detail}"
        self.get_logger().warn(f"AlignerFeatures ignored: {self.last_reject}", throttle_duration_sec=1.0)

    def _on_features(self, msg: AlignerFeatures) -> None:
        self.stats["features_received"] += 1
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
            self.audio_lag_ms.add((now_sec(self) - (to_sec(src.header.stamp) + out.frames / self.fps)) * 1e3)
        self.pub.publish(out)

    # ------------------------------------------------------------------ diagnostics
    def _status(self):
        st = self.stream
        s = {**self.stats, **st.stats}
        ms, lag, inf, dg = st.gen_ms.summary(), self.audio_lag_ms.summary(), st.stage.cfg, st.degrader
        values: dict[str, object] = {
            **s,
            "joined_utterances": st.tracker.joins,
            "last_limit_violations": st.last_violations,
            "rejected_by_reason": ",".join(f"{k}:{v}" for k, v in sorted(self.rejected_by.items())),
            "last_reject": self.last_reject,
            "generation_ms_median": ms["median"],
            "generation_ms_p99": ms["p99"],
            "generation_ms_n": ms["n"],
            "audio_lag_ms_median": lag["median"],
            "audio_lag_ms_p99": lag["p99"],
            "utterance_id": st.tracker.utterance_id or "",
            "style_tag": st.style.tag if st.style_announced else "",
            "style_amplitude": st.style.amplitude,
            "amplitude": st.amplitude,
            "parameter_changes": self.params.changes,
            "template_input": bool(st.stage.templates is not None),
            "template_class": st.template_class,
            "features_publishers": self.sub.get_publisher_count(),  # matched (DDS) endpoints: the wiring
            "motion_subscribers": self.pub.get_subscription_count(),
            "steps": inf.steps,
            "solver": inf.solver,
            "guidance": st.stage.guidance.mode,
            "history_scale": inf.history_scale,
            "audio_scale": inf.audio_scale,
            "noise_scale": inf.noise_scale,
            "seed": inf.seed,
            "threads": inf.num_threads,
            "runtime": st.stage.runtime,
            "threads_choice": thread_choice(self.threads_measured_ms),
            "degrade_level": dg.level,
            "degrade_levels": ",".join(f"{lv.steps}x{lv.passes}" for lv in dg.levels),
            "chunks_per_level": ",".join(str(c) for c in dg.counts),
            "degraded_chunks": dg.degraded,
            "degrade_changes": dg.changes,
            "time_left_ms_last": "" if st.time_left_ms is None else round(st.time_left_ms, 1),
            "playout_delay_s": st.utt_delay,
            "chunk_budget_ms": round(self.budget_ms, 1),
            "checkpoint": str(self.checkpoint),
            "aligner_sha256_expected": self.aligner_sha,
        }
        prev = self._prev
        self._prev = {k: s[k] for k in prev}
        if s["generation_errors"] > prev["generation_errors"] or s["invalid_outputs"] > prev["invalid_outputs"]:
            return ERROR, "generation failed or produced NaN/Inf since the last report", values
        if s["rejected"] > prev["rejected"]:
            return WARN, f"{s['rejected'] - prev['rejected']} AlignerFeatures ignored since the last report", values
        if math.isfinite(ms["median"]) and st.generating is not None:
            return OK, f"generating {st.tracker.utterance_id}", values
        if not values["features_publishers"]:
            return OK, "idle: no /gesture/features publisher matched yet", values
        return OK, "idle: waiting for /gesture/features", values


def main(args=None) -> int:
    return run_node(GeneratorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
