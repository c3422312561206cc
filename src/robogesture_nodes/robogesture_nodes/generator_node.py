"""generator: /gesture/features -> streaming DiT (flow matching) -> /gesture/motion_raw (one chunk each).

Thin adapter around :class:`robogesture.models.inference.GeneratorStage`, which keeps its own
history (the last 60 frames it produced) and integrates the flow ODE with the checkpoint's
inference settings unless a parameter overrides them:

1. each AlignerFeatures is checked (frames = T, every flattened array matches its shape, beat
   T x 2, finite values; the stage checks the dimensions against the network); a bad message is
   counted with its reason on /diagnostics and ignored, the stream goes on;
2. a new utterance (another ``utterance_id``, or any message after an ``end_of_utterance``) resets
   the history to the rest pose (``reset_pose: rest``; or ``last``: the last produced pose, held);
   within an utterance a ``chunk_seq`` that does not increase is dropped;
3. one MotionChunk per features message: header.stamp = the features' stamp (audio time of frame
   0), seq = chunk_seq, fps, joint names in config order, frames x D positions (radians). Values
   outside the joint limits are counted, not clamped (mpc_filter clamps). An empty
   end-of-utterance marker from the aligner is forwarded as an empty MotionChunk with
   ``end_of_utterance``.
4. the reply's gesture style: styles on ``style_topic`` (/dialogue/style, from the responder) are
   kept by reply id; an utterance whose id was announced (the speaker speaks reply ``reply_id`` as
   that audio utterance) has its upper-body motion scaled about the rest pose by the style's
   ``amplitude`` (clipped to the limits; hands and the stage's history unscaled), latched at the
   utterance's start. Other speech gets amplitude 1. A bad style message is counted and ignored.
   (robogesture.dialogue.style has the rules and why tempo acts through the speech rate.)
5. graceful degradation (robogesture.models.degrade): a chunk's deadline is its audio start +
   ``playout_delay`` - ``deadline_margin``; when the expected cost of a full-quality chunk does not
   fit the time left, the chunk is made with fewer ODE steps, then also with one guidance pass
   (``degrade`` order), counted per level on /diagnostics; quality comes back one level at a time
   once the margin has returned. A chunk that is late anyway is still reported late downstream.

Parameters: robogesture.node_params.GeneratorParams, set in config/generator.yaml; ``guidance``,
``history_scale``, ``audio_scale`` and ``amplitude`` (a gain on the upper body's motion about rest,
on top of the reply's style) can change while it runs (from the next chunk). Topics and timing:
docs/GRAPH.md.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from rclpy.node import Node
from std_msgs.msg import String

from robogesture.dialogue.style import GestureStyle, StyleBook, scale_motion
from robogesture.models.checkpoint import load_generator, read_config, resolve_checkpoint
from robogesture.models.degrade import Degrader, Level, ladder
from robogesture.models.inference import AlignerFeatures as StageFeatures
from robogesture.models.inference import GeneratorStage, thread_choice, utterance_seed_of
from robogesture.node_params import GeneratorParams
from robogesture.robot import RobotConfig
from robogesture.timing import RollingStats
from robogesture.utterance import JoinNamer, base_id
from robogesture_msgs.msg import AlignerFeatures, MotionChunk
from robogesture_nodes import dialogue_topics as dt
from robogesture_nodes.common import (
    ERROR,
    OK,
    WARN,
    DiagnosticsPublisher,
    InputRejected,
    now_sec,
    pub_qos,
    run_node,
    sub_qos,
    to_sec,
)
from robogesture_nodes.params import NodeParams
from robogesture_nodes.pipeline_timing import PlayoutDelayFollower

GUIDANCE_FIELDS = ("guidance", "history_scale", "audio_scale")


class GeneratorNode(Node):
    def __init__(self) -> None:
        super().__init__("generator")
        self.params = NodeParams(self, GeneratorParams, self._apply_params)
        p = self.params.values
        ckpt = resolve_checkpoint(p.checkpoint, "generator")
        threads = p.threads
        overrides = p.inference_overrides()
        self.noise = p.noise
        self.reset_pose = p.reset_pose
        self.amplitude = p.amplitude
        robot = RobotConfig.load(p.robot_config or None)
        style_topic = p.style_topic
        try:
            data = read_config(ckpt, "generator")
            generator, joints, inference = load_generator(ckpt)
        except (OSError, ValueError, KeyError, TypeError, RuntimeError) as exc:
            raise ValueError(f"parameter checkpoint: cannot load the generator from {ckpt}: {exc}") from None
        self.checkpoint_guidance = {n: getattr(inference, n) for n in GUIDANCE_FIELDS}  # what "unset" goes back to
        try:
            inference = dataclasses.replace(inference, **overrides)
        except ValueError as exc:
            raise ValueError(f"inference parameters: {exc}") from None
        if list(joints.names) != list(robot.joint_names):
            raise ValueError(
                f"parameter checkpoint: the generator at {ckpt} predicts {joints.dim} joints that are not "
                f"config/robot.yaml's {len(robot.joint_names)} in its order (first: {list(joints.names[:3])})"
            )
        self.stage = GeneratorStage(generator, joints, inference)
        self.threads_measured_ms: dict[int, float] = {}
        if threads == 0:
            self.threads_measured_ms = self.stage.calibrate_threads()
        # graceful degradation: a chunk's deadline is its audio start + playout_delay - deadline_margin
        self.playout_delay = p.playout_delay
        self.deadline_margin = p.deadline_margin
        self.degrader = Degrader(self._levels())
        self.time_left_ms: float | None = None
        self.delays = PlayoutDelayFollower(self, self.playout_delay, follow=self.playout_delay > 0)
        self.utt_delay = self.playout_delay  # the playout delay of the utterance in progress
        # say so before the stream starts if this machine cannot keep time at full quality
        chunk_s = generator.cfg.chunk_frames / robot.fps
        self.budget_ms = (self.playout_delay - chunk_s - self.deadline_margin) * 1e3
        if self.threads_measured_ms and self.playout_delay > 0:
            best = min(self.threads_measured_ms.values())
            if best * 1.25 > self.budget_ms:
                self.get_logger().warn(
                    f"a full-quality chunk takes {best:.0f} ms here, over the {self.budget_ms:.0f} ms a chunk has "
                    f"after its audio (playout_delay {self.playout_delay:g} s - {chunk_s:g} s chunk - margin "
                    f"{self.deadline_margin:g} s) with a 1.25 safety factor: chunks will be degraded "
                    f"({self.degrader.levels[-1].steps} steps x {self.degrader.levels[-1].passes} pass(es) at worst)"
                )  # fmt: skip
        self.checkpoint = ckpt
        self.aligner_sha = str(data.get("aligner_sha256") or "")[:16]
        self.T = generator.cfg.chunk_frames
        self.fps = float(robot.fps)
        self.joint_names = list(joints.names)
        self.robot = robot
        self.style_joints = robot.upper_body_indices
        self.styles = StyleBook()
        self.style, self.style_announced = self.styles.default, False

        self.stats = {"features_received": 0, "rejected": 0, "chunks_published": 0, "markers_published": 0,
                      "utterances": 0, "limit_violations": 0, "chunks_with_violations": 0,
                      "invalid_outputs": 0, "missing_chunks": 0, "generation_errors": 0,
                      "styles_received": 0, "styles_rejected": 0, "styled_utterances": 0,
                      "templates_started": 0, "template_chunks": 0}  # fmt: skip
        self.rejected_by: dict[str, int] = {}
        self.last_reject = ""
        self.last_violations = 0
        self.template_class = 0  # the gesture template running in the last chunk (template_input generators)
        self.gen_ms = RollingStats(100)
        self.audio_lag_ms = RollingStats(100)  # publish (ROS clock) - audio time of the chunk's end
        self._prev = {"rejected": 0, "invalid_outputs": 0, "generation_errors": 0}
        self._utt: str | None = None
        self.joiner = JoinNamer()  # started mid-utterance: the rest of it under a new id
        self._ended = True
        self._last_seq: int | None = None

        self.pub = self.create_publisher(MotionChunk, "/gesture/motion_raw", pub_qos("/gesture/motion_raw"))
        self.sub = self.create_subscription(AlignerFeatures, "/gesture/features", self._on_features,
                                            sub_qos("/gesture/features"))  # fmt: skip
        if style_topic:
            self.create_subscription(String, style_topic, self._on_style, dt.QOS_DIALOGUE)
        self.diagnostics = DiagnosticsPublisher(self, self._status, p.diagnostics_period)
        inf = self.stage.cfg
        self.get_logger().info(
            f"generator: {ckpt}, {len(self.joint_names)} joints, chunk {self.T} frames at {self.fps:g} fps, "
            f"{inf.steps} {inf.solver} step(s), guidance {self.stage.guidance.mode} (history {inf.history_scale:g}, "
            f"audio {inf.audio_scale:g}), noise {inf.noise_scale:g}, blend {inf.blend_frames}, seed {inf.seed}, "
            f"{self.stage.cfg.num_threads} thread(s) on {self.stage.runtime} ({thread_choice(self.threads_measured_ms)}), "
            f"reset to {self.reset_pose}"
        )

    # ------------------------------------------------------------------ parameters
    def _levels(self) -> list[Level]:
        """The degradation ladder for the stage's current steps and guidance (``degrade``, read-only)."""
        p = self.params.values
        order = "steps,passes" if p.degrade == "off" else p.degrade
        g = self.stage.guidance
        levels = ladder(self.stage.cfg.steps, g.mode, g.passes, p.degrade_steps, order)
        return levels[:1] if p.degrade == "off" or self.playout_delay == 0 else levels

    def _apply_params(self, new: GeneratorParams, changed: frozenset[str]) -> str | None:
        """The run-time parameters, from the next chunk (chunks are made in this executor's thread):
        guidance mode and scales ("unset" = the checkpoint's; the degradation ladder follows) and amplitude."""
        if changed & set(GUIDANCE_FIELDS):
            g = {**self.checkpoint_guidance, **new.guidance_overrides()}
            self.stage.set_guidance(g["guidance"], g["history_scale"], g["audio_scale"])  # ValueError: refused
            self.degrader.set_levels(self._levels())
        self.amplitude = new.amplitude
        return None

    # ------------------------------------------------------------------ input
    def _features(self, msg: AlignerFeatures) -> StageFeatures:
        """The message as the stage's features, or :class:`InputRejected`."""
        if int(msg.frames) != self.T:
            raise InputRejected("frames", f"{msg.frames} frames, the generator makes chunks of {self.T}")
        arrays = {}
        for name in ("first", "shallow", "deep"):
            shape = tuple(int(v) for v in getattr(msg, f"{name}_shape"))
            a = np.asarray(getattr(msg, name), dtype=np.float32)
            if a.size != shape[0] * shape[1]:
                raise InputRejected("shape", f"{name}: {a.size} values for shape {list(shape)}")
            arrays[name] = a.reshape(shape)
        beat = np.asarray(msg.beat, dtype=np.float32)
        if beat.size != self.T * 2:
            raise InputRejected("shape", f"beat: {beat.size} values, expected {self.T} x 2")
        glob = np.asarray(msg.global_semantic, dtype=np.float32)
        for name, a in (*arrays.items(), ("beat", beat), ("global_semantic", glob)):
            if not np.all(np.isfinite(a)):
                raise InputRejected("nonfinite", f"{name} contains NaN or Inf")
        return StageFeatures(
            chunk_index=int(msg.chunk_seq), beat=beat.reshape(self.T, 2), probs=np.zeros(0, np.float32),
            global_semantic=glob, class_id=int(msg.semantic_class), confidence=float(msg.semantic_confidence),
            topk_ids=np.asarray(msg.topk_ids, np.int32), topk_probs=np.asarray(msg.topk_probs, np.float32),
            end_of_utterance=bool(msg.end_of_utterance), **arrays,
        )  # fmt: skip

    def _on_style(self, msg: String) -> None:
        try:
            rid, style = GestureStyle.from_payload(dt.from_msg(msg))
        except ValueError as exc:
            self.stats["styles_rejected"] += 1
            self.last_reject = f"style {msg.data[:80]!r}: {exc}"
            self.get_logger().warn(f"gesture style ignored: {self.last_reject}", throttle_duration_sec=1.0)
            return
        self.stats["styles_received"] += 1
        self.styles.add(rid, style)

    def _reject(self, reason: str, detail: str, msg: AlignerFeatures) -> None:
        self.stats["rejected"] += 1
        self.rejected_by[reason] = self.rejected_by.get(reason, 0) + 1
        self.last_reject = f"chunk_seq {msg.chunk_seq} ({msg.utterance_id!r}): {reason}: {detail}"
        self.get_logger().warn(f"AlignerFeatures ignored: {self.last_reject}", throttle_duration_sec=1.0)

    def _on_features(self, msg: AlignerFeatures) -> None:
        self.stats["features_received"] += 1
        try:
            self._handle(msg)
        except Exception as exc:  # noqa: BLE001 - external input must never take the node down
            self.stats["generation_errors"] += 1
            self._reject("processing_error", repr(exc), msg)
            self._ended = True  # the utterance state is unknown: the next message starts afresh

    def _handle(self, msg: AlignerFeatures) -> None:
        seq = int(msg.chunk_seq)
        utt = self.joiner.name(str(msg.utterance_id), seq)  # joining one in flight: a new id
        marker = int(msg.frames) == 0 and msg.end_of_utterance
        try:
            feats = None if marker else self._features(msg)
        except InputRejected as exc:
            self._reject(exc.reason, str(exc), msg)
            return
        new = utt != self._utt or self._ended
        if not new and self._last_seq is not None and seq <= self._last_seq:
            self._reject("out_of_order", f"chunk_seq {seq} after {self._last_seq}", msg)
            return
        if marker:
            if not new:  # the end of the utterance in progress; a marker of nothing is dropped
                self._publish(msg, None)
                self._ended, self._last_seq = True, seq
            return
        if new:
            last = self.stage.history[-1] if self.reset_pose == "last" and self.stats["chunks_published"] else None
            self.stage.reset(last, utterance_seed_of(utt) if self.noise == "utterance_id" else None)
            self._utt, self._ended, self._last_seq, self.template_class = utt, False, None, 0
            self.utt_delay = self.delays.for_utterance(to_sec(msg.header.stamp))
            self.stats["utterances"] += 1
            self.style, self.style_announced = self.styles.lookup(base_id(utt))
            self.stats["styled_utterances"] += int(self.style_announced)
        expected = 0 if self._last_seq is None else self._last_seq + 1
        if seq > expected:
            self.stats["missing_chunks"] += seq - expected
        t = time.perf_counter()
        self.time_left_ms = None
        if self.playout_delay > 0:
            deadline = to_sec(msg.header.stamp) + self.utt_delay - self.deadline_margin
            self.time_left_ms = (deadline - now_sec(self)) * 1e3
        level = self.degrader.choose(self.time_left_ms)
        lv = self.degrader.levels[level]
        try:
            chunk = self.stage.step(feats, lv.steps, lv.guidance)
        except ValueError as exc:  # the features do not fit this network (dimensions)
            self._reject("shape", str(exc), msg)
            return
        except Exception as exc:  # noqa: BLE001 - a model failure must not take the node down
            self.stats["generation_errors"] += 1
            self._reject("generation_error", repr(exc), msg)
            return
        ms = (time.perf_counter() - t) * 1e3
        self.gen_ms.add(ms)
        self.degrader.record(level, ms)
        self.stats["templates_started"] += int(chunk.template_class > 0 and chunk.template_class != self.template_class)
        self.stats["template_chunks"] += int(chunk.template_class > 0)
        self.template_class = chunk.template_class
        self._last_seq = seq
        self._ended = bool(msg.end_of_utterance)
        self.last_violations = int(chunk.limit_violations)
        self.stats["limit_violations"] += self.last_violations
        self.stats["chunks_with_violations"] += int(self.last_violations > 0)
        if not chunk.valid:
            self.stats["invalid_outputs"] += 1
            self.get_logger().error(f"chunk_seq {seq} ({utt!r}): non-finite network output, last pose held")
        r = self.robot
        self._publish(msg, scale_motion(chunk.positions, r.rest, r.lower, r.upper, self.style_joints,
                                          self.style.amplitude * self.amplitude))  # fmt: skip

    # ------------------------------------------------------------------ output
    def _publish(self, src: AlignerFeatures, positions: np.ndarray | None) -> None:
        out = MotionChunk()
        out.header.stamp = src.header.stamp
        out.seq = int(src.chunk_seq)
        out.utterance_id = src.utterance_id
        out.fps = self.fps
        out.joint_names = self.joint_names
        if positions is None:
            out.frames = 0
            self.stats["markers_published"] += 1
        else:
            out.frames = int(positions.shape[0])
            out.positions = np.ascontiguousarray(positions, dtype=np.float32).ravel()
            self.stats["chunks_published"] += 1
            end = to_sec(src.header.stamp) + out.frames / self.fps
            self.audio_lag_ms.add((now_sec(self) - end) * 1e3)
        out.end_of_utterance = bool(src.end_of_utterance)
        self.pub.publish(out)

    # ------------------------------------------------------------------ diagnostics
    def _status(self):
        s = dict(self.stats)
        ms, lag = self.gen_ms.summary(), self.audio_lag_ms.summary()
        inf = self.stage.cfg
        values: dict[str, object] = {
            **s,
            "joined_utterances": self.joiner.joins,
            "last_limit_violations": self.last_violations,
            "rejected_by_reason": ",".join(f"{k}:{v}" for k, v in sorted(self.rejected_by.items())),
            "last_reject": self.last_reject,
            "generation_ms_median": ms["median"],
            "generation_ms_p99": ms["p99"],
            "generation_ms_n": ms["n"],
            "audio_lag_ms_median": lag["median"],
            "audio_lag_ms_p99": lag["p99"],
            "utterance_id": self._utt or "",
            "style_tag": self.style.tag if self.style_announced else "",
            "style_amplitude": self.style.amplitude,
            "amplitude": self.amplitude,
            "parameter_changes": self.params.changes,
            "template_input": bool(self.stage.templates is not None),
            "template_class": self.template_class,
            "features_publishers": self.sub.get_publisher_count(),  # matched (DDS) endpoints: the wiring
            "motion_subscribers": self.pub.get_subscription_count(),
            "steps": inf.steps,
            "solver": inf.solver,
            "guidance": self.stage.guidance.mode,
            "history_scale": inf.history_scale,
            "audio_scale": inf.audio_scale,
            "noise_scale": inf.noise_scale,
            "seed": inf.seed,
            "threads": inf.num_threads,
            "runtime": self.stage.runtime,
            "threads_choice": thread_choice(self.threads_measured_ms),
            "degrade_level": self.degrader.level,
            "degrade_levels": ",".join(f"{lv.steps}x{lv.passes}" for lv in self.degrader.levels),
            "chunks_per_level": ",".join(str(c) for c in self.degrader.counts),
            "degraded_chunks": self.degrader.degraded,
            "degrade_changes": self.degrader.changes,
            "time_left_ms_last": "" if self.time_left_ms is None else round(self.time_left_ms, 1),
            "playout_delay_s": self.utt_delay,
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
        if math.isfinite(ms["median"]) and not self._ended:
            return OK, f"generating {self._utt}", values
        if not values["features_publishers"]:
            return OK, "idle: no /gesture/features publisher matched yet", values
        return OK, "idle: waiting for /gesture/features", values


def main(args=None) -> int:
    return run_node(GeneratorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
