"""The generator node's stream logic (ROS-free): features chunks -> one motion chunk each.

:class:`GeneratorStream` runs :class:`robogesture.models.inference.GeneratorStage`, which keeps its
own history (the last 60 frames it produced), on the stream of AlignerFeatures messages:

1. **Input checks** (:func:`stage_features`): frames = T, every flattened array matches its shape,
   beat T x 2, finite values (the stage checks the dimensions against the network); a bad message
   is rejected with its reason (``frames``, ``shape``, ``nonfinite``), nothing else changes.
2. **Utterances** (:class:`robogesture.utterance.UtteranceTracker`): a new utterance (another id,
   ``<id>~join<seq>`` for the rest of one met in flight, or any message after an
   ``end_of_utterance``) resets the history: ``reset_pose`` rest = the checkpoint's initial
   history, last = the last produced pose, held; the utterance's noise comes from its id
   (``noise: utterance_id``), its playout delay (for the deadlines) and its reply's gesture style
   are latched. Within an utterance a ``chunk_seq`` that does not increase is rejected
   (``out_of_order``); a skipped one is counted (``missing_chunks``) and generation goes on from
   the history it has. An empty end-of-utterance marker ends the utterance in progress and is
   forwarded; one that names no utterance in progress is dropped.
3. **Deadlines** (:class:`robogesture.models.degrade.Degrader`): a chunk's deadline is its audio
   start + the utterance's playout delay - ``deadline_margin``; the degrader picks the level
   (ODE steps x guidance passes) that fits the time left on ``clock()``.
4. **Output**: the chunk's positions with the upper body's motion about rest scaled by the
   style's amplitude x ``amplitude`` (clipped to the limits; the stage's history unscaled). Values
   outside the joint limits are counted, not clamped (the filter clamps); a non-finite network
   output holds the last pose (``invalid_outputs``).

Set-up for the node: :func:`setup_generator` (the checkpoint, its stage, the robot, the degradation
ladder and the time a chunk has: :class:`GeneratorSetup`). :class:`GeneratorDiagnostics` is the
node's /diagnostics report: ERROR for generation errors and NaN/Inf outputs, WARN for ignored
messages, each since the last report.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robogesture.diagnostics import ERROR, OK, WARN, Rejections, SinceLastReport, Status
from robogesture.dialogue.style import StyleBook, scale_motion
from robogesture.models.checkpoint import load_generator, read_config, resolve_checkpoint
from robogesture.models.degrade import Degrader, Level, ladder
from robogesture.models.inference import AlignerFeatures, GeneratorStage, thread_choice, utterance_seed_of
from robogesture.node_params import GeneratorParams
from robogesture.robot import RobotConfig
from robogesture.timing import RollingStats
from robogesture.utterance import Arrival, InputRejected, UtteranceTracker, base_id

FEATURE_ARRAYS = ("first", "shallow", "deep")
GUIDANCE_FIELDS = ("guidance", "history_scale", "audio_scale")  # the run-time inference settings


def open_generator(
    ckpt: Path, overrides: dict[str, object], joint_names: Sequence[str]
) -> tuple[GeneratorStage, dict, dict[str, object]]:
    """The stage of the checkpoint at ``ckpt`` with these inference ``overrides``, its config.json and
    its own guidance settings (what "unset" run-time values go back to); ValueError when it cannot be
    loaded, an override is invalid, or its joints are not ``joint_names`` in that order."""
    try:
        data = read_config(ckpt, "generator")
        generator, joints, inference = load_generator(ckpt)
    except (OSError, ValueError, KeyError, TypeError, RuntimeError) as exc:
        raise ValueError(f"parameter checkpoint: cannot load the generator from {ckpt}: {exc}") from None
    guidance = {n: getattr(inference, n) for n in GUIDANCE_FIELDS}
    try:
        inference = dataclasses.replace(inference, **overrides)
    except ValueError as exc:
        raise ValueError(f"inference parameters: {exc}") from None
    if list(joints.names) != list(joint_names):
        raise ValueError(
            f"parameter checkpoint: the generator at {ckpt} predicts {joints.dim} joints that are not "
            f"config/robot.yaml's {len(joint_names)} in its order (first: {list(joints.names[:3])})"
        )
    return GeneratorStage(generator, joints, inference), data, guidance


def stage_features(
    T: int,
    chunk_seq: int,
    frames: int,
    arrays: dict[str, tuple[Sequence, Sequence[int]]],
    beat,
    global_semantic,
    class_id: int,
    confidence: float,
    topk_ids,
    topk_probs,
    end_of_utterance: bool,
) -> AlignerFeatures:
    """One features message's content as the stage's features, or :class:`InputRejected`.

    ``arrays``: ``{name: (flattened values, shape)}`` for first, shallow and deep."""
    if int(frames) != T:
        raise InputRejected("frames", f"{frames} frames, the generator makes chunks of {T}")
    out = {}
    for name in FEATURE_ARRAYS:
        values, shape = arrays[name]
        shape = tuple(int(v) for v in shape)
        a = np.asarray(values, dtype=np.float32)
        if a.size != shape[0] * shape[1]:
            raise InputRejected("shape", f"{name}: {a.size} values for shape {list(shape)}")
        out[name] = a.reshape(shape)
    beat = np.asarray(beat, dtype=np.float32)
    if beat.size != T * 2:
        raise InputRejected("shape", f"beat: {beat.size} values, expected {T} x 2")
    glob = np.asarray(global_semantic, dtype=np.float32)
    for name, a in (*out.items(), ("beat", beat), ("global_semantic", glob)):
        if not np.all(np.isfinite(a)):
            raise InputRejected("nonfinite", f"{name} contains NaN or Inf")
    return AlignerFeatures(
        chunk_index=int(chunk_seq),
        beat=beat.reshape(T, 2),
        probs=np.zeros(0, np.float32),
        global_semantic=glob,
        class_id=int(class_id),
        confidence=float(confidence),
        topk_ids=np.asarray(topk_ids, np.int32),
        topk_probs=np.asarray(topk_probs, np.float32),
        end_of_utterance=bool(end_of_utterance),
        **out,
    )


def degrade_levels(stage: GeneratorStage, degrade: str, degrade_steps: int, playout_delay: float) -> list[Level]:
    """The degradation ladder for the stage's current steps and guidance (``degrade``: an order or
    off; only the full level when off or without deadlines, ``playout_delay`` 0)."""
    order = "steps,passes" if degrade == "off" else degrade
    g = stage.guidance
    levels = ladder(stage.cfg.steps, g.mode, g.passes, degrade_steps, order)
    return levels[:1] if degrade == "off" or playout_delay == 0 else levels


SAFETY_FACTOR = 1.25  # a measured full-quality chunk times this must fit the chunk's budget


@dataclass
class GeneratorSetup:
    """What the generator node runs with (:func:`setup_generator`)."""

    checkpoint: Path
    stage: GeneratorStage
    robot: RobotConfig
    aligner_sha: str  # the aligner the checkpoint was trained on (first 16 hex digits; "" unknown)
    checkpoint_guidance: dict[str, object]  # its own guidance settings: what "unset" goes back to
    degrader: Degrader
    threads_measured_ms: dict[int, float]  # threads 0: the calibration's medians
    budget_ms: float  # what a chunk has after its audio: playout_delay - chunk - deadline_margin

    def budget_warning(self, p: GeneratorParams) -> str | None:
        """What to say before the stream starts when this machine cannot keep time at full quality."""
        best = min(self.threads_measured_ms.values(), default=0.0)
        if not (self.threads_measured_ms and p.playout_delay > 0 and best * SAFETY_FACTOR > self.budget_ms):
            return None
        chunk_s, worst = self.stage.model.cfg.chunk_frames / self.robot.fps, self.degrader.levels[-1]
        return (
            f"a full-quality chunk takes {best:.0f} ms here, over the "
            f"{self.budget_ms:.0f} ms a chunk has after its audio (playout_delay {p.playout_delay:g} s - "
            f"{chunk_s:g} s chunk - margin {p.deadline_margin:g} s) with a {SAFETY_FACTOR:g} safety factor: chunks "
            f"will be degraded ({worst.steps} steps x {worst.passes} pass(es) at worst)"
        )

    def summary(self, p: GeneratorParams) -> str:
        """The start-up log line."""
        stage, inf = self.stage, self.stage.cfg
        return (
            f"generator: {self.checkpoint}, {len(stage.joints.names)} joints, chunk {stage.model.cfg.chunk_frames} "
            f"frames at {float(self.robot.fps):g} fps, {inf.steps} {inf.solver} step(s), guidance "
            f"{stage.guidance.mode} (history {inf.history_scale:g}, audio {inf.audio_scale:g}), noise "
            f"{inf.noise_scale:g}, blend {inf.blend_frames}, seed {inf.seed}, {inf.num_threads} thread(s) on "
            f"{stage.runtime} ({thread_choice(self.threads_measured_ms)}), reset to {p.reset_pose}"
        )


def setup_generator(p: GeneratorParams) -> GeneratorSetup:
    """The checkpoint ``p.checkpoint`` names with the inference overrides, on config/robot.yaml (or
    ``p.robot_config``), threads 0: calibrated here; ValueError when it cannot be used."""
    ckpt = resolve_checkpoint(p.checkpoint, "generator")
    robot = RobotConfig.load(p.robot_config or None)
    stage, data, guidance = open_generator(ckpt, p.inference_overrides(), robot.joint_names)
    measured = stage.calibrate_threads() if p.threads == 0 else {}
    degrader = Degrader(degrade_levels(stage, p.degrade, p.degrade_steps, p.playout_delay))
    chunk_s = stage.model.cfg.chunk_frames / robot.fps
    budget_ms = (p.playout_delay - chunk_s - p.deadline_margin) * 1e3
    sha = str(data.get("aligner_sha256") or "")[:16]
    return GeneratorSetup(ckpt, stage, robot, sha, guidance, degrader, measured, budget_ms)


@dataclass
class MotionOut:
    """What to publish for one features message: positions (T, D), or None for the end marker."""

    positions: np.ndarray | None
    valid: bool = True  # False: the network produced NaN/Inf; the chunk holds the last pose


class GeneratorStream:
    """The stage on a stream of features messages (module doc).

    ``delay_for(stamp, utterance_id)``: the playout delay of an utterance whose audio starts at ``stamp``;
    ``clock()``: the time (s, the stamps' clock) for the deadlines; ``noise``: the node's noise
    mode (utterance_id draws each utterance's noise from its id).
    """

    def __init__(
        self,
        stage: GeneratorStage,
        robot: RobotConfig,
        degrader: Degrader,
        clock: Callable[[], float],
        delay_for: Callable[[float], float],
        playout_delay: float,
        deadline_margin: float = 0.25,
        reset_pose: str = "rest",
        noise: str = "utterance_id",
        amplitude: float = 1.0,
    ) -> None:
        if reset_pose not in ("rest", "last"):
            raise ValueError(f"reset_pose must be rest or last, got {reset_pose!r}")
        self.stage, self.robot, self.degrader, self.clock, self.delay_for = stage, robot, degrader, clock, delay_for
        self.playout_delay, self.deadline_margin = float(playout_delay), float(deadline_margin)
        self.reset_pose, self.noise, self.amplitude = reset_pose, noise, float(amplitude)
        self.style_joints = robot.upper_body_indices  # what a style's amplitude scales
        self.tracker = UtteranceTracker()
        self.styles = StyleBook()
        self.style, self.style_announced = self.styles.default, False
        self.utt_delay = self.playout_delay  # the playout delay of the utterance in progress
        self.time_left_ms: float | None = None
        self.template_class = 0  # the gesture template running in the last chunk (template_input generators)
        self.last_violations = 0
        self.gen_ms = RollingStats(100)
        self.stats = {
            "chunks_published": 0,
            "markers_published": 0,
            "utterances": 0,
            "limit_violations": 0,
            "chunks_with_violations": 0,
            "invalid_outputs": 0,
            "missing_chunks": 0,
            "generation_errors": 0,
            "styled_utterances": 0,
            "templates_started": 0,
            "template_chunks": 0,
        }

    def arrive(self, utterance_id: str, seq: int) -> Arrival:
        """Where a message falls (judged before its content is checked; see UtteranceTracker)."""
        return self.tracker.arrive(utterance_id, seq)

    def step(
        self, arrival: Arrival, features: AlignerFeatures | None, stamp: float, end_of_utterance: bool
    ) -> MotionOut | None:
        """One checked message (``features`` None: an empty end marker) whose frame 0 has audio time
        ``stamp``: what to publish, None for a marker of nothing. Raises InputRejected."""
        self.tracker.check_order(arrival)
        if features is None:
            if arrival.new:  # a marker of nothing is dropped
                return None
            self.tracker.accept(arrival, True)
            self.stats["markers_published"] += 1
            return MotionOut(None)
        if arrival.new:
            self._start(arrival, stamp)
        self.stats["missing_chunks"] += arrival.missing
        t = time.perf_counter()
        self.time_left_ms = None
        if self.playout_delay > 0:
            deadline = stamp + self.utt_delay - self.deadline_margin
            self.time_left_ms = (deadline - self.clock()) * 1e3
        level = self.degrader.choose(self.time_left_ms)
        lv = self.degrader.levels[level]
        try:
            chunk = self.stage.step(features, lv.steps, lv.guidance)
        except ValueError as exc:  # the features do not fit this network (dimensions)
            raise InputRejected("shape", str(exc)) from None
        except Exception as exc:  # noqa: BLE001 - a model failure must not take the node down
            self.stats["generation_errors"] += 1
            raise InputRejected("generation_error", repr(exc)) from None
        ms = (time.perf_counter() - t) * 1e3
        self.gen_ms.add(ms)
        self.degrader.record(level, ms)
        s = self.stats
        s["templates_started"] += int(chunk.template_class > 0 and chunk.template_class != self.template_class)
        s["template_chunks"] += int(chunk.template_class > 0)
        self.template_class = chunk.template_class
        self.tracker.accept(arrival, end_of_utterance)
        self.last_violations = int(chunk.limit_violations)
        s["limit_violations"] += self.last_violations
        s["chunks_with_violations"] += int(self.last_violations > 0)
        s["invalid_outputs"] += int(not chunk.valid)
        r = self.robot
        q = scale_motion(
            chunk.positions, r.rest, r.lower, r.upper, self.style_joints, self.style.amplitude * self.amplitude
        )
        s["chunks_published"] += 1
        return MotionOut(q, bool(chunk.valid))

    def _start(self, arrival: Arrival, stamp: float) -> None:
        """A new utterance: the history reset, its noise, playout delay and style latched."""
        last = self.stage.history[-1] if self.reset_pose == "last" and self.stats["chunks_published"] else None
        seed = utterance_seed_of(arrival.utterance_id) if self.noise == "utterance_id" else None
        self.stage.reset(last, seed)
        self.tracker.start(arrival)
        self.template_class = 0
        self.utt_delay = self.delay_for(stamp, arrival.utterance_id)
        self.stats["utterances"] += 1
        self.style, self.style_announced = self.styles.lookup(base_id(arrival.utterance_id))
        self.stats["styled_utterances"] += int(self.style_announced)

    def abort(self) -> None:
        """The utterance state is unknown (a processing error): the next message starts afresh."""
        self.tracker.end()

    @property
    def generating(self) -> str | None:
        """The utterance in progress, None when idle."""
        return self.tracker.in_progress


# ---------------------------------------------------------------------------------------------- diagnostics
class GeneratorDiagnostics:
    """The generator node's /diagnostics report (module doc): the messages it got (``stats``; the
    node counts ``features_received`` and ``styles_received``), what it ignored, the motion's lag
    behind its audio (``audio_lag_ms``: the node adds each chunk's as it publishes it), the stream's
    and the set-up's figures."""

    def __init__(self, stream: GeneratorStream, setup: GeneratorSetup) -> None:
        self.stream, self.setup = stream, setup
        self.stats = {"features_received": 0, "rejected": 0, "styles_received": 0, "styles_rejected": 0}
        self.rejections = Rejections()
        self.audio_lag_ms = RollingStats(100)  # publish - audio time of the chunk's end
        self._since = SinceLastReport("rejected", "invalid_outputs", "generation_errors")

    def reject(self, reason: str, detail: str, chunk_seq: int, utterance_id: str) -> str:
        """An AlignerFeatures message ignored: what to log."""
        self.stats["rejected"] += 1
        return self.rejections.add(reason, f"chunk_seq {chunk_seq} ({utterance_id!r}): {reason}: {detail}")

    def style_rejected(self, data: str, exc: Exception) -> str:
        """A /dialogue/style message that is no style: what to log."""
        self.stats["styles_rejected"] += 1
        self.rejections.last = f"style {data[:80]!r}: {exc}"
        return self.rejections.last

    def status(self, parameter_changes: int, features_publishers: int, motion_subscribers: int) -> Status:
        """The report; the arguments are the node's (its parameter changes, its matched endpoints)."""
        st, setup = self.stream, self.setup
        s = {**self.stats, **st.stats}
        ms, lag, inf, dg = st.gen_ms.summary(), self.audio_lag_ms.summary(), st.stage.cfg, st.degrader
        values: dict[str, object] = {
            **s,
            "joined_utterances": st.tracker.joins,
            "last_limit_violations": st.last_violations,
            "rejected_by_reason": self.rejections.summary(),
            "last_reject": self.rejections.last,
            "generation_ms_median": ms["median"],
            "generation_ms_p99": ms["p99"],
            "generation_ms_n": ms["n"],
            "audio_lag_ms_median": lag["median"],
            "audio_lag_ms_p99": lag["p99"],
            "utterance_id": st.tracker.utterance_id or "",
            "style_tag": st.style.tag if st.style_announced else "",
            "style_amplitude": st.style.amplitude,
            "amplitude": st.amplitude,
            "parameter_changes": parameter_changes,
            "template_input": bool(st.stage.templates is not None),
            "template_class": st.template_class,
            "features_publishers": features_publishers,  # matched (DDS) endpoints: the wiring
            "motion_subscribers": motion_subscribers,
            "steps": inf.steps,
            "solver": inf.solver,
            "guidance": st.stage.guidance.mode,
            "history_scale": inf.history_scale,
            "audio_scale": inf.audio_scale,
            "noise_scale": inf.noise_scale,
            "seed": inf.seed,
            "threads": inf.num_threads,
            "runtime": st.stage.runtime,
            "threads_choice": thread_choice(setup.threads_measured_ms),
            "degrade_level": dg.level,
            "degrade_levels": ",".join(f"{lv.steps}x{lv.passes}" for lv in dg.levels),
            "chunks_per_level": ",".join(str(c) for c in dg.counts),
            "degraded_chunks": dg.degraded,
            "degrade_changes": dg.changes,
            "time_left_ms_last": "" if st.time_left_ms is None else round(st.time_left_ms, 1),
            "playout_delay_s": st.utt_delay,
            "chunk_budget_ms": round(setup.budget_ms, 1),
            "checkpoint": str(setup.checkpoint),
            "aligner_sha256_expected": setup.aligner_sha,
        }
        new = self._since.update(s)
        if new["generation_errors"] > 0 or new["invalid_outputs"] > 0:
            return ERROR, "generation failed or produced NaN/Inf since the last report", values
        if new["rejected"] > 0:
            return WARN, f"{new['rejected']} AlignerFeatures ignored since the last report", values
        if math.isfinite(ms["median"]) and st.generating is not None:
            return OK, f"generating {st.tracker.utterance_id}", values
        if not features_publishers:
            return OK, "idle: no /gesture/features publisher matched yet", values
        return OK, "idle: waiting for /gesture/features", values
